#include "racer/sim/odometry_error.h"

#include <cmath>
#include <stdexcept>

#include "racer/core/random.h"
#include "racer/core/status.h"

namespace racer::sim {
namespace {

Eigen::Matrix3d yawRotation(double yaw) {
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

}  // namespace

bool OdometryErrorOptions::isValid(std::string* why) const {
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!non_negative(drift_per_distance) || drift_per_distance > 1.0)
    return core::fail(why, "drift_per_distance: must be in [0, 1]");
  if (!(std::isfinite(correlation_length) && correlation_length > 0.0))
    return core::fail(why, "correlation_length: must be > 0");
  if (!non_negative(yaw_drift_per_distance) || yaw_drift_per_distance > 0.1)
    return core::fail(why, "yaw_drift_per_distance: must be in [0, 0.1] rad/m");
  if (!non_negative(position_noise_std)) return core::fail(why, "position_noise_std: must be >= 0");
  if (!non_negative(velocity_noise_std)) return core::fail(why, "velocity_noise_std: must be >= 0");
  if (!non_negative(attitude_noise_std) || attitude_noise_std > 0.5)
    return core::fail(why, "attitude_noise_std: must be in [0, 0.5] rad");
  if (!non_negative(rate_noise_std)) return core::fail(why, "rate_noise_std: must be >= 0");
  if (!non_negative(latency) || latency > 1.0)
    return core::fail(why, "latency: must be in [0, 1] s");
  if (!(std::isfinite(history) && history >= latency && history <= 10.0))
    return core::fail(why, "history: must be in [latency, 10] s");
  constexpr double kMaxJump = 100.0;  // m; beyond any track
  if (!std::isfinite(jump_time)) return core::fail(why, "jump_time: must be finite");
  if (!(jump_offset.allFinite() && jump_offset.norm() <= kMaxJump))
    return core::fail(why, "jump_offset: must be finite and at most 100 m");
  return true;
}

OdometryErrorModel::OdometryErrorModel(const OdometryErrorOptions& options, std::uint64_t seed,
                                       double mass, double gravity)
    : options_(options), mass_(mass), gravity_(gravity), rng_(seed ^ 0xA5F1523C9E3779B9ull) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("OdometryErrorOptions." + why);
  if (!(std::isfinite(mass) && mass > 0.0 && std::isfinite(gravity) && gravity > 0.0))
    throw std::invalid_argument("OdometryErrorModel: mass and gravity must be > 0");
  const Eigen::Vector3d direction = core::drawVector3(normal_, rng_);
  drift_direction_ = direction.norm() > 1e-12 ? direction.normalized() : Eigen::Vector3d::UnitX();
  yaw_bias_ = options_.yaw_drift_per_distance * normal_(rng_);
}

core::QuadrotorState OdometryErrorModel::report(const core::QuadrotorState& truth) {
  if (!options_.enabled) return truth;
  auto noise = [&](double std_dev) {
    const double x = normal_(rng_), y = normal_(rng_), z = normal_(rng_);
    return Eigen::Vector3d(std_dev * x, std_dev * y, std_dev * z);
  };
  const Eigen::Matrix3d odom_R_world = yawRotation(yaw_error_);
  core::QuadrotorState s = truth;
  s.p_world = p_odom_ + noise(options_.position_noise_std);
  s.v_world = odom_R_world * truth.v_world +
              options_.drift_per_distance * truth.v_world.norm() * drift_direction_ +
              noise(options_.velocity_noise_std);
  const Eigen::Vector3d theta = noise(options_.attitude_noise_std);
  Eigen::Quaterniond q = Eigen::Quaterniond(odom_R_world) * truth.world_q_body.normalized();
  if (theta.norm() > 0.0)
    q = q * Eigen::Quaterniond(Eigen::AngleAxisd(theta.norm(), theta.normalized()));
  s.world_q_body = q.normalized();
  s.omega_body = truth.omega_body + noise(options_.rate_noise_std);
  return s;
}

void OdometryErrorModel::observe(double t, const core::QuadrotorState& truth) {
  if (started_ && !(t > samples_.back().t)) return;
  if (!started_) {
    p_true_ = p_odom_ = truth.p_world;
    started_ = true;
  } else if (options_.enabled) {
    const Eigen::Vector3d dp = truth.p_world - p_true_;
    const double ds = dp.norm();
    p_odom_ += yawRotation(yaw_error_) * dp + options_.drift_per_distance * ds * drift_direction_;
    yaw_error_ += yaw_bias_ * ds;
    distance_ += ds;
    if (ds > 0.0) {  // random walk of the drift direction on the unit sphere
      const Eigen::Vector3d step = core::drawVector3(normal_, rng_);
      const Eigen::Vector3d tangent = step - step.dot(drift_direction_) * drift_direction_;
      drift_direction_ =
          (drift_direction_ + tangent * std::sqrt(ds / options_.correlation_length)).normalized();
    }
    p_true_ = truth.p_world;
    if (!jumped_ && options_.jump_time >= 0.0 && t >= options_.jump_time) {
      p_odom_ += options_.jump_offset;
      jumped_ = true;
    }
  } else {
    distance_ += (truth.p_world - p_true_).norm();
    p_true_ = p_odom_ = truth.p_world;
  }
  samples_.push_back({t, report(truth)});
  while (samples_.size() > 2 && samples_[1].t <= t - options_.history) samples_.pop_front();
}

Eigen::Vector3d OdometryErrorModel::toOdometryFrame(const Eigen::Vector3d& p_world) const {
  if (!options_.enabled) return p_world;
  return p_odom_ + yawRotation(yaw_error_) * (p_world - p_true_);
}

core::QuadrotorState OdometryErrorModel::estimate(double t) const {
  if (samples_.empty()) return core::QuadrotorState();
  const double wanted = options_.enabled ? t - options_.latency : t;
  // Newest sample at or before `wanted` (the oldest kept one when none is).
  auto it = samples_.rbegin();
  while (it != samples_.rend() && it->t > wanted + 1e-12) ++it;
  const Sample& sample = it == samples_.rend() ? samples_.front() : *it;
  core::QuadrotorState s = sample.state;
  if (!options_.enabled || !options_.propagate_latency) return s;
  const double dt = std::max(0.0, t - sample.t);
  // Specific force along the reported body z plus gravity: a = R e3 f / m - g e3.
  const Eigen::Vector3d a_world =
      s.world_q_body.normalized() * Eigen::Vector3d(0.0, 0.0, s.thrust / mass_) -
      Eigen::Vector3d(0.0, 0.0, gravity_);
  s.p_world += s.v_world * dt + 0.5 * a_world * dt * dt;
  s.v_world += a_world * dt;
  const double angle = s.omega_body.norm() * dt;
  if (angle > 0.0)
    s.world_q_body =
        (s.world_q_body * Eigen::Quaterniond(Eigen::AngleAxisd(angle, s.omega_body.normalized())))
            .normalized();
  return s;
}

}  // namespace racer::sim
