#include "racer/control/heading_reference.h"

#include <algorithm>
#include <cmath>

namespace racer::control {
namespace {
double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }
constexpr double kYawDifferenceStep = 0.01;  // s, central difference of the heading
constexpr double kMinHorizontalStep = 0.05;  // m: below, the heading is undefined
}  // namespace

ReferenceFunction headingReference(const core::QuadrotorParams& quadrotor,
                                   std::shared_ptr<const core::PiecewisePolynomial> plan,
                                   double lookahead, double fallback_yaw) {
  const auto flat = std::make_shared<FlatReference>(quadrotor);
  auto position = [plan](double t) {
    const double end = plan->endTime();
    if (t <= end) return Eigen::Vector3d(plan->position(std::max(t, plan->startTime())));
    return Eigen::Vector3d(plan->position(end) + plan->velocity(end) * (t - end));
  };
  auto heading = [position, lookahead, fallback_yaw](double t) {
    const Eigen::Vector3d d = position(t + lookahead) - position(t);
    return d.head<2>().norm() > kMinHorizontalStep ? std::atan2(d.y(), d.x()) : fallback_yaw;
  };
  return [flat, plan, position, heading](double t) {
    const double end = plan->endTime();
    const double h = kYawDifferenceStep;
    const double yaw = heading(t);
    const double yaw_rate = wrapAngle(heading(t + h) - heading(t - h)) / (2.0 * h);
    if (t > end) {
      return flat->evaluate(position(t), plan->velocity(end), Eigen::Vector3d::Zero(),
                            Eigen::Vector3d::Zero(), yaw, 0.0);
    }
    const double tc = std::max(t, plan->startTime());
    return flat->evaluate(plan->position(tc), plan->velocity(tc), plan->acceleration(tc),
                          plan->jerk(tc), yaw, yaw_rate);
  };
}

}  // namespace racer::control
