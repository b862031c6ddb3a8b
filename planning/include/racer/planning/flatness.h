#pragma once
// Differential-flatness map of a multicopter with rotor drag (the drag model used with MINCO in
// Wang et al. 2022, "Geometrically Constrained Trajectory Optimization for Multicopters", T-RO,
// and in the racing paper, Eq. (flatness): f, omega, R = F(p', p'', p''')), forward and
// reverse mode.
//
// Model (Wang et al. 2022, Eqs. (17)-(21) as cited by the racing paper; the map GCOPTER
// ships), coefficients as documented in
// core/quadrotor.h (dh, dv in kg/s, cp in s/m):
//   m v' = -m g e3 + f z_b - R diag(dh, dh, dv) R^T w,   w = (1 + cp |v|_e) v,
//   |v|_e = sqrt(|v|^2 + eps)
// i.e. linear rotor drag dh across and dv along the body z-axis z_b = R e3, each growing with
// speed by the factor (1 + cp |v|) (eps is the speed smoothing factor, which keeps the map
// twice differentiable at v = 0). Since R diag(dh,dh,dv) R^T = dh I + (dv - dh) z_b z_b^T, the
// part of the dynamics orthogonal to z_b gives the thrust direction
//   z_u = a + (dh / m) w + g e3,     z_b = z_u / |z_u|,
// and the part along z_b the collective thrust
//   f = z_b . (m (a + g e3) + dv w) = m |z_u| + (dv - dh) z_b . w.
// Its time derivative z_b' = (I - z_b z_b^T) z_u' / |z_u|, with
//   z_u' = j + (dh / m) w',   w' = (1 + cp |v|_e) a + cp (v . a / |v|_e) v,
// gives the body rates. With dh = dv = 0 this is the classic map f = m |a + g e3| (cp only
// scales the rotor drag, so it has no effect then).
//
// Attitude: Hopf-fibration parametrisation (tilt, then yaw about the body z-axis):
//   R = R_tilt(z_b) Rz(yaw),  q_tilt = (1 + z3, -z2, z1, 0) / sqrt(2 (1 + z3)),
// where R_tilt is the smallest rotation taking e3 to z_b; yaw is the heading when level. Body
// rates (from R^T R' = [omega]x):
//   omega_x = z1' s - z2' c - (z1 s - z2 c) z3' / (1 + z3)
//   omega_y = z1' c + z2' s - (z1 c + z2 s) z3' / (1 + z3)
//   omega_z = (z2 z1' - z1 z2') / (1 + z3) + yaw_rate,      c = cos(yaw), s = sin(yaw).
//
// Singular cases, handled without NaN (both are documented approximations, not exact maps):
//  - free fall |z_u| ~ 0: below kFreeFallFloor the direction is z_u/|z_u| (e3 when z_u = 0)
//    and |z_u| in the z_b' Jacobian is replaced by the floor, so rates stay finite (huge);
//    backward() then holds z_b constant (its true Jacobian ~ 1/|z_u| is unbounded).
//  - upside down z_b ~ -e3 (singular point of the parametrisation): 1 + z3 is floored at
//    kInvertedFloor (a constant for backward()); yaw-rate component and quaternion are then
//    approximate.
// Away from these floors backward() is the exact gradient of forward().

#include <Eigen/Core>

#include "racer/core/quadrotor.h"

namespace racer::planning {

class FlatnessMap {
 public:
  /// eps in |v|_e = sqrt(|v|^2 + eps), m^2/s^2.
  static constexpr double kDefaultSpeedSmoothing = 1.0e-4;
  /// Floor on |z_u| (specific thrust direction vector), m/s^2.
  static constexpr double kFreeFallFloor = 1.0e-6;
  /// Floor on 1 + z3 (tilt close to upside down), dimensionless.
  static constexpr double kInvertedFloor = 1.0e-9;

  FlatnessMap() { reset(core::QuadrotorParams{}); }
  explicit FlatnessMap(const core::QuadrotorParams& params) { reset(params); }

  /// Takes mass, gravity and drag {dh, dv, cp} from `params`.
  void reset(const core::QuadrotorParams& params, double speed_smoothing = kDefaultSpeedSmoothing);

