#pragma once
// Discrete drag-aware quadrotor model used for prediction by the MPC.
//
// State x = (p_world, v_world, world_q_body); input u = (collective thrust f [N], body rates
// omega_body [rad/s]). Continuous model (same drag as planning/flatness.h and sim/quadrotor):
//   p' = v,  v' = (f/m) z - g e3 - (dh I + (dv - dh) z z^T) w / m,  q' = 1/2 q (x) omega
// with z = R e3, w = (1 + cp |v|_e) v and |v|_e = sqrt(|v|^2 + eps) (the published rotor-drag
// model of Wang et al. 2022; dh, dv in kg/s, cp in s/m, see core/quadrotor.h). Discretised over dt
// with the input held:
//   q+ = q Exp(omega dt)                       (exact for constant rates)
//   a  = v'(v, R_mid, f),   R_mid = R Exp(omega dt / 2)   (thrust direction at the midpoint)
//   v+ = v + a dt,   p+ = p + v dt + a dt^2 / 2.
// Errors live in the tangent space dx = (dp, dv, dtheta) with q (+) dtheta = q Exp(dtheta)
// (right perturbation, Sola, Deray & Atchuthan 2018, "A micro Lie theory", §4).

#include <Eigen/Geometry>

#include "racer/core/quadrotor.h"
#include "racer/core/quadrotor_state.h"

namespace racer::control {

/// The MPC model uses position, velocity and attitude of core::QuadrotorState.
using ModelState = core::QuadrotorState;
using ModelInput = core::ThrustRateCommand;

using StateJacobian = Eigen::Matrix<double, 9, 9>;
using InputJacobian = Eigen::Matrix<double, 9, 4>;
using TangentVector = Eigen::Matrix<double, 9, 1>;

/// SO(3) exponential map of a rotation vector (rad) as a unit quaternion.
Eigen::Quaterniond expQuaternion(const Eigen::Vector3d& phi);
/// Inverse of expQuaternion (rotation vector of angle in [0, pi]).
Eigen::Vector3d logQuaternion(const Eigen::Quaterniond& q);
/// Right Jacobian of SO(3): Exp(phi + dphi) ~ Exp(phi) Exp(Jr(phi) dphi) (Sola et al. eq. 143).
Eigen::Matrix3d rightJacobian(const Eigen::Vector3d& phi);
/// Inverse right Jacobian: Log(Exp(phi) Exp(d)) ~ phi + Jr^-1(phi) d (Sola et al. eq. 144).
Eigen::Matrix3d inverseRightJacobian(const Eigen::Vector3d& phi);
/// x (-) y = (p_x - p_y, v_x - v_y, Log(q_y^-1 q_x)).
TangentVector stateDifference(const ModelState& x, const ModelState& y);
/// x (+) dx.
ModelState stateRetract(const ModelState& x, const TangentVector& dx);

class QuadrotorModel {
 public:
  /// Mass, gravity and drag from params; speed_epsilon (m^2/s^2) smooths |v| at v = 0.
  explicit QuadrotorModel(const core::QuadrotorParams& params, double speed_epsilon = 1e-4);

  /// Continuous acceleration for velocity v, body z-axis z_world and thrust f (N).
  Eigen::Vector3d acceleration(const Eigen::Vector3d& v_world, const Eigen::Vector3d& z_world,
                               double thrust) const;
  /// One discrete step; with A, B non-null also the tangent-space Jacobians
  /// A = d(x+ (-) x+_nominal)/d dx, B = d(...)/du (analytic).
  ModelState step(const ModelState& x, const ModelInput& u, double dt, StateJacobian* A = nullptr,
                  InputJacobian* B = nullptr) const;

  const core::QuadrotorParams& params() const { return params_; }
  /// Turns the drag terms off (for comparisons: a drag-unaware controller).
  void disableDrag() { params_.drag = core::DragParams(); }

 private:
  core::QuadrotorParams params_;
  double speed_epsilon_;
};

}  // namespace racer::control
