#pragma once
// Quadrotor parameters shared by planner (flatness map), controller and simulator.

#include <Eigen/Core>
#include <string>

namespace racer::core {

constexpr double kGravity = 9.81;  ///< m/s^2, default gravity magnitude

/// Rotor-drag coefficients of the published flatness map of Wang et al. 2022 (the drag model
/// used with MINCO, as GCOPTER ships it): drag force (N) -R diag(dh, dh, dv) R^T (1 + cp |v|) v,
/// i.e. dh the linear drag in the rotor plane and dv along the body z-axis (kg/s, not per unit
/// mass), both scaled with speed by (1 + cp |v|) (cp in s/m). Planner, MPC and simulator use
/// this same form. Zero dh and dv disable drag (cp alone has no effect).
struct DragParams {
  double dh = 0.0;
  double dv = 0.0;
  double cp = 0.0;
};

struct QuadrotorParams {
  std::string name;
  double mass = 1.0;            ///< kg
  double gravity = kGravity;    ///< m/s^2
  double thrust_min = 0.0;      ///< collective thrust lower bound, N
  double thrust_max = 30.0;     ///< collective thrust upper bound, N
  double body_rate_max = 10.0;  ///< rad/s, bound on |omega|
  DragParams drag;
  Eigen::Vector3d inertia{0.001, 0.001, 0.0017};  ///< kg m^2, diagonal (simulator only)
  double arm_length = 0.15;                       ///< m (simulator only)
  double motor_time_constant = 0.02;              ///< s (simulator only)

  /// Thrust-to-weight ratio thrust_max / (mass * gravity).
  double thrustToWeight() const { return thrust_max / (mass * gravity); }

  /// False with a reason (field name first) when a parameter is out of range (plausibility
  /// bounds: mass <= 1000 kg, thrust <= 1e6 N, body rates <= 1000 rad/s, ...). A quadrotor that
  /// cannot hover (thrust_max <= m g) is valid here; planners report it as infeasible (the
  /// quadrotor file loader of racer::apps rejects it as bad input).
  bool isValid(std::string* why) const;
};

}  // namespace racer::core
