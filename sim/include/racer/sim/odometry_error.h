#pragma once
// The pose estimate a real drone has: visual-inertial odometry with drift, noise and latency.
//
// The odometry frame starts at the world frame (the estimator is initialised at the start
// pose) and drifts from it as the drone flies, the way VIO drifts: position error that grows
// with the distance flown (relative error in % of distance, the standard VIO metric; Zhang &
// Scaramuzza, "A tutorial on quantitative trajectory evaluation for visual(-inertial)
// odometry", IROS 2018) and yaw error (unobservable for VIO), while roll and pitch stay
// observable through gravity and only carry white noise.
//
// Dead reckoning of the errors, per simulator step with true displacement dp over ds = |dp|:
//   p_odom += Rz(yaw_error) dp + drift_per_distance * b * ds,   yaw_error += yaw_bias * ds,
// with b a unit drift direction doing a random walk on the sphere over correlation_length and
// yaw_bias ~ N(0, yaw_drift_per_distance^2) drawn once per run. Reported state (odometry frame):
//   p = p_odom + n_p, v = Rz(yaw_error) v_true + drift_per_distance * b * |v_true| + n_v,
//   q = Rz(yaw_error) q_true exp(n_theta), omega = omega_true + n_omega, thrust = true thrust,
// with white noises n. The estimate available at time t is the one of t - latency; with
// propagate_latency it is then propagated to t with the reported velocity and the specific
// force of the reported thrust and attitude (what IMU propagation on the companion computer
// does), so latency costs the error of that propagation, not the whole delay.

#include <Eigen/Geometry>
#include <cstdint>
#include <deque>
#include <random>
#include <string>

#include "racer/core/quadrotor_state.h"

namespace racer::sim {

struct OdometryErrorOptions {
  bool enabled = true;  ///< false: the estimate is the true state (an ablation)
  /// Position drift as a fraction of the distance flown (0.005: 0.5 m per 100 m).
  double drift_per_distance = 0.005;
  double correlation_length = 100.0;       ///< m: distance over which the drift turns ~1 rad
  double yaw_drift_per_distance = 5.0e-5;  ///< rad/m: std of the yaw drift rate (0.3 deg/100 m)
  double position_noise_std = 0.005;       ///< m, white, per axis
  double velocity_noise_std = 0.02;        ///< m/s, white, per axis
  double attitude_noise_std = 0.002;       ///< rad, white, per axis
  double rate_noise_std = 0.01;            ///< rad/s, white, per axis (gyro)
  double latency = 0.010;                  ///< s, capture -> estimate available (5-20 ms)
  bool propagate_latency = true;           ///< propagate the delayed estimate to now (IMU)
  double history = 0.1;                    ///< s of samples kept (>= latency)
  /// Fault: at jump_time (s; < 0 never) the estimate jumps by jump_offset (m, odometry frame)
  /// and stays offset, as after an estimator reset or a relocalisation. Needs `enabled`.
  double jump_time = -1.0;
  Eigen::Vector3d jump_offset = Eigen::Vector3d::Zero();
  bool isValid(std::string* why) const;
};

class OdometryErrorModel {
 public:
  /// mass (kg) and gravity (m/s^2) give the specific force of the latency propagation.
  /// Throws std::invalid_argument on invalid options or parameters.
  OdometryErrorModel(const OdometryErrorOptions& options, std::uint64_t seed, double mass,
                     double gravity);

  /// Feeds the true state at t (strictly increasing times; an older or equal t is ignored).
  void observe(double t, const core::QuadrotorState& truth);
  /// The estimate available at t (odometry frame): a pure function of t and what was observed.
  /// Before the first observation: the default state.
  core::QuadrotorState estimate(double t) const;

  /// p_odom - p_true at the last observation, m (the drift without white noise).
  Eigen::Vector3d positionDrift() const { return p_odom_ - p_true_; }
  double yawDrift() const { return yaw_error_; }  ///< rad, at the last observation
  /// A world point as the odometry frame sees it at the last observation (the frame's drift
  /// about the drone: p_odom + Rz(yaw_error) (p_world - p_true)), without noise.
  Eigen::Vector3d toOdometryFrame(const Eigen::Vector3d& p_world) const;
  double distanceFlown() const { return distance_; }  ///< m
  const OdometryErrorOptions& options() const { return options_; }

 private:
  struct Sample {
    double t = 0.0;
    core::QuadrotorState state;  // reported, odometry frame
  };
  core::QuadrotorState report(const core::QuadrotorState& truth);

  OdometryErrorOptions options_;
  double mass_, gravity_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::deque<Sample> samples_;
  Eigen::Vector3d p_true_ = Eigen::Vector3d::Zero(), p_odom_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d drift_direction_ = Eigen::Vector3d::UnitX();
  double yaw_bias_ = 0.0, yaw_error_ = 0.0, distance_ = 0.0;
  bool started_ = false;
  bool jumped_ = false;
};

}  // namespace racer::sim