  /// Flat outputs (vel, acc, jerk, yaw, yaw_rate) -> collective thrust (N), attitude quaternion
  /// (w, x, y, z; body -> world) and body rates (rad/s, body frame). Any output may be null.
  /// Caches the intermediates used by backward(). No allocation.
  void forward(const Eigen::Vector3d& vel, const Eigen::Vector3d& acc, const Eigen::Vector3d& jerk,
               double yaw, double yaw_rate, double* thrust, Eigen::Vector4d* quat,
               Eigen::Vector3d* omega);

  /// Reverse mode: given dL/dthrust, dL/dquat, dL/domega at the point of the LAST forward() call
  /// (uses its cached intermediates), returns dL/dvel, dL/dacc, dL/djerk, dL/dyaw,
  /// dL/dyaw_rate (outputs overwritten; any may be null). No allocation.
  void backward(double grad_thrust, const Eigen::Vector4d& grad_quat,
                const Eigen::Vector3d& grad_omega, Eigen::Vector3d* grad_vel,
                Eigen::Vector3d* grad_acc, Eigen::Vector3d* grad_jerk, double* grad_yaw,
                double* grad_yaw_rate) const;

  /// Same, with an extra incoming gradient dL/d(z_b') w.r.t. the body z-axis rate of the last
  /// forward() (see bodyZRate()).
  void backward(double grad_thrust, const Eigen::Vector4d& grad_quat,
                const Eigen::Vector3d& grad_omega, const Eigen::Vector3d& grad_body_z_rate,
                Eigen::Vector3d* grad_vel, Eigen::Vector3d* grad_acc, Eigen::Vector3d* grad_jerk,
                double* grad_yaw, double* grad_yaw_rate) const;

  /// Time derivative z_b' of the body z-axis at the last forward() (world frame, 1/s). Its norm
  /// is the tilt rate sqrt(omega_x^2 + omega_y^2), independent of the yaw parametrisation (and
  /// free of its upside-down singularity): the body rate when yaw is chosen to cancel omega_z.
  const Eigen::Vector3d& bodyZRate() const { return dz_; }

  double mass() const { return mass_; }
  double gravity() const { return gravity_; }
  const core::DragParams& drag() const { return drag_; }
  double speedSmoothing() const { return eps_; }

 private:
  double mass_ = 1.0, gravity_ = core::kGravity, eps_ = kDefaultSpeedSmoothing;
  core::DragParams drag_;

  // Intermediates of the last forward().
  Eigen::Vector3d v_ = Eigen::Vector3d::Zero(), a_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d zu_ = Eigen::Vector3d::Zero();   // thrust direction vector
  Eigen::Vector3d dzu_ = Eigen::Vector3d::Zero();  // its time derivative
  Eigen::Vector3d z_ = Eigen::Vector3d::UnitZ();   // body z-axis
  Eigen::Vector3d dz_ = Eigen::Vector3d::Zero();   // its time derivative
  Eigen::Vector3d omega_ = Eigen::Vector3d::Zero();
  double speed_ = 0.0;                           // |v|_e
  Eigen::Vector3d w_ = Eigen::Vector3d::Zero();  // (1 + cp |v|_e) v
  double speed_factor_ = 1.0;                    // 1 + cp |v|_e
  double dh_over_m_ = 0.0;                       // dh / m
  double dgain_ = 0.0;                           // cp (v . a) / |v|_e
  double zu_norm_ = 0.0;                         // |z_u|
  double zu_norm_eff_ = 1.0;                     // max(|z_u|, kFreeFallFloor)
  bool zu_floored_ = false;
  double p_ = 1.0;  // max(1 + z3, kInvertedFloor)
  bool p_floored_ = false;
  double tilt_den_ = 1.0;  // sqrt(2 p)
  double yaw_ = 0.0, cos_yaw_ = 1.0, sin_yaw_ = 0.0, cos_half_ = 1.0, sin_half_ = 0.0;
  double rz_ = 0.0;  // z3' / p
};

}  // namespace racer::planning
