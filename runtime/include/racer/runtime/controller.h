#pragma once
// The control stage: the MPC tracking the plan in force, with the heading looking ahead along
// it; hover with rate damping until the first plan arrives.

#include <memory>
#include <string>

#include "racer/control/mpc.h"
#include "racer/core/piecewise_polynomial.h"
#include "racer/core/quadrotor.h"
#include "racer/core/quadrotor_state.h"

namespace racer::runtime {

struct ControllerOptions {
  control::MpcOptions mpc;
  double heading_lookahead = 0.4;   ///< s along the plan (forward camera)
  double hover_rate_damping = 2.0;  ///< 1/s: body-rate command -k omega while hovering
  bool isValid(std::string* why) const;
};

class Controller {
 public:
  /// Throws std::invalid_argument on invalid options or parameters.
  Controller(const core::QuadrotorParams& quadrotor, const ControllerOptions& options);
  /// Tracks `plan` from now on; current_yaw (rad) is the fallback heading.
  void setPlan(std::shared_ptr<const core::PiecewisePolynomial> plan, double current_yaw);
  bool hasPlan() const { return has_plan_; }
  /// Command at t from the state estimate; *solve_ms gets the MPC time (0 when hovering).
  core::ThrustRateCommand command(double t, const core::QuadrotorState& estimate,
                                  double* solve_ms = nullptr);

 private:
  core::QuadrotorParams quadrotor_;
  ControllerOptions options_;
  control::Mpc mpc_;
  bool has_plan_ = false;
};

/// Heading of the body x axis about the world z axis, rad.
double yawOf(const Eigen::Quaterniond& world_q_body);

}  // namespace racer::runtime
