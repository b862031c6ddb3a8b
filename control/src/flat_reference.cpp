#include "racer/control/flat_reference.h"

#include <algorithm>
#include <cmath>

namespace racer::control {

FlatReference::FlatReference(const core::QuadrotorParams& params, double speed_epsilon)
    : params_(params), speed_epsilon_(speed_epsilon) {}

ReferenceSample FlatReference::evaluate(const Eigen::Vector3d& p, const Eigen::Vector3d& v,
                                        const Eigen::Vector3d& a, const Eigen::Vector3d& j,
                                        double yaw, double yaw_rate) const {
  // Published drag map (Wang et al. 2022): w = (1 + cp |v|_e) v, z_u = a + (dh/m) w + g e3.
  const core::DragParams& d = params_.drag;
  const double speed = std::sqrt(v.squaredNorm() + speed_epsilon_);
  const double speed_factor = 1.0 + d.cp * speed;
  const double dh_over_m = d.dh / params_.mass;
  const Eigen::Vector3d w = speed_factor * v;
  const Eigen::Vector3d z_u = a + params_.gravity * Eigen::Vector3d::UnitZ() + dh_over_m * w;
  const Eigen::Vector3d z_u_dot =
      j + dh_over_m * (speed_factor * a + d.cp * (v.dot(a) / speed) * v);
  ReferenceSample r;
  r.state.p_world = p;
  r.state.v_world = v;
  const double n = z_u.norm();
  const Eigen::Quaterniond q_yaw(std::cos(0.5 * yaw), 0.0, 0.0, std::sin(0.5 * yaw));
  if (n < 1e-6) {  // free fall: no thrust direction
    r.input.thrust = 0.0;
    r.state.world_q_body = q_yaw;
    r.input.body_rate = Eigen::Vector3d(0.0, 0.0, yaw_rate);
    return r;
  }
  const Eigen::Vector3d z = z_u / n;
  const Eigen::Vector3d z_dot = (z_u_dot - z * z.dot(z_u_dot)) / n;
  r.input.thrust = params_.mass * n + (d.dv - d.dh) * z.dot(w);  // z . (m (a + g e3) + dv w)
  const double one_plus_z3 = std::max(1.0 + z.z(), 1e-9);
  const double norm = std::sqrt(2.0 * one_plus_z3);
  const Eigen::Quaterniond q_tilt(one_plus_z3 / norm, -z.y() / norm, z.x() / norm, 0.0);
  r.state.world_q_body = (q_tilt * q_yaw).normalized();
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double k = z_dot.z() / one_plus_z3;
  r.input.body_rate =
      Eigen::Vector3d(z_dot.x() * s - z_dot.y() * c - (z.x() * s - z.y() * c) * k,
                      z_dot.x() * c + z_dot.y() * s - (z.x() * c + z.y() * s) * k,
                      (z.y() * z_dot.x() - z.x() * z_dot.y()) / one_plus_z3 + yaw_rate);
  return r;
}

ReferenceFunction FlatReference::forTrajectory(
    std::shared_ptr<const core::PiecewisePolynomial> trajectory) const {
  const FlatReference self = *this;
  return [self, trajectory](double t) {
    // Outside [start, end] the polynomial is not extrapolated (it would diverge): the end state
    // continues with constant acceleration (zero jerk), the start state likewise backwards.
    const double t_clamped = std::clamp(t, trajectory->startTime(), trajectory->endTime());
    const double tau = t - t_clamped;
    const Eigen::Vector3d p = trajectory->position(t_clamped);
    const Eigen::Vector3d v = trajectory->velocity(t_clamped);
    const Eigen::Vector3d a = trajectory->acceleration(t_clamped);
    if (tau == 0.0) return self.evaluate(p, v, a, trajectory->jerk(t_clamped));
    return self.evaluate(p + v * tau + 0.5 * a * tau * tau, v + a * tau, a,
                         Eigen::Vector3d::Zero());
  };
}

}  // namespace racer::control
