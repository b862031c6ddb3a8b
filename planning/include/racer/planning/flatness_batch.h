#pragma once
// The flatness map of flatness.h at zero yaw, for kPoints points at once (structure of
// fixed-size arrays: no allocation). The planner evaluates it at every constraint point of a
// segment; one point is a single chain of square roots and divisions that the CPU cannot overlap
// with the next point's, so the scalar map is latency-bound. Here every step runs over all points
// in packed SIMD.
//
// Same model, same floors, same values and gradients as FlatnessMap::forward / backward with
// yaw = yaw_rate = 0 (tests/planning/flatness_batch_test.cpp checks them point by point).
// The planner's heading is free, so it always plans at yaw 0 (the yaw-free body rate is
// bodyZRate(), independent of the heading).

#include <Eigen/Core>

#include "racer/core/quadrotor.h"
#include "racer/planning/flatness.h"

namespace racer::planning {

class FlatnessBatch {
 public:
  static constexpr int kPoints = 16;  ///< points per batch (8 SSE2 packets)
  using Array = Eigen::Array<double, kPoints, 1>;

  FlatnessBatch() { reset(core::QuadrotorParams{}); }
  explicit FlatnessBatch(const core::QuadrotorParams& params) { reset(params); }
  /// Mass, gravity and drag from `params`; every input zero.
  void reset(const core::QuadrotorParams& params,
             double speed_smoothing = FlatnessMap::kDefaultSpeedSmoothing);

  /// Inputs of point k < kPoints (world frame), set before forward(). Points not set keep
  /// their last inputs (zero after reset()): every input gives finite outputs.
  void setPoint(int k, const Eigen::Vector3d& vel, const Eigen::Vector3d& acc,
                const Eigen::Vector3d& jerk) {
    for (int i = 0; i < 3; ++i) {
      vel_[i][k] = vel[i];
      acc_[i][k] = acc[i];
      jerk_[i][k] = jerk[i];
    }
  }

  /// Flat outputs at every point; caches what backward() needs. No allocation.
  void forward();
  /// Outputs of the last forward() at point k: collective thrust (N), attitude quaternion
  /// (w, x, y, z) at yaw 0, body rates (rad/s) at yaw rate 0, body z-axis rate z_b' (1/s).
  /// Inline: out of line, each returned vector was stored element by element and read back
  /// as packets, a store-forwarding stall per point.
  double thrust(int k) const { return thrust_[k]; }
  Eigen::Vector4d quat(int k) const { return {0.5 * tilt_den_[k], quat_x_[k], quat_y_[k], 0.0}; }
  Eigen::Vector3d omega(int k) const {
    // cos(yaw) = 1, sin(yaw) = 0 in FlatnessMap::forward.
    return {-dz_[1][k] + z_[1][k] * rz_[k], dz_[0][k] - z_[0][k] * rz_[k],
            (z_[1][k] * dz_[0][k] - z_[0][k] * dz_[1][k]) / p_[k]};
  }
  Eigen::Vector3d bodyZRate(int k) const { return {dz_[0][k], dz_[1][k], dz_[2][k]}; }

  /// Incoming gradients at point k (dL/dthrust, dL/dquat, dL/domega, dL/d(z_b')): set after
  /// forward(), zeroed by clearGradients().
  void clearGradients();
  void setGradient(int k, double grad_thrust, const Eigen::Vector4d& grad_quat,
                   const Eigen::Vector3d& grad_omega, const Eigen::Vector3d& grad_body_z_rate) {
    // quat(3) = t0 sin(yaw / 2) is 0 at yaw 0 whatever z_b: its gradient does not reach the
    // inputs.
    g_thrust_[k] = grad_thrust;
    for (int i = 0; i < 3; ++i) {
      g_quat_[i][k] = grad_quat[i];
      g_omega_[i][k] = grad_omega[i];
      g_bzr_[i][k] = grad_body_z_rate[i];
    }
  }
  /// Reverse mode at every point of the last forward(). No allocation.
  void backward();
  /// dL/dvel, dL/dacc, dL/djerk of point k after backward().
  Eigen::Vector3d gradVel(int k) const { return {g_vel_[0][k], g_vel_[1][k], g_vel_[2][k]}; }
  Eigen::Vector3d gradAcc(int k) const { return {g_acc_[0][k], g_acc_[1][k], g_acc_[2][k]}; }
  Eigen::Vector3d gradJerk(int k) const { return {g_jerk_[0][k], g_jerk_[1][k], g_jerk_[2][k]}; }

 private:
  double mass_ = 1.0, gravity_ = core::kGravity, eps_ = FlatnessMap::kDefaultSpeedSmoothing;
  core::DragParams drag_;
  // Inputs; per-axis arrays.
  Array vel_[3], acc_[3], jerk_[3];
  // Intermediates of forward() (names as in FlatnessMap).
  Array speed_, speed_factor_, w_[3], zu_norm_, zu_norm_eff_, zu_live_, z_[3], dgain_, dzu_[3],
      z_dzu_, dz_[3], p_, p_live_, tilt_den_, quat_x_, quat_y_, rz_, thrust_;
  // Incoming gradients and results of backward().
  Array g_thrust_, g_quat_[3], g_omega_[3], g_bzr_[3], g_vel_[3], g_acc_[3], g_jerk_[3];
};

}  // namespace racer::planning
