#pragma once
// Piecewise polynomial trajectory in R^3 with ascending coefficients and local time per piece.

#include <Eigen/Core>
#include <vector>

namespace racer::core {

/// One polynomial piece: p(tau) = sum_k coeffs.col(k) * tau^k for tau in [0, duration].
struct PolynomialPiece {
  double duration = 0.0;                            ///< s, > 0
  Eigen::Matrix<double, 3, Eigen::Dynamic> coeffs;  ///< 3 x (degree+1), ascending powers
};

/// A trajectory made of consecutive pieces starting at `start_time` (absolute clock, s).
/// Evaluation outside [start_time, end_time] clamps to the first/last piece and extrapolates
/// its polynomial (so derivatives stay smooth just past the ends).
class PiecewisePolynomial {
 public:
  PiecewisePolynomial() = default;
  PiecewisePolynomial(double start_time, std::vector<PolynomialPiece> pieces);

  bool empty() const { return pieces_.empty(); }
  int numPieces() const { return static_cast<int>(pieces_.size()); }
  const std::vector<PolynomialPiece>& pieces() const { return pieces_; }
  const PolynomialPiece& piece(int i) const { return pieces_[i]; }
  double startTime() const { return start_time_; }
  double endTime() const { return start_time_ + total_duration_; }
  double totalDuration() const { return total_duration_; }

  /// Derivative of order `order` (0 = position, ..., 4 = snap) at absolute time t.
  Eigen::Vector3d evaluate(double t, int order = 0) const;
  Eigen::Vector3d position(double t) const { return evaluate(t, 0); }
  Eigen::Vector3d velocity(double t) const { return evaluate(t, 1); }
  Eigen::Vector3d acceleration(double t) const { return evaluate(t, 2); }
  Eigen::Vector3d jerk(double t) const { return evaluate(t, 3); }

  /// Index of the piece containing absolute time t and the local time in that piece.
  int locate(double t, double* local_time) const;

  /// Samples of one derivative order at n >= 2 evenly spaced times over [start, end].
  std::vector<Eigen::Vector3d> sample(int n, int order = 0) const;

  /// Derivative `order` of the piece polynomial at local time tau (no range check).
  static Eigen::Vector3d evaluatePiece(const PolynomialPiece& piece, double tau, int order);

 private:
  double start_time_ = 0.0;
  double total_duration_ = 0.0;
  std::vector<PolynomialPiece> pieces_;
  std::vector<double> piece_start_;  // local offsets from start_time_
};

}  // namespace racer::core
