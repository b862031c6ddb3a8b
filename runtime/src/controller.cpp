#include "racer/runtime/controller.h"

#include <cmath>
#include <stdexcept>

#include "racer/control/heading_reference.h"
#include "racer/core/status.h"

namespace racer::runtime {

bool ControllerOptions::isValid(std::string* why) const {
  std::string inner;
  if (!mpc.isValid(&inner)) return core::fail(why, "mpc." + inner);
  if (!(std::isfinite(heading_lookahead) && heading_lookahead > 0.0))
    return core::fail(why, "heading_lookahead: must be > 0");
  if (!(std::isfinite(hover_rate_damping) && hover_rate_damping >= 0.0))
    return core::fail(why, "hover_rate_damping: must be >= 0");
  return true;
}

double yawOf(const Eigen::Quaterniond& world_q_body) {
  const Eigen::Vector3d x = world_q_body * Eigen::Vector3d::UnitX();
  return std::atan2(x.y(), x.x());
}

Controller::Controller(const core::QuadrotorParams& quadrotor, const ControllerOptions& options)
    : quadrotor_(quadrotor), options_(options), mpc_(quadrotor, options.mpc) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("controller options: " + why);
}

void Controller::setPlan(std::shared_ptr<const core::PiecewisePolynomial> plan,
                         double current_yaw) {
  if (!plan) return;
  mpc_.setReference(control::headingReference(quadrotor_, std::move(plan),
                                              options_.heading_lookahead, current_yaw));
  has_plan_ = true;
}

core::ThrustRateCommand Controller::command(double t, const core::QuadrotorState& estimate,
                                            double* solve_ms) {
  core::ThrustRateCommand u;
  if (solve_ms) *solve_ms = 0.0;
  if (!has_plan_) {
    u.thrust = quadrotor_.mass * quadrotor_.gravity;
    u.body_rate = -options_.hover_rate_damping * estimate.omega_body;
    return u;
  }
  const control::MpcSummary summary = mpc_.solve(t, estimate, &u);
  if (solve_ms) *solve_ms = summary.solve_time_ms;
  return u;
}

}  // namespace racer::runtime
