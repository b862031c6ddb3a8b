#include "racer/core/piecewise_polynomial.h"

#include <algorithm>
#include <stdexcept>

namespace racer::core {

PiecewisePolynomial::PiecewisePolynomial(double start_time, std::vector<PolynomialPiece> pieces)
    : start_time_(start_time), pieces_(std::move(pieces)) {
  piece_start_.reserve(pieces_.size());
  for (const auto& p : pieces_) {
    if (!(p.duration > 0.0)) throw std::invalid_argument("PiecewisePolynomial: duration <= 0");
    if (p.coeffs.cols() < 1) throw std::invalid_argument("PiecewisePolynomial: empty coeffs");
    piece_start_.push_back(total_duration_);
    total_duration_ += p.duration;
  }
}

int PiecewisePolynomial::locate(double t, double* local_time) const {
  const double rel = t - start_time_;
  // upper_bound finds the first piece starting after rel; the piece before contains rel.
  auto it = std::upper_bound(piece_start_.begin(), piece_start_.end(), rel);
  int idx = static_cast<int>(it - piece_start_.begin()) - 1;
  idx = std::clamp(idx, 0, numPieces() - 1);
  *local_time = rel - piece_start_[idx];
  return idx;
}

Eigen::Vector3d PiecewisePolynomial::evaluatePiece(const PolynomialPiece& piece, double tau,
                                                   int order) {
  const int n = static_cast<int>(piece.coeffs.cols());
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  // Horner on the differentiated polynomial: d^r/dt^r c_k t^k = k!/(k-r)! c_k t^(k-r).
  for (int k = n - 1; k >= order; --k) {
    double factor = 1.0;
    for (int j = 0; j < order; ++j) factor *= static_cast<double>(k - j);
    out = out * tau + factor * piece.coeffs.col(k);
  }
  return out;
}

Eigen::Vector3d PiecewisePolynomial::evaluate(double t, int order) const {
  if (pieces_.empty()) throw std::logic_error("PiecewisePolynomial::evaluate on empty trajectory");
  double tau = 0.0;
  const int idx = locate(t, &tau);
  return evaluatePiece(pieces_[idx], tau, order);
}

std::vector<Eigen::Vector3d> PiecewisePolynomial::sample(int n, int order) const {
  std::vector<Eigen::Vector3d> out;
  if (n < 2 || pieces_.empty()) return out;
  out.reserve(n);
  for (int i = 0; i < n; ++i) {
    const double t = start_time_ + total_duration_ * static_cast<double>(i) / (n - 1);
    out.push_back(evaluate(t, order));
  }
  return out;
}

}  // namespace racer::core
