#pragma once
// The inequality-constraint terms of the racing planner (paper §IV-B), all implementing
// PenaltyTerm (penalty.h). Each constraint() is allocation-free and thread-safe. Default weights
// are the paper's competition values (lambda_t = lambda_b = 100, lambda_g = lambda_d = 1e4).

#include <Eigen/Core>

#include "racer/core/quadrotor.h"
#include "racer/core/time_function.h"
#include "racer/core/track.h"
#include "racer/planning/penalty.h"

namespace racer::planning {

/// Body z-axis R(q) e3 of a unit quaternion (w, x, y, z), as the polynomial
/// (2(xz + wy), 2(yz - wx), 1 - 2(x^2 + y^2)).
Eigen::Vector3d bodyZAxis(const Eigen::Vector4d& quat);

// ---------------------------------------------------------------------------------------------
struct ThrustPenaltyOptions {
  double thrust_min = 0.0;   ///< collective thrust lower bound f_min, N
  double thrust_max = 30.0;  ///< collective thrust upper bound f_max, N
  double weight = 100.0;     ///< lambda_t
  static ThrustPenaltyOptions fromQuadrotor(const core::QuadrotorParams& q);
};

/// Paper Eq. (physical_limits): G_t = (f - f_m)^2 - f_r^2, f_m = (f_max + f_min)/2,
/// f_r = (f_max - f_min)/2; G_t <= 0 iff f_min <= f <= f_max. Units N^2.
class ThrustPenalty final : public PenaltyTerm {
 public:
  explicit ThrustPenalty(const ThrustPenaltyOptions& options = {});
  const char* name() const override { return "thrust"; }
  double constraint(const PenaltySample& s, PenaltyGradient* grad) const override;
  const ThrustPenaltyOptions& options() const { return options_; }

 private:
  ThrustPenaltyOptions options_;
  double mean_ = 0.0, radius_ = 0.0;
};

// ---------------------------------------------------------------------------------------------
struct BodyRatePenaltyOptions {
  double body_rate_max = 10.0;  ///< omega_max, rad/s (bound on |omega|)
  double weight = 100.0;        ///< lambda_b
  static BodyRatePenaltyOptions fromQuadrotor(const core::QuadrotorParams& q);
};

/// Paper Eq. (physical_limits): G_b = |omega|^2 - omega_max^2 (rad^2/s^2).
class BodyRatePenalty final : public PenaltyTerm {
 public:
  explicit BodyRatePenalty(const BodyRatePenaltyOptions& options = {});
  const char* name() const override { return "body_rate"; }
  double constraint(const PenaltySample& s, PenaltyGradient* grad) const override;
  const BodyRatePenaltyOptions& options() const { return options_; }

 private:
  BodyRatePenaltyOptions options_;
};

// ---------------------------------------------------------------------------------------------
struct GapTiltPenaltyOptions {
  /// n_g: index of the segment that STARTS at the narrow-gap gate, i.e. the gate is crossed at
  /// the junction of segments n_g - 1 and n_g (with segment k ending at the k-th gate ahead,
  /// counted from 0, this is gate n_g - 1).
  int segment = 1;
  /// n_ran: the term applies to j in {0, ..., n_ran} of segment n_g and to
  /// j in {kappa - n_ran, ..., kappa} of segment n_g - 1 (paper Eq. (narrow_gap)).
  int sample_range = 2;
  Eigen::Vector3d z_des = Eigen::Vector3d::UnitZ();  ///< wanted body z-axis (normalised)
  double tolerance = 0.1;                            ///< theta_tol in (0, 1), dimensionless
  double weight = 1.0e4;                             ///< lambda_g
  static GapTiltPenaltyOptions fromGateAttitude(const core::GateAttitude& attitude, int segment,
                                                int sample_range);
};

/// Paper Eq. (narrow_gap): G_g = |R e3 - z_des|^2 - theta_tol, R e3 from the sample quaternion.
class GapTiltPenalty final : public PenaltyTerm {
 public:
  explicit GapTiltPenalty(const GapTiltPenaltyOptions& options = {});
  const char* name() const override { return "gap_tilt"; }
  bool appliesTo(const PenaltySample& s) const override;
  double constraint(const PenaltySample& s, PenaltyGradient* grad) const override;
  const GapTiltPenaltyOptions& options() const { return options_; }

 private:
  GapTiltPenaltyOptions options_;
};

// ---------------------------------------------------------------------------------------------
struct EllipsoidObstaclePenaltyOptions {
  core::TimeFunctionPtr motion;  ///< predicted centre y(t) (absolute clock); required
  /// H (1/m^2, symmetric positive definite): E(x, y) = (x - y)^T H (x - y) < 1 inside.
  Eigen::Matrix3d shape = Eigen::Matrix3d::Identity();
  /// d_thr, dimensionless in units of E: 1 is the surface; > 1 keeps a margin (E scales with
  /// distance squared, so d_thr = (1 + m)^2 inflates the semi-axes by the factor 1 + m).
  double threshold = 1.0;
  double weight = 1.0e4;  ///< lambda_d
  /// Shape from the obstacle's semi-axes and orientation; the motion is `prediction` when
  /// given, else the obstacle's own motion.
  static EllipsoidObstaclePenaltyOptions fromObstacle(const core::Obstacle& obstacle,
                                                      double threshold,
                                                      core::TimeFunctionPtr prediction = nullptr);
};

/// Paper Eq. (dynamic): G_d = d_thr - (p - y(t))^T H (p - y(t)). Gradient w.r.t. pos and w.r.t.
/// the explicit time t through y'(t) (the predicted obstacle velocity).
class EllipsoidObstaclePenalty final : public PenaltyTerm {
 public:
  /// Throws std::invalid_argument when options.motion is null.
  explicit EllipsoidObstaclePenalty(EllipsoidObstaclePenaltyOptions options);
  const char* name() const override { return "obstacle"; }
  double constraint(const PenaltySample& s, PenaltyGradient* grad) const override;
  const EllipsoidObstaclePenaltyOptions& options() const { return options_; }

 private:
  EllipsoidObstaclePenaltyOptions options_;
};

// ---------------------------------------------------------------------------------------------
struct SpeedPenaltyOptions {
  double speed_max = 20.0;  ///< v_max, m/s
  double weight = 100.0;    ///< lambda_v
};

/// Optional speed limit: G_v = |v|^2 - v_max^2 (m^2/s^2).
class SpeedPenalty final : public PenaltyTerm {
 public:
  explicit SpeedPenalty(const SpeedPenaltyOptions& options = {});
  const char* name() const override { return "speed"; }
  double constraint(const PenaltySample& s, PenaltyGradient* grad) const override;
  const SpeedPenaltyOptions& options() const { return options_; }

 private:
  SpeedPenaltyOptions options_;
};

// ---------------------------------------------------------------------------------------------
struct FloorPenaltyOptions {
  double height = 0.3;    ///< z_floor, m: lowest allowed altitude of the trajectory
  double weight = 1.0e6;  ///< lambda_z (G is in metres: keep it well above rho)
};

/// Ground clearance: G_z = z_floor - p_z (m). Not in the paper, whose tracks have no low gates;
/// without it a time-optimal plan dives through the ground on split-S manoeuvres.
class FloorPenalty final : public PenaltyTerm {
 public:
  explicit FloorPenalty(const FloorPenaltyOptions& options = {});
  const char* name() const override { return "floor"; }
  double constraint(const PenaltySample& s, PenaltyGradient* grad) const override;
  const FloorPenaltyOptions& options() const { return options_; }

 private:
  FloorPenaltyOptions options_;
};

}  // namespace racer::planning
