#include "racer/core/time_function.h"

#include <Eigen/Geometry>
#include <cmath>
#include <stdexcept>

namespace racer::core {
namespace {
constexpr double kTwoPi = 2.0 * M_PI;

Eigen::Vector3d normalisedAxis(const Eigen::Vector3d& axis) {
  const double n = axis.norm();
  if (!(n > 1e-12) || !std::isfinite(n))
    throw std::invalid_argument("motion axis must be non-zero");
  return axis / n;
}
}  // namespace

KinematicState StaticMotion::evaluate(double) const {
  KinematicState s;
  s.position = center_;
  return s;
}

LinearMotion::LinearMotion(const Eigen::Vector3d& center, const Eigen::Vector3d& velocity,
                           double phase)
    : center_(center), velocity_(velocity), phase_(phase) {}

KinematicState LinearMotion::evaluate(double t) const {
  KinematicState s;
  s.position = center_ + velocity_ * (t + phase_);
  s.velocity = velocity_;
  return s;
}

BackAndForthMotion::BackAndForthMotion(const Eigen::Vector3d& center, const Eigen::Vector3d& axis,
                                       double amplitude, double speed, double phase)
    : center_(center),
      axis_(normalisedAxis(axis)),
      amplitude_(amplitude),
      speed_(speed),
      phase_(phase) {
  if (!(amplitude > 0.0) || !(speed > 0.0))
    throw std::invalid_argument("back_and_forth needs amplitude > 0 and speed > 0");
}

KinematicState BackAndForthMotion::evaluate(double t) const {
  // tri(x): period 4, 0 -> 1 -> 0 -> -1 -> 0, slope +-1.
  const double x = (t + phase_) * speed_ / amplitude_;
  double u = std::fmod(x, 4.0);
  if (u < 0.0) u += 4.0;
  double tri, slope;
  if (u < 1.0) {
    tri = u;
    slope = 1.0;
  } else if (u < 3.0) {
    tri = 2.0 - u;
    slope = -1.0;
  } else {
    tri = u - 4.0;
    slope = 1.0;
  }
  KinematicState s;
  s.position = center_ + axis_ * amplitude_ * tri;
  s.velocity = axis_ * speed_ * slope;
  return s;
}

SinusoidMotion::SinusoidMotion(const Eigen::Vector3d& center, const Eigen::Vector3d& axis,
                               double amplitude, double period, double phase)
    : center_(center),
      axis_(normalisedAxis(axis)),
      amplitude_(amplitude),
      omega_(0.0),
      phase_(phase) {
  if (!(period > 0.0)) throw std::invalid_argument("sinusoid needs period > 0");
  omega_ = kTwoPi / period;
}

KinematicState SinusoidMotion::evaluate(double t) const {
  const double th = omega_ * (t + phase_);
  KinematicState s;
  s.position = center_ + axis_ * amplitude_ * std::sin(th);
  s.velocity = axis_ * amplitude_ * omega_ * std::cos(th);
  s.acceleration = -axis_ * amplitude_ * omega_ * omega_ * std::sin(th);
  return s;
}

CircleMotion::CircleMotion(const Eigen::Vector3d& center, const Eigen::Vector3d& axis,
                           double radius, double period, double phase)
    : center_(center), radius_(radius), omega_(0.0), phase_(phase) {
  if (!(period > 0.0)) throw std::invalid_argument("circle needs period > 0");
  const Eigen::Vector3d n = normalisedAxis(axis);
  const Eigen::Vector3d cross = n.cross(Eigen::Vector3d::UnitZ());
  u_ = cross.norm() > 1e-9 ? Eigen::Vector3d(cross.normalized()) : Eigen::Vector3d::UnitX();
  w_ = n.cross(u_);
  omega_ = kTwoPi / period;
}

KinematicState CircleMotion::evaluate(double t) const {
  const double th = omega_ * (t + phase_);
  const double c = std::cos(th), s = std::sin(th);
  KinematicState k;
  k.position = center_ + radius_ * (u_ * c + w_ * s);
  k.velocity = radius_ * omega_ * (-u_ * s + w_ * c);
  k.acceleration = -radius_ * omega_ * omega_ * (u_ * c + w_ * s);
  return k;
}

KinematicState TrajectoryMotion::evaluate(double t) const {
  KinematicState s;
  s.position = trajectory_.evaluate(t, 0);
  s.velocity = trajectory_.evaluate(t, 1);
  s.acceleration = trajectory_.evaluate(t, 2);
  return s;
}

KinematicState OffsetMotion::evaluate(double t) const {
  KinematicState s = base_->evaluate(t);
  s.position += offset_;
  return s;
}

}  // namespace racer::core
