#pragma once
// MINCO, s = 3 (minimum jerk), 3-D: the unique minimum-energy piecewise quintic through
// waypoints Q with durations T and head/tail states (Wang et al. 2022, "Geometrically
// Constrained Trajectory Optimization for Multicopters", Theorem 2, Eq. 54-55), plus the adjoint
// propagation of user gradients dF/dC, dF/dT to Q, T and the boundary states (ibid. Eq. 60-68).
//
// Coefficient layout: a 6M x 3 matrix; piece i occupies rows 6i..6i+5 holding c_0..c_5
// (ascending powers of the local time tau in [0, T_i]), columns are the x, y, z axes.

#include <Eigen/Core>

#include "racer/core/piecewise_polynomial.h"
#include "racer/planning/banded_system.h"

namespace racer::planning {

/// Banded 6M x 6M MINCO matrix for s = 3 (6 sub- and super-diagonals with the row order used).
using MincoSystem = BandedSystem<6, 6>;

/// 3 x 3 boundary state: columns position, velocity, acceleration.
using BoundaryState = Eigen::Matrix3d;
/// 6M x 3 coefficient matrix, row-major so that one coefficient row (x, y, z) is contiguous.
using CoefficientMatrix = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Gradients of F(C(Q, T, head, tail), T) with respect to the MINCO parameters.
struct MincoGradient {
  Eigen::Matrix3Xd waypoints;  ///< 3 x (M-1)
  Eigen::VectorXd durations;   ///< M
  BoundaryState head;          ///< columns d/dp0, d/dv0, d/da0
  BoundaryState tail;          ///< columns d/dpf, d/dvf, d/daf
};

/// Minimum-jerk MINCO with general durations. Each setParameters() fills and factorises the
/// banded 6M x 6M matrix M(T) in O(M). Buffers are allocated in reset() only.
/// Not thread-safe per instance (propagateGradient uses internal scratch memory).
class Minco {
 public:
  static constexpr int kCoeffsPerPiece = 6;

  /// Allocates for `num_pieces` >= 1 pieces.
  void reset(int num_pieces);
  int numPieces() const { return num_pieces_; }

  /// waypoints: 3 x (M-1); durations: M values > 0. Returns false when the system is singular
  /// (e.g. non-finite input); coefficients are then undefined.
  bool setParameters(const BoundaryState& head, const BoundaryState& tail,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& waypoints,
                     const Eigen::Ref<const Eigen::VectorXd>& durations);

  const CoefficientMatrix& coefficients() const { return coeffs_; }
  const Eigen::VectorXd& durations() const { return durations_; }

  /// Integral of |jerk|^2 over the whole trajectory (no factor 1/2).
  double energy() const;
  /// Adds the partial derivatives of energy() w.r.t. the coefficients (C held as free variables)
  /// and w.r.t. the durations (C held fixed).
  void addEnergyPartials(CoefficientMatrix* grad_coeffs, Eigen::VectorXd* grad_durations) const;

  /// Given partials dF/dC (6M x 3) and dF/dT (M) of a function F(C, T), returns the total
  /// gradients of H(Q, T, head, tail) = F(C(Q, T, head, tail), T).
  void propagateGradient(const CoefficientMatrix& partial_coeffs,
                         const Eigen::VectorXd& partial_durations, MincoGradient* out) const;

  /// The trajectory with its first piece starting at absolute time `start_time`.
  core::PiecewisePolynomial trajectory(double start_time = 0.0) const;

 private:
  int num_pieces_ = 0;
  MincoSystem system_;
  CoefficientMatrix coeffs_;
  Eigen::VectorXd durations_;
  mutable CoefficientMatrix adjoint_;  // scratch for propagateGradient
};

/// Time-uniform MINCO (paper §III-B, Tab. I): M pieces of equal duration T/M. The normalised
/// matrix M(1) is constant for fixed M, so reset() factorises it once (with its sparsity
/// pattern); setParameters() scales the boundary states by S_3(T/M), solves with the constant
/// factors and scales the coefficients back by S_6(M/T). The adjoint uses the same factors.
/// No factorisation or allocation after reset().
class UniformMinco {
 public:
  static constexpr int kCoeffsPerPiece = 6;

  /// Allocates and factorises M(1) for `num_pieces` >= 1 pieces.
  void reset(int num_pieces);
  int numPieces() const { return num_pieces_; }

  /// total_time > 0. Returns false on non-finite input.
  bool setParameters(const BoundaryState& head, const BoundaryState& tail,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& waypoints, double total_time);

  const CoefficientMatrix& coefficients() const { return coeffs_; }
  double totalTime() const { return total_time_; }
  double pieceDuration() const { return piece_duration_; }

  double energy() const;
  /// Adds dE/dC (C free) and dE/dT (C fixed, T the total time) to the outputs.
  void addEnergyPartials(CoefficientMatrix* grad_coeffs, double* grad_total_time) const;

  /// Total gradients of H(Q, T, head, tail) = F(C(...), T) from dF/dC and dF/dT (C fixed);
  /// the result's `durations` has one entry: d/dT of the total time.
  void propagateGradient(const CoefficientMatrix& partial_coeffs, double partial_total_time,
                         MincoGradient* out) const;

  core::PiecewisePolynomial trajectory(double start_time = 0.0) const;

 private:
  int num_pieces_ = 0;
  MincoSystem unit_system_;   // LU of M(1), constant for fixed M
  CoefficientMatrix coeffs_;  // of the time-uniform trajectory (not normalised)
  BoundaryState head_, tail_;
  double total_time_ = 0.0, piece_duration_ = 0.0;
  mutable CoefficientMatrix adjoint_;  // scratch
};

}  // namespace racer::planning
