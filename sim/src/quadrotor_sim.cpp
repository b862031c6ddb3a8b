#include "racer/sim/quadrotor_sim.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace racer::sim {
namespace {
bool fail(std::string* why, const char* msg) {
  if (why) *why = msg;
  return false;
}

// Hamilton product q (x) (0, w), as a 4-vector (w, x, y, z).
Eigen::Vector4d quaternionRate(const Eigen::Quaterniond& q, const Eigen::Vector3d& omega_body) {
  const Eigen::Quaterniond r =
      q * Eigen::Quaterniond(0.0, omega_body.x(), omega_body.y(), omega_body.z());
  return 0.5 * Eigen::Vector4d(r.w(), r.x(), r.y(), r.z());
}

QuadrotorState addScaled(const QuadrotorState& s, const QuadrotorSim::Derivative& d, double h) {
  QuadrotorState out;
  out.p_world = s.p_world + h * d.p_dot;
  out.v_world = s.v_world + h * d.v_dot;
  out.world_q_body =
      Eigen::Quaterniond(s.world_q_body.w() + h * d.q_dot(0), s.world_q_body.x() + h * d.q_dot(1),
                         s.world_q_body.y() + h * d.q_dot(2), s.world_q_body.z() + h * d.q_dot(3));
  out.omega_body = s.omega_body + h * d.omega_dot;
  out.thrust = s.thrust + h * d.thrust_dot;
  return out;
}
}  // namespace

const char* toString(Collision::Kind kind) {
  switch (kind) {
    case Collision::Kind::kGround:
      return "ground";
    case Collision::Kind::kGate:
      return "gate";
    case Collision::Kind::kObstacle:
      return "obstacle";
  }
  return "unknown";
}

bool QuadrotorSimOptions::isValid(std::string* why) const {
  if (!(std::isfinite(step) && step > 0.0 && step <= 0.05))
    return fail(why, "step: must be in (0, 0.05] s");
  if (!(std::isfinite(rate_gain) && rate_gain > 0.0)) return fail(why, "rate_gain: must be > 0");
  if (!torque_max.allFinite() || !(torque_max.array() > 0.0).all())
    return fail(why, "torque_max: must be three positive numbers");
  if (!std::isfinite(collision_radius)) return fail(why, "collision_radius: must be finite");
  if (!std::isfinite(ground_height)) return fail(why, "ground_height: must be finite");
  if (wind.enabled) {
    if (!wind.mean_world.allFinite()) return fail(why, "wind.mean_world: must be finite");
    if (!(std::isfinite(wind.gust_std) && wind.gust_std >= 0.0))
      return fail(why, "wind.gust_std: must be >= 0");
    if (!(std::isfinite(wind.gust_time_constant) && wind.gust_time_constant > 0.0))
      return fail(why, "wind.gust_time_constant: must be > 0");
  }
  return true;
}

double distanceToGateFrame(const core::Gate& gate, double t, const Eigen::Vector3d& p_world) {
  return gate.frameDistance(t, p_world);
}

double obstacleEllipsoidValue(const core::Obstacle& obstacle, double t,
                              const Eigen::Vector3d& p_world, double inflation) {
  return obstacle.ellipsoidValue(t, p_world, inflation);
}

QuadrotorSim::QuadrotorSim(const core::QuadrotorParams& params, const QuadrotorSimOptions& options,
                           const QuadrotorState& initial, double t0)
    : params_(params), options_(options), rng_(options.wind.seed) {
  std::string why;
  if (!params.isValid(&why)) throw std::invalid_argument("QuadrotorParams." + why);
  if (!options.isValid(&why)) throw std::invalid_argument("QuadrotorSimOptions." + why);
  if (options.wind.enabled) wind_world_ = options.wind.mean_world;
  setState(initial, t0);
}

void QuadrotorSim::setState(const QuadrotorState& state, double t) {
  state_ = state;
  state_.world_q_body.normalize();
  t_ = t;
}

double QuadrotorSim::collisionRadius() const {
  return options_.collision_radius < 0.0 ? params_.arm_length : options_.collision_radius;
}

QuadrotorCommand QuadrotorSim::saturate(const QuadrotorCommand& command) const {
  QuadrotorCommand out;
  out.thrust = std::clamp(std::isfinite(command.thrust) ? command.thrust : 0.0, params_.thrust_min,
                          params_.thrust_max);
  const double r = params_.body_rate_max;
  for (int i = 0; i < 3; ++i)
    out.body_rate(i) =
        std::clamp(std::isfinite(command.body_rate(i)) ? command.body_rate(i) : 0.0, -r, r);
  return out;
}

Eigen::Vector3d QuadrotorSim::dragAcceleration(const QuadrotorState& state,
                                               const Eigen::Vector3d& wind_world) const {
  const Eigen::Matrix3d world_R_body = state.world_q_body.normalized().toRotationMatrix();
  const Eigen::Vector3d v_air_world = state.v_world - wind_world;
  // Published rotor drag (Wang et al. 2022): force -R diag(dh, dh, dv) R^T (1 + cp |v_air|) v_air.
  const Eigen::Vector3d w_body =
      (1.0 + params_.drag.cp * v_air_world.norm()) * (world_R_body.transpose() * v_air_world);
  const Eigen::Vector3d force_body(params_.drag.dh * w_body.x(), params_.drag.dh * w_body.y(),
                                   params_.drag.dv * w_body.z());
  return -(world_R_body * force_body) / params_.mass;
}

