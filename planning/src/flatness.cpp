#include "racer/planning/flatness.h"

#include <algorithm>
#include <cmath>

namespace racer::planning {

void FlatnessMap::reset(const core::QuadrotorParams& params, double speed_smoothing) {
  mass_ = params.mass;
  gravity_ = params.gravity;
  drag_ = params.drag;
  eps_ = speed_smoothing;
}

void FlatnessMap::forward(const Eigen::Vector3d& vel, const Eigen::Vector3d& acc,
                          const Eigen::Vector3d& jerk, double yaw, double yaw_rate, double* thrust,
                          Eigen::Vector4d* quat, Eigen::Vector3d* omega) {
  const double dh = drag_.dh, cp = drag_.cp;
  v_ = vel;
  a_ = acc;

  // Published drag map (Wang et al. 2022, rotor drag with a (1 + cp |v|) speed factor):
  // w = (1 + cp |v|_e) v, thrust direction z_u = a + (dh / m) w + g e3.
  speed_ = std::sqrt(vel.squaredNorm() + eps_);
  speed_factor_ = 1.0 + cp * speed_;
  w_ = speed_factor_ * vel;
  dh_over_m_ = dh / mass_;
  zu_ = acc + dh_over_m_ * w_;
  zu_.z() += gravity_;
  zu_norm_ = zu_.norm();
  zu_floored_ = zu_norm_ < kFreeFallFloor;
  zu_norm_eff_ = zu_floored_ ? kFreeFallFloor : zu_norm_;
  if (zu_norm_ > 0.0) {
    z_ = zu_ / zu_norm_;
  } else {
    z_ = Eigen::Vector3d::UnitZ();
  }

  // w' = (1 + cp |v|_e) a + cp (v.a / |v|_e) v;  z_u' = j + (dh / m) w';
  // z_b' = (I - z z^T) z_u' / |z_u|.
  dgain_ = cp * vel.dot(acc) / speed_;
  dzu_ = jerk + dh_over_m_ * (speed_factor_ * acc + dgain_ * vel);
  dz_ = (dzu_ - z_ * z_.dot(dzu_)) / zu_norm_eff_;

  // Collective thrust f = z . (m (a + g e3) + dv w) = m |z_u| + (dv - dh) z . w.
  if (thrust != nullptr) *thrust = mass_ * zu_norm_ + (drag_.dv - dh) * z_.dot(w_);

  // Hopf tilt, then yaw about body z.
  const double one_plus_z3 = 1.0 + z_.z();
  p_floored_ = one_plus_z3 < kInvertedFloor;
  p_ = p_floored_ ? kInvertedFloor : one_plus_z3;
  tilt_den_ = std::sqrt(2.0 * p_);
  yaw_ = yaw;
  if (yaw == 0.0) {  // the planner's case (yaw is free): skip four trig calls, same values
    cos_half_ = cos_yaw_ = 1.0;
    sin_half_ = sin_yaw_ = 0.0;
  } else {
    cos_half_ = std::cos(0.5 * yaw);
    sin_half_ = std::sin(0.5 * yaw);
    cos_yaw_ = std::cos(yaw);
    sin_yaw_ = std::sin(yaw);
  }
  if (quat != nullptr) {
    const double t0 = 0.5 * tilt_den_, t1 = -z_.y() / tilt_den_, t2 = z_.x() / tilt_den_;
    (*quat)(0) = t0 * cos_half_;
    (*quat)(1) = t1 * cos_half_ + t2 * sin_half_;
    (*quat)(2) = t2 * cos_half_ - t1 * sin_half_;
    (*quat)(3) = t0 * sin_half_;
  }

  const double c = cos_yaw_, s = sin_yaw_;
  rz_ = dz_.z() / p_;
  omega_.x() = dz_.x() * s - dz_.y() * c - (z_.x() * s - z_.y() * c) * rz_;
  omega_.y() = dz_.x() * c + dz_.y() * s - (z_.x() * c + z_.y() * s) * rz_;
  omega_.z() = (z_.y() * dz_.x() - z_.x() * dz_.y()) / p_ + yaw_rate;
  if (omega != nullptr) *omega = omega_;
}

void FlatnessMap::backward(double grad_thrust, const Eigen::Vector4d& grad_quat,
                           const Eigen::Vector3d& grad_omega, Eigen::Vector3d* grad_vel,
                           Eigen::Vector3d* grad_acc, Eigen::Vector3d* grad_jerk, double* grad_yaw,
                           double* grad_yaw_rate) const {
  backward(grad_thrust, grad_quat, grad_omega, Eigen::Vector3d::Zero(), grad_vel, grad_acc,
           grad_jerk, grad_yaw, grad_yaw_rate);
}

void FlatnessMap::backward(double grad_thrust, const Eigen::Vector4d& grad_quat,
                           const Eigen::Vector3d& grad_omega,
                           const Eigen::Vector3d& grad_body_z_rate, Eigen::Vector3d* grad_vel,
                           Eigen::Vector3d* grad_acc, Eigen::Vector3d* grad_jerk, double* grad_yaw,
                           double* grad_yaw_rate) const {
  const double dh = drag_.dh, dv = drag_.dv, cp = drag_.cp;
  const double c = cos_yaw_, s = sin_yaw_, p = p_;
  const double z0 = z_.x(), z1 = z_.y();

  // --- body rates -> (z, z', yaw, yaw_rate)
  const double g_w0 = grad_omega.x(), g_w1 = grad_omega.y(), g_w2 = grad_omega.z();
  const double g_rz = -g_w0 * (z0 * s - z1 * c) - g_w1 * (z0 * c + z1 * s);
  Eigen::Vector3d g_dz;
  g_dz.x() = g_w0 * s + g_w1 * c + g_w2 * z1 / p;
  g_dz.y() = -g_w0 * c + g_w1 * s - g_w2 * z0 / p;
  g_dz.z() = g_rz / p;
  g_dz += grad_body_z_rate;
  Eigen::Vector3d g_z;
  g_z.x() = -(g_w0 * s + g_w1 * c) * rz_ - g_w2 * dz_.y() / p;
  g_z.y() = (g_w0 * c - g_w1 * s) * rz_ + g_w2 * dz_.x() / p;
  double g_p = -g_rz * rz_ / p - g_w2 * (z1 * dz_.x() - z0 * dz_.y()) / (p * p);
  double g_yaw = g_w0 * omega_.y() - g_w1 * omega_.x();
  if (grad_yaw_rate != nullptr) *grad_yaw_rate = g_w2;

  // --- quaternion -> (z, yaw)
  const double t0 = 0.5 * tilt_den_, t1 = -z1 / tilt_den_, t2 = z0 / tilt_den_;
  const double g_t0 = grad_quat(0) * cos_half_ + grad_quat(3) * sin_half_;
  const double g_t1 = grad_quat(1) * cos_half_ - grad_quat(2) * sin_half_;
  const double g_t2 = grad_quat(1) * sin_half_ + grad_quat(2) * cos_half_;
  const double g_ch = grad_quat(0) * t0 + grad_quat(1) * t1 + grad_quat(2) * t2;
  const double g_sh = grad_quat(1) * t2 - grad_quat(2) * t1 + grad_quat(3) * t0;
  g_yaw += 0.5 * (cos_half_ * g_sh - sin_half_ * g_ch);
  const double inv_den = 1.0 / tilt_den_;
  const double g_den = 0.5 * g_t0 + (g_t1 * z1 - g_t2 * z0) * inv_den * inv_den;
  g_z.x() += g_t2 * inv_den;
  g_z.y() -= g_t1 * inv_den;
  g_p += g_den * inv_den;  // d sqrt(2 p) / dp = 1 / sqrt(2 p)
  if (grad_yaw != nullptr) *grad_yaw = g_yaw;
  g_z.z() = p_floored_ ? 0.0 : g_p;  // p = 1 + z3 unless floored

  // --- thrust f = m |z_u| + (dv - dh) z . w
  const double g_n = mass_ * grad_thrust;
  g_z += ((dv - dh) * grad_thrust) * w_;
  Eigen::Vector3d g_w = ((dv - dh) * grad_thrust) * z_;

  // --- z' = (dz_u - z (z . dz_u)) / n_eff
  const Eigen::Vector3d g_dzu = (g_dz - z_ * z_.dot(g_dz)) / zu_norm_eff_;
  g_z -= (z_.dot(dzu_) * g_dz + dzu_ * z_.dot(g_dz)) / zu_norm_eff_;
  const double g_n_eff = -dz_.dot(g_dz) / zu_norm_eff_;

  // --- z = z_u / |z_u|, |z_u|, n_eff -> z_u
  Eigen::Vector3d g_zu = z_ * g_n;
  if (!zu_floored_) {
    g_zu += (g_z - z_ * z_.dot(g_z)) / zu_norm_;
    g_zu += z_ * g_n_eff;
  }

  // --- z_u' = j + (dh/m) (W a + h v),  z_u = a + (dh/m) W v + g e3,
  //     W = 1 + cp |v|_e,  h = cp (v.a) / |v|_e
  if (grad_jerk != nullptr) *grad_jerk = g_dzu;
  const Eigen::Vector3d g_dw = dh_over_m_ * g_dzu;
  g_w += dh_over_m_ * g_zu;
  Eigen::Vector3d g_a = g_zu + speed_factor_ * g_dw;
  const double g_factor = g_dw.dot(a_) + g_w.dot(v_);
  const double g_h = g_dw.dot(v_);
  Eigen::Vector3d g_v = speed_factor_ * g_w + dgain_ * g_dw;
  const double cp_over_speed = cp / speed_;
  g_v += (cp_over_speed * g_h) * a_;
  g_a += (cp_over_speed * g_h) * v_;
  const double g_speed = cp * g_factor - dgain_ / speed_ * g_h;
  g_v += (g_speed / speed_) * v_;

  if (grad_vel != nullptr) *grad_vel = g_v;
  if (grad_acc != nullptr) *grad_acc = g_a;
}

}  // namespace racer::planning
