#include "racer/planning/flatness_batch.h"

#include <cmath>

namespace racer::planning {
namespace {

using Array = FlatnessBatch::Array;

/// a . b of two per-axis triples, summed in the order of Eigen's Vector3d dot ((x + y) + z),
/// as the scalar map does.
Array dot3(const Array (&a)[3], const Array (&b)[3]) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

}  // namespace

void FlatnessBatch::reset(const core::QuadrotorParams& params, double speed_smoothing) {
  mass_ = params.mass;
  gravity_ = params.gravity;
  eps_ = speed_smoothing;
  drag_ = params.drag;
  for (Array* a : {&speed_, &speed_factor_, &zu_norm_, &zu_norm_eff_, &z_dzu_, &zu_live_, &dgain_,
                   &p_, &p_live_, &tilt_den_, &quat_x_, &quat_y_, &rz_, &thrust_, &g_thrust_})
    a->setZero();
  for (int i = 0; i < 3; ++i)
    for (Array* a : {&vel_[i], &acc_[i], &jerk_[i], &w_[i], &z_[i], &dzu_[i], &dz_[i], &g_quat_[i],
                     &g_omega_[i], &g_bzr_[i], &g_vel_[i], &g_acc_[i], &g_jerk_[i]})
      a->setZero();
}

void FlatnessBatch::forward() {
  // FlatnessMap::forward at yaw 0, one array expression per step (see flatness.h). Every
  // operation is the scalar map's, in its order (divisions stay divisions): the results are
  // the same to the last bit, so batching does not move the planner's iterates.
  const double dh = drag_.dh, cp = drag_.cp, dh_over_m = dh / mass_;
  const Array(&v)[3] = vel_;
  const Array(&a)[3] = acc_;
  speed_ = (dot3(v, v) + eps_).sqrt();
  speed_factor_ = 1.0 + cp * speed_;
  Array zu[3];
  for (int i = 0; i < 3; ++i) {
    w_[i] = speed_factor_ * v[i];
    zu[i] = a[i] + dh_over_m * w_[i];
  }
  zu[2] += gravity_;
  zu_norm_ = dot3(zu, zu).sqrt();
  // Free fall: the scalar map holds z_b constant below kFreeFallFloor and uses the floor
  // in the z_b' Jacobian; zu_live_ is 1 where it does not.
  zu_live_ = (zu_norm_ >= FlatnessMap::kFreeFallFloor).cast<double>();
  zu_norm_eff_ = zu_norm_.max(FlatnessMap::kFreeFallFloor);
  for (int i = 0; i < 3; ++i) z_[i] = zu[i] / zu_norm_;
  for (int k = 0; k < kPoints; ++k)
    if (!(zu_norm_[k] > 0.0)) z_[0][k] = z_[1][k] = 0.0, z_[2][k] = 1.0;

  dgain_ = cp * dot3(v, a) / speed_;
  for (int i = 0; i < 3; ++i)
    dzu_[i] = jerk_[i] + dh_over_m * (speed_factor_ * a[i] + dgain_ * v[i]);
  z_dzu_ = dot3(z_, dzu_);
  for (int i = 0; i < 3; ++i) dz_[i] = (dzu_[i] - z_[i] * z_dzu_) / zu_norm_eff_;

  thrust_ = mass_ * zu_norm_ + (drag_.dv - dh) * dot3(z_, w_);

  const Array one_plus_z3 = 1.0 + z_[2];
  p_live_ = (one_plus_z3 >= FlatnessMap::kInvertedFloor).cast<double>();
  p_ = one_plus_z3.max(FlatnessMap::kInvertedFloor);
  tilt_den_ = (2.0 * p_).sqrt();
  quat_x_ = -z_[1] / tilt_den_;
  quat_y_ = z_[0] / tilt_den_;
  rz_ = dz_[2] / p_;
}

void FlatnessBatch::clearGradients() {
  g_thrust_.setZero();
  for (int i = 0; i < 3; ++i) {
    g_quat_[i].setZero();
    g_omega_[i].setZero();
    g_bzr_[i].setZero();
  }
}

void FlatnessBatch::backward() {
  // FlatnessMap::backward at yaw 0 (c = 1, s = 0), step by step in its operation order.
  const double dh = drag_.dh, dv = drag_.dv, cp = drag_.cp, dh_over_m = dh / mass_;
  const Array(&z)[3] = z_;
  const Array(&gw)[3] = g_omega_;
  const Array& p = p_;

  // --- body rates -> (z, z')
  const Array g_rz = gw[0] * z[1] - gw[1] * z[0];
  Array g_dz[3] = {gw[1] + gw[2] * z[1] / p + g_bzr_[0], -gw[0] - gw[2] * z[0] / p + g_bzr_[1],
                   g_rz / p + g_bzr_[2]};
  Array g_z[3] = {-gw[1] * rz_ - gw[2] * dz_[1] / p, gw[0] * rz_ + gw[2] * dz_[0] / p, Array()};
  Array g_p = -g_rz * rz_ / p - gw[2] * (z[1] * dz_[0] - z[0] * dz_[1]) / (p * p);

  // --- quaternion -> z
  const Array inv_den = 1.0 / tilt_den_;
  const Array g_den =
      0.5 * g_quat_[0] + (g_quat_[1] * z[1] - g_quat_[2] * z[0]) * inv_den * inv_den;
  g_z[0] += g_quat_[2] * inv_den;
  g_z[1] -= g_quat_[1] * inv_den;
  g_p += g_den * inv_den;
  g_z[2] = p_live_ * g_p;  // p = 1 + z3 unless floored

  // --- thrust f = m |z_u| + (dv - dh) z . w
  const Array g_n = mass_ * g_thrust_;
  const Array g_along = (dv - dh) * g_thrust_;
  Array g_w[3];
  for (int i = 0; i < 3; ++i) {
    g_z[i] += g_along * w_[i];
    g_w[i] = g_along * z[i];
  }

  // --- z' = (dz_u - z (z . dz_u)) / n_eff
  const Array z_gdz = dot3(z, g_dz);
  Array(&g_dzu)[3] = g_jerk_;  // z_u' = j + ...: the jerk gradient
  for (int i = 0; i < 3; ++i) {
    g_dzu[i] = (g_dz[i] - z[i] * z_gdz) / zu_norm_eff_;
    g_z[i] -= (z_dzu_ * g_dz[i] + dzu_[i] * z_gdz) / zu_norm_eff_;
  }
  const Array g_n_eff = -dot3(dz_, g_dz) / zu_norm_eff_;

  // --- z = z_u / |z_u|, |z_u|, n_eff -> z_u (z held constant in free fall)
  const Array z_gz = dot3(z, g_z);
  const auto live = zu_live_ > 0.0;
  Array g_zu[3];
  for (int i = 0; i < 3; ++i) {
    g_zu[i] = z[i] * g_n;
    g_zu[i] = live.select((g_zu[i] + (g_z[i] - z[i] * z_gz) / zu_norm_) + z[i] * g_n_eff, g_zu[i]);
  }

  // --- z_u' = j + (dh/m) (W a + h v),  z_u = a + (dh/m) W v + g e3
  Array g_dw[3];
  for (int i = 0; i < 3; ++i) {
    g_dw[i] = dh_over_m * g_dzu[i];
    g_w[i] += dh_over_m * g_zu[i];
    g_acc_[i] = g_zu[i] + speed_factor_ * g_dw[i];
  }
  const Array g_factor = dot3(g_dw, acc_) + dot3(g_w, vel_);
  const Array g_h = dot3(g_dw, vel_);
  const Array cp_over_speed = cp / speed_;
  const Array g_speed = cp * g_factor - dgain_ / speed_ * g_h;
  for (int i = 0; i < 3; ++i) {
    g_vel_[i] = speed_factor_ * g_w[i] + dgain_ * g_dw[i];
    g_vel_[i] += (cp_over_speed * g_h) * acc_[i];
    g_acc_[i] += (cp_over_speed * g_h) * vel_[i];
    g_vel_[i] += (g_speed / speed_) * vel_[i];
  }
}

}  // namespace racer::planning