QuadrotorSim::Derivative QuadrotorSim::derivative(const QuadrotorState& s,
                                                  const QuadrotorCommand& u,
                                                  const Eigen::Vector3d& wind_world) const {
  Derivative d;
  const Eigen::Quaterniond q = s.world_q_body.normalized();
  const Eigen::Vector3d z_body_world = q * Eigen::Vector3d::UnitZ();
  const double thrust = params_.motor_time_constant > 0.0 ? s.thrust : u.thrust;
  d.p_dot = s.v_world;
  d.v_dot = thrust / params_.mass * z_body_world - params_.gravity * Eigen::Vector3d::UnitZ() +
            dragAcceleration(s, wind_world);
  d.q_dot = quaternionRate(s.world_q_body, s.omega_body);
  // Body-rate loop: tau = J k (w_cmd - w) + w x J w, saturated per axis; Euler's equations.
  const Eigen::Vector3d& J = params_.inertia;
  const Eigen::Vector3d J_omega = J.cwiseProduct(s.omega_body);
  const Eigen::Vector3d gyro = s.omega_body.cross(J_omega);
  const Eigen::Vector3d tau_wanted =
      J.cwiseProduct(options_.rate_gain * (u.body_rate - s.omega_body)) + gyro;
  const Eigen::Vector3d tau =
      tau_wanted.cwiseMax(-options_.torque_max).cwiseMin(options_.torque_max);
  d.omega_dot = (tau - gyro).cwiseQuotient(J);
  d.thrust_dot =
      params_.motor_time_constant > 0.0 ? (u.thrust - s.thrust) / params_.motor_time_constant : 0.0;
  return d;
}

void QuadrotorSim::step(const QuadrotorCommand& command) {
  const QuadrotorCommand u = saturate(command);
  const double h = options_.step;
  // Classic RK4 (Butcher 2008, §23), command and wind held over the step.
  const Derivative k1 = derivative(state_, u, wind_world_);
  const Derivative k2 = derivative(addScaled(state_, k1, 0.5 * h), u, wind_world_);
  const Derivative k3 = derivative(addScaled(state_, k2, 0.5 * h), u, wind_world_);
  const Derivative k4 = derivative(addScaled(state_, k3, h), u, wind_world_);
  Derivative sum;
  sum.p_dot = k1.p_dot + 2.0 * k2.p_dot + 2.0 * k3.p_dot + k4.p_dot;
  sum.v_dot = k1.v_dot + 2.0 * k2.v_dot + 2.0 * k3.v_dot + k4.v_dot;
  sum.q_dot = k1.q_dot + 2.0 * k2.q_dot + 2.0 * k3.q_dot + k4.q_dot;
  sum.omega_dot = k1.omega_dot + 2.0 * k2.omega_dot + 2.0 * k3.omega_dot + k4.omega_dot;
  sum.thrust_dot = k1.thrust_dot + 2.0 * k2.thrust_dot + 2.0 * k3.thrust_dot + k4.thrust_dot;
  state_ = addScaled(state_, sum, h / 6.0);
  state_.world_q_body.normalize();
  if (params_.motor_time_constant <= 0.0) state_.thrust = u.thrust;
  t_ += h;
  if (options_.wind.enabled) {
    // Exact Ornstein-Uhlenbeck transition over h.
    const double a = std::exp(-h / options_.wind.gust_time_constant);
    const double s = options_.wind.gust_std * std::sqrt(1.0 - a * a);
    std::normal_distribution<double> normal(0.0, 1.0);
    for (int i = 0; i < 3; ++i)
      wind_world_(i) = options_.wind.mean_world(i) +
                       a * (wind_world_(i) - options_.wind.mean_world(i)) + s * normal(rng_);
  }
  updateCollisions();
}

void QuadrotorSim::advance(const QuadrotorCommand& command, double duration) {
  const long n = std::lround(duration / options_.step);
  for (long i = 0; i < n; ++i) step(command);
}

std::vector<Collision> QuadrotorSim::checkCollisions() const {
  std::vector<Collision> out;
  const double radius = collisionRadius();
  auto add = [&](Collision::Kind kind, int index) {
    Collision c;
    c.kind = kind;
    c.index = index;
    c.t = t_;
    c.p_world = state_.p_world;
    out.push_back(c);
  };
  if (state_.p_world.z() < options_.ground_height) add(Collision::Kind::kGround, -1);
  if (track_) {
    for (size_t i = 0; i < track_->gates.size(); ++i)
      if (distanceToGateFrame(track_->gates[i], t_, state_.p_world) <= radius)
        add(Collision::Kind::kGate, static_cast<int>(i));
    for (size_t i = 0; i < track_->obstacles.size(); ++i)
      if (obstacleEllipsoidValue(track_->obstacles[i], t_, state_.p_world, radius) < 1.0)
        add(Collision::Kind::kObstacle, static_cast<int>(i));
  }
  return out;
}

void QuadrotorSim::updateCollisions() {
  const std::vector<Collision> now = checkCollisions();
  std::vector<std::pair<Collision::Kind, int>> keys;
  for (const Collision& c : now) {
    const auto key = std::make_pair(c.kind, c.index);
    keys.push_back(key);
    if (std::find(in_contact_.begin(), in_contact_.end(), key) == in_contact_.end())
      collisions_.push_back(c);
  }
  in_contact_ = std::move(keys);
}

}  // namespace racer::sim
