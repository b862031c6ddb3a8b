#pragma once
// Rigid-body quadrotor simulator: collective thrust + body-rate commands, a proportional
// body-rate inner loop through the inertia with torque limits, a first-order motor lag on the
// collective thrust, rotor drag and parasitic drag, optional seeded wind gusts, fixed-step RK4
// on simulated time, and collision checks against gates, ellipsoid obstacles and the ground.
//
// Dynamics (world frame z up, body frame x forward, y left, z up; R = world_R_body):
//   p' = v
//   v' = (f / m) R e3 - g e3 - R diag(dh, dh, dv) R^T (1 + cp |v_air|) v_air / m,
//   v_air = v - wind
//   q' = 1/2 q (x) (0, omega)                       (Hamilton quaternion, q = world_q_body)
//   omega' = J^-1 (tau - omega x J omega),  tau = sat(J k_rate (omega_cmd - omega) + omega x J
//   omega) f' = (f_cmd - f) / tau_motor                     (f = f_cmd when tau_motor = 0)
// The drag term is the published rotor-drag model of the MINCO flatness map (Wang et al. 2022,
// as in planning/flatness.h and control/quadrotor_model.h, without their speed smoothing eps):
// dh, dv in kg/s and cp in s/m (core/quadrotor.h).

#include <Eigen/Geometry>
#include <random>
#include <string>
#include <vector>

#include "racer/core/quadrotor.h"
#include "racer/core/quadrotor_state.h"
#include "racer/core/track.h"

namespace racer::sim {

using QuadrotorState = core::QuadrotorState;
using QuadrotorCommand = core::ThrustRateCommand;

/// Wind as an Ornstein-Uhlenbeck process per world axis (exact discretisation per step):
/// w' = -(w - mean) / T + sigma sqrt(2 / T) xi, seeded; held constant within one RK4 step.
struct WindOptions {
  bool enabled = false;
  Eigen::Vector3d mean_world = Eigen::Vector3d::Zero();  ///< m/s
  double gust_std = 0.0;                                 ///< m/s: stationary std of each axis
  double gust_time_constant = 1.0;                       ///< s, > 0
  unsigned seed = 0;
};

struct QuadrotorSimOptions {
  double step = 1e-3;       ///< s, fixed RK4 step (1 kHz)
  double rate_gain = 25.0;  ///< 1/s: P gain k_rate of the body-rate loop (time constant 1/k)
  Eigen::Vector3d torque_max{0.5, 0.5, 0.1};  ///< N m, per body axis, > 0
  /// m: the drone is a sphere of this radius for collisions; < 0 uses params.arm_length.
  double collision_radius = -1.0;
  double ground_height = 0.0;  ///< m: the ground is z < ground_height (centre below it)
  WindOptions wind;

  bool isValid(std::string* why) const;
};

struct Collision {
  enum class Kind { kGround, kGate, kObstacle };
  Kind kind = Kind::kGround;
  int index = -1;  ///< gate index (track.gates) or obstacle index; -1 for the ground
  double t = 0.0;  ///< s
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero();
};
const char* toString(Collision::Kind kind);

/// Distance (m) from p_world to the solid frame of a gate at time t (0 inside the material).
/// core::Gate::frameDistance (the collision test uses it with the true gates).
double distanceToGateFrame(const core::Gate& gate, double t, const Eigen::Vector3d& p_world);

/// Ellipsoid value (x - y(t))^T H (x - y(t)) of an obstacle at time t with its semi-axes grown
/// by `inflation` (m); < 1 means inside.
double obstacleEllipsoidValue(const core::Obstacle& obstacle, double t,
                              const Eigen::Vector3d& p_world, double inflation);

class QuadrotorSim {
 public:
  /// Throws std::invalid_argument when params or options are invalid.
  QuadrotorSim(const core::QuadrotorParams& params, const QuadrotorSimOptions& options = {},
               const QuadrotorState& initial = {}, double t0 = 0.0);

  const QuadrotorState& state() const { return state_; }
  void setState(const QuadrotorState& state, double t);
  double time() const { return t_; }
  const core::QuadrotorParams& params() const { return params_; }
  const QuadrotorSimOptions& options() const { return options_; }

  /// Non-owning; collisions are checked against it after every step (nullptr: ground only).
  void setTrack(const core::Track* track) { track_ = track; }

  /// One RK4 step of options().step with the command held (zero-order hold).
  void step(const QuadrotorCommand& command);
  /// round(duration / step) steps.
  void advance(const QuadrotorCommand& command, double duration);

  /// Command after the limits: thrust in [thrust_min, thrust_max], |rate_i| <= body_rate_max.
  QuadrotorCommand saturate(const QuadrotorCommand& command) const;
  /// Time derivative of the state for a saturated command and wind (quaternion part as q').
  struct Derivative {
    Eigen::Vector3d p_dot, v_dot;
    Eigen::Vector4d q_dot;  ///< (w, x, y, z)
    Eigen::Vector3d omega_dot;
    double thrust_dot;
  };
  Derivative derivative(const QuadrotorState& state, const QuadrotorCommand& saturated,
                        const Eigen::Vector3d& wind_world) const;
  /// Drag acceleration (m/s^2) for a state and wind: -R diag(dh,dh,dv) R^T (1 + cp|v_air|) v_air /
  /// m.
  Eigen::Vector3d dragAcceleration(const QuadrotorState& state,
                                   const Eigen::Vector3d& wind_world) const;

  const Eigen::Vector3d& wind() const { return wind_world_; }
  /// Contacts found at the current state (ground, every gate, every obstacle).
  std::vector<Collision> checkCollisions() const;
  /// All contact episodes so far: one entry when contact with an object begins.
  const std::vector<Collision>& collisions() const { return collisions_; }
  double collisionRadius() const;

 private:
  void updateCollisions();

  core::QuadrotorParams params_;
  QuadrotorSimOptions options_;
  QuadrotorState state_;
  double t_ = 0.0;
  const core::Track* track_ = nullptr;
  Eigen::Vector3d wind_world_ = Eigen::Vector3d::Zero();
  std::mt19937 rng_;
  std::vector<Collision> collisions_;
  std::vector<std::pair<Collision::Kind, int>> in_contact_;
};

}  // namespace racer::sim
