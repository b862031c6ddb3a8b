#pragma once
// Motion predictions of tracked gates / obstacles, exposed as core::TimeFunction so that the
// planner can use them directly as g_n(t) and p_d(t) (docs/ARCHITECTURE.md, data flow). Each prediction is
// an immutable snapshot of a filter state at its reference time t0 (absolute clock, s).

#include <Eigen/Core>
#include <vector>

#include "racer/core/time_function.h"

namespace racer::estimation {

/// p(t) = p0 + v0 (t - t0): the constant-velocity model's closed-form prediction.
class ConstantVelocityPrediction final : public core::TimeFunction {
 public:
  ConstantVelocityPrediction(double t0, const Eigen::Vector3d& position_world,
                             const Eigen::Vector3d& velocity_world)
      : t0_(t0), position_world_(position_world), velocity_world_(velocity_world) {}
  core::KinematicState evaluate(double t) const override;

 private:
  double t0_;
  Eigen::Vector3d position_world_, velocity_world_;
};

/// Truncated Fourier series about a centre c with fundamental angular frequency omega (rad/s):
///   p(t0 + tau) = c + sum_k [ d_k cos(k omega tau) + e_k sin(k omega tau) ],  k = 1..K.
/// With K = 1, d_1 = p - c and e_1 = v / omega this is the harmonic oscillator's closed form
/// p(t + tau) = c + (p - c) cos(omega tau) + (v / omega) sin(omega tau). Higher harmonics let the
/// model follow non-sinusoidal periodic motion (a triangle wave's odd harmonics fall as 1/k^2).
class HarmonicPrediction final : public core::TimeFunction {
 public:
  /// displacement[k-1] = d_k, quadrature[k-1] = e_k (world frame, m); omega > 0.
  HarmonicPrediction(double t0, const Eigen::Vector3d& center_world, double omega,
                     std::vector<Eigen::Vector3d> displacement,
                     std::vector<Eigen::Vector3d> quadrature);
  core::KinematicState evaluate(double t) const override;

  double omega() const { return omega_; }
  const Eigen::Vector3d& center() const { return center_world_; }
  /// Peak displacement |d_1 + i e_1| of the fundamental (per axis norm), m.
  Eigen::Vector3d fundamentalAmplitude() const;

 private:
  double t0_;
  Eigen::Vector3d center_world_;
  double omega_;
  std::vector<Eigen::Vector3d> displacement_, quadrature_;
};

}  // namespace racer::estimation
