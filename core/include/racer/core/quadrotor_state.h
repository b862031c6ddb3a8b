#pragma once
// The quadrotor's state and its collective-thrust + body-rate command: one type each, shared by
// the simulator, the MPC's model, the runtime and the flight-controller link.

#include <Eigen/Geometry>

namespace racer::core {

struct QuadrotorState {
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero();                 ///< m
  Eigen::Vector3d v_world = Eigen::Vector3d::Zero();                 ///< m/s
  Eigen::Quaterniond world_q_body = Eigen::Quaterniond::Identity();  ///< unit
  Eigen::Vector3d omega_body = Eigen::Vector3d::Zero();              ///< rad/s
  double thrust = 0.0;  ///< actual collective thrust (after the motor lag), N; 0 when unknown

  Eigen::Isometry3d worldTBody() const {
    Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
    world_T_body.linear() = world_q_body.normalized().toRotationMatrix();
    world_T_body.translation() = p_world;
    return world_T_body;
  }
};

/// Collective thrust and body rates: what the MPC outputs and a flight controller accepts.
struct ThrustRateCommand {
  double thrust = 0.0;                                  ///< collective thrust, N
  Eigen::Vector3d body_rate = Eigen::Vector3d::Zero();  ///< rad/s, body frame (FLU)
  Eigen::Vector4d vector() const { return {thrust, body_rate.x(), body_rate.y(), body_rate.z()}; }
  static ThrustRateCommand fromVector(const Eigen::Vector4d& u) { return {u(0), u.tail<3>()}; }
};

}  // namespace racer::core
