#pragma once
// Feed-forward reference from a flat-output trajectory: position, velocity, attitude, thrust and
// body rates with zero yaw, through the drag-aware differential-flatness map (the model of
// quadrotor_model.h; cf. Faessler, Franchi & Scaramuzza 2018 and Wang et al. 2022):
//   w = (1 + cp |v|_e) v,   z_u = a + (dh / m) w + g e3,   z = z_u / |z_u|,
//   f = z . (m (a + g e3) + dv w) = m |z_u| + (dv - dh) z . w
//   z_u' = j + (dh / m) ((1 + cp |v|_e) a + cp (v . a / |v|_e) v),   z' = (I - z z^T) z_u' / |z_u|
// Attitude by the Hopf fibration (Watterson & Kumar 2020), tilt then yaw psi about body z:
//   q = q_tilt (x) (cos psi/2, 0, 0, sin psi/2),  q_tilt = (1 + z3, -z2, z1, 0) / sqrt(2 (1 + z3))
//   omega_x = z1' s - z2' c - (z1 s - z2 c) z3' / (1 + z3)
//   omega_y = z1' c + z2' s - (z1 c + z2 s) z3' / (1 + z3)
//   omega_z = (z2 z1' - z1 z2') / (1 + z3) + psi',        c = cos psi, s = sin psi.
// The default is yaw 0 (the "zero-yaw" map); callers may pass a heading.
// Private to control: planning::FlatnessMap is the planner's own (with gradients).

#include <functional>
#include <memory>

#include "racer/control/quadrotor_model.h"
#include "racer/core/piecewise_polynomial.h"

namespace racer::control {

struct ReferenceSample {
  ModelState state;  ///< p, v, attitude
  ModelInput input;  ///< feed-forward thrust (N) and body rates (rad/s)
};

/// Reference at absolute time t (s).
using ReferenceFunction = std::function<ReferenceSample(double t)>;

class FlatReference {
 public:
  explicit FlatReference(const core::QuadrotorParams& params, double speed_epsilon = 1e-4);

  /// Flat outputs (world frame) -> full reference. Near free fall (|z_u| < 1e-6) the attitude is
  /// kept level and the rates zero; upside-down (z3 ~ -1) is outside the Hopf chart and clamped.
  ReferenceSample evaluate(const Eigen::Vector3d& p, const Eigen::Vector3d& v,
                           const Eigen::Vector3d& a, const Eigen::Vector3d& j, double yaw = 0.0,
                           double yaw_rate = 0.0) const;
  /// Samples a trajectory (shared, immutable) on demand. Past its end (before its start) the
  /// reference continues from the end (start) state with constant acceleration.
  ReferenceFunction forTrajectory(
      std::shared_ptr<const core::PiecewisePolynomial> trajectory) const;

 private:
  core::QuadrotorParams params_;
  double speed_epsilon_;
};

}  // namespace racer::control
