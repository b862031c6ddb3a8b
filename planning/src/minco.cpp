#include "racer/planning/minco.h"

#include <cmath>
#include <functional>
#include <stdexcept>

namespace racer::planning {
namespace {

/// Powers T^0..T^5.
struct Powers {
  double t[6];
  explicit Powers(double T) {
    t[0] = 1.0;
    for (int k = 1; k < 6; ++k) t[k] = t[k - 1] * T;
  }
};

/// Writes the block rows of M(T) for a piece of duration T (Wang et al. 2022, Eq. 54): the
/// junction after piece i (jerk, snap continuity, waypoint, p, v, a continuity), or the tail.
/// Row order as in the reference implementation keeps the no-pivot LU stable.
void fillJunction(MincoSystem& A, int i, const Powers& p) {
  const int r = 6 * i + 3, c = 6 * i;
  const double* t = p.t;
  A(r, c + 3) = 6.0;
  A(r, c + 4) = 24.0 * t[1];
  A(r, c + 5) = 60.0 * t[2];
  A(r, c + 9) = -6.0;
  A(r + 1, c + 4) = 24.0;
  A(r + 1, c + 5) = 120.0 * t[1];
  A(r + 1, c + 10) = -24.0;
  for (int k = 0; k < 6; ++k) {
    A(r + 2, c + k) = t[k];
    A(r + 3, c + k) = t[k];
  }
  A(r + 3, c + 6) = -1.0;
  for (int k = 1; k < 6; ++k) A(r + 4, c + k) = k * t[k - 1];
  A(r + 4, c + 7) = -1.0;
  for (int k = 2; k < 6; ++k) A(r + 5, c + k) = k * (k - 1) * t[k - 2];
  A(r + 5, c + 8) = -2.0;
}

void fillHead(MincoSystem& A) {
  A(0, 0) = 1.0;
  A(1, 1) = 1.0;
  A(2, 2) = 2.0;
}

void fillTail(MincoSystem& A, int num_pieces, const Powers& p) {
  const int r = 6 * num_pieces - 3, c = 6 * (num_pieces - 1);
  for (int k = 0; k < 6; ++k) A(r, c + k) = p.t[k];
  for (int k = 1; k < 6; ++k) A(r + 1, c + k) = k * p.t[k - 1];
  for (int k = 2; k < 6; ++k) A(r + 2, c + k) = k * (k - 1) * p.t[k - 2];
}

/// Derivatives of order 1..4 of a piece (rows 6i..6i+5 of C) at local time T.
struct PieceDerivatives {
  Eigen::RowVector3d vel, acc, jerk, snap, crackle;
};

PieceDerivatives derivativesAt(const CoefficientMatrix& C, int i, const Powers& p) {
  const auto c = [&](int k) { return C.row(6 * i + k); };
  const double* t = p.t;
  PieceDerivatives d;
  d.vel = c(1) + 2.0 * t[1] * c(2) + 3.0 * t[2] * c(3) + 4.0 * t[3] * c(4) + 5.0 * t[4] * c(5);
  d.acc = 2.0 * c(2) + 6.0 * t[1] * c(3) + 12.0 * t[2] * c(4) + 20.0 * t[3] * c(5);
  d.jerk = 6.0 * c(3) + 24.0 * t[1] * c(4) + 60.0 * t[2] * c(5);
  d.snap = 24.0 * c(4) + 120.0 * t[1] * c(5);
  d.crackle = 120.0 * c(5);
  return d;
}

/// Integral over [0, T] of |jerk|^2 for piece i.
double pieceEnergy(const CoefficientMatrix& C, int i, const Powers& p) {
  const auto c3 = C.row(6 * i + 3), c4 = C.row(6 * i + 4), c5 = C.row(6 * i + 5);
  const double* t = p.t;
  return 36.0 * c3.squaredNorm() * t[1] + 144.0 * c3.dot(c4) * t[2] +
         192.0 * c4.squaredNorm() * t[3] + 240.0 * c3.dot(c5) * t[3] + 720.0 * c4.dot(c5) * t[4] +
         720.0 * c5.squaredNorm() * t[5];
}

/// Adds d(pieceEnergy)/dC to g; returns d(pieceEnergy)/dT (= |jerk(T)|^2).
double addPieceEnergyPartials(const CoefficientMatrix& C, int i, const Powers& p,
                              CoefficientMatrix* g) {
  const auto c3 = C.row(6 * i + 3), c4 = C.row(6 * i + 4), c5 = C.row(6 * i + 5);
  const double* t = p.t;
  g->row(6 * i + 3) += 72.0 * c3 * t[1] + 144.0 * c4 * t[2] + 240.0 * c5 * t[3];
  g->row(6 * i + 4) += 144.0 * c3 * t[2] + 384.0 * c4 * t[3] + 720.0 * c5 * t[4];
  g->row(6 * i + 5) += 240.0 * c3 * t[3] + 720.0 * c4 * t[4] + 1440.0 * c5 * t[5];
  const Eigen::RowVector3d jerk = 6.0 * c3 + 24.0 * t[1] * c4 + 60.0 * t[2] * c5;
  return jerk.squaredNorm();
}

/// Sum over the rows of M that depend on T_i of  G.row(r) . (dM/dT_i C).row(r)
/// (Wang et al. 2022, Eq. 68).
double adjointDurationTerm(const CoefficientMatrix& C, const CoefficientMatrix& G, int i,
                           int num_pieces, const Powers& p) {
  const PieceDerivatives d = derivativesAt(C, i, p);
  if (i < num_pieces - 1) {
    const int r = 6 * i + 3;
    return G.row(r).dot(d.snap) + G.row(r + 1).dot(d.crackle) + G.row(r + 2).dot(d.vel) +
           G.row(r + 3).dot(d.vel) + G.row(r + 4).dot(d.acc) + G.row(r + 5).dot(d.jerk);
  }
  const int r = 6 * num_pieces - 3;
  return G.row(r).dot(d.vel) + G.row(r + 1).dot(d.acc) + G.row(r + 2).dot(d.jerk);
}

void fillRightHandSide(const BoundaryState& head, const BoundaryState& tail,
                       const Eigen::Ref<const Eigen::Matrix3Xd>& waypoints, int num_pieces,
                       CoefficientMatrix* b) {
  // Only the waypoint row of each junction is non-zero (continuity rows are homogeneous).
  b->topRows<3>() = head.transpose();
  for (int i = 0; i < num_pieces - 1; ++i) {
    b->middleRows<2>(6 * i + 3).setZero();
    b->row(6 * i + 5) = waypoints.col(i).transpose();
    b->middleRows<3>(6 * i + 6).setZero();
  }
  b->bottomRows<3>() = tail.transpose();
}

core::PiecewisePolynomial toTrajectory(const CoefficientMatrix& C, int num_pieces,
                                       const std::function<double(int)>& duration,
                                       double start_time) {
  std::vector<core::PolynomialPiece> pieces(num_pieces);
  for (int i = 0; i < num_pieces; ++i) {
    pieces[i].duration = duration(i);
    pieces[i].coeffs = C.middleRows<6>(6 * i).transpose();
  }
  return core::PiecewisePolynomial(start_time, std::move(pieces));
}

void checkShapes(int num_pieces, const Eigen::Ref<const Eigen::Matrix3Xd>& waypoints) {
  if (num_pieces < 1) throw std::logic_error("MINCO used before reset()");
  if (waypoints.cols() != num_pieces - 1)
    throw std::invalid_argument("MINCO: waypoint count must be pieces - 1");
}

}  // namespace

// ---------------------------------------------------------------- general durations

void Minco::reset(int num_pieces) {
  if (num_pieces < 1) throw std::invalid_argument("Minco::reset: num_pieces must be >= 1");
  num_pieces_ = num_pieces;
  system_.resize(6 * num_pieces);
  // Structure of the factors from generic (non-cancelling) durations; it is the same for all T.
  fillHead(system_);
  for (int i = 0; i < num_pieces; ++i) {
    const Powers generic(0.7316 + 0.1913 * (i % 7));
    if (i < num_pieces - 1)
      fillJunction(system_, i, generic);
    else
      fillTail(system_, num_pieces, generic);
  }
  if (!system_.factorize()) throw std::logic_error("Minco: generic M(T) is singular");
  system_.analyzePattern();
  coeffs_.setZero(6 * num_pieces, 3);
  adjoint_.setZero(6 * num_pieces, 3);
  durations_.setZero(num_pieces);
}

bool Minco::setParameters(const BoundaryState& head, const BoundaryState& tail,
                          const Eigen::Ref<const Eigen::Matrix3Xd>& waypoints,
                          const Eigen::Ref<const Eigen::VectorXd>& durations) {
  checkShapes(num_pieces_, waypoints);
  if (durations.size() != num_pieces_)
    throw std::invalid_argument("Minco: duration count must equal pieces");
  durations_ = durations;
  system_.setZero();
  fillHead(system_);
  for (int i = 0; i < num_pieces_ - 1; ++i) fillJunction(system_, i, Powers(durations[i]));
  fillTail(system_, num_pieces_, Powers(durations[num_pieces_ - 1]));
  fillRightHandSide(head, tail, waypoints, num_pieces_, &coeffs_);
  if (!system_.factorize()) return false;
  system_.solve<3>(coeffs_.data());
  return coeffs_.allFinite();
}

double Minco::energy() const {
  double e = 0.0;
  for (int i = 0; i < num_pieces_; ++i) e += pieceEnergy(coeffs_, i, Powers(durations_[i]));
  return e;
}

void Minco::addEnergyPartials(CoefficientMatrix* grad_coeffs,
                              Eigen::VectorXd* grad_durations) const {
  for (int i = 0; i < num_pieces_; ++i)
    (*grad_durations)[i] += addPieceEnergyPartials(coeffs_, i, Powers(durations_[i]), grad_coeffs);
}

void Minco::propagateGradient(const CoefficientMatrix& partial_coeffs,
                              const Eigen::VectorXd& partial_durations, MincoGradient* out) const {
  // Adjoint: G = M^{-T} dF/dC; then dH/db = G and dH/dT_i = dF/dT_i - tr(G^T dM/dT_i C).
  adjoint_ = partial_coeffs;
  system_.solveTranspose<3>(adjoint_.data());
  const CoefficientMatrix& G = adjoint_;
  out->head = G.topRows<3>().transpose();
  out->tail = G.bottomRows<3>().transpose();
  out->waypoints.resize(3, num_pieces_ - 1);
  for (int i = 0; i < num_pieces_ - 1; ++i) out->waypoints.col(i) = G.row(6 * i + 5).transpose();
  out->durations.resize(num_pieces_);
  for (int i = 0; i < num_pieces_; ++i) {
    out->durations[i] = partial_durations[i] -
                        adjointDurationTerm(coeffs_, G, i, num_pieces_, Powers(durations_[i]));
  }
}

core::PiecewisePolynomial Minco::trajectory(double start_time) const {
  return toTrajectory(
      coeffs_, num_pieces_, [this](int i) { return durations_[i]; }, start_time);
}

// ---------------------------------------------------------------- time-uniform

void UniformMinco::reset(int num_pieces) {
  if (num_pieces < 1) throw std::invalid_argument("UniformMinco::reset: num_pieces must be >= 1");
  num_pieces_ = num_pieces;
  unit_system_.resize(6 * num_pieces);
  const Powers unit(1.0);
  fillHead(unit_system_);
  for (int i = 0; i < num_pieces - 1; ++i) fillJunction(unit_system_, i, unit);
  fillTail(unit_system_, num_pieces, unit);
  if (!unit_system_.factorize()) throw std::logic_error("UniformMinco: M(1) is singular");
  unit_system_.analyzePattern();  // solves then skip the zeros of the constant factors
  coeffs_.setZero(6 * num_pieces, 3);
  adjoint_.setZero(6 * num_pieces, 3);
}

bool UniformMinco::setParameters(const BoundaryState& head, const BoundaryState& tail,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& waypoints,
                                 double total_time) {
  checkShapes(num_pieces_, waypoints);
  if (!(total_time > 0.0) || !std::isfinite(total_time)) return false;
  total_time_ = total_time;
  const double h = total_time / num_pieces_;
  piece_duration_ = h;
  head_ = head;
  tail_ = tail;
  // Normalised boundary states: S_3(h) scales the k-th derivative by h^k (paper Tab. I).
  const Eigen::Vector3d scale(1.0, h, h * h);
  fillRightHandSide(head * scale.asDiagonal(), tail * scale.asDiagonal(), waypoints, num_pieces_,
                    &coeffs_);
  unit_system_.solve<3>(coeffs_.data());
  // Back to time-uniform coefficients: c_k = cbar_k / h^k (S_6(M/T)).
  const Powers inv(1.0 / h);
  for (int i = 0; i < num_pieces_; ++i)
    for (int k = 1; k < 6; ++k)
      for (int a = 0; a < 3; ++a) coeffs_.data()[3 * (6 * i + k) + a] *= inv.t[k];
  return coeffs_.allFinite();
}

double UniformMinco::energy() const {
  const Powers p(piece_duration_);
  double e = 0.0;
  for (int i = 0; i < num_pieces_; ++i) e += pieceEnergy(coeffs_, i, p);
  return e;
}

void UniformMinco::addEnergyPartials(CoefficientMatrix* grad_coeffs,
                                     double* grad_total_time) const {
  const Powers p(piece_duration_);
  double d_piece = 0.0;
  for (int i = 0; i < num_pieces_; ++i)
    d_piece += addPieceEnergyPartials(coeffs_, i, p, grad_coeffs);
  *grad_total_time += d_piece / num_pieces_;  // every piece lasts T / M
}

void UniformMinco::propagateGradient(const CoefficientMatrix& partial_coeffs,
                                     double partial_total_time, MincoGradient* out) const {
  const double h = piece_duration_;
  const Powers inv(1.0 / h);
  // dF/dh through c_k = cbar_k h^-k with cbar fixed: sum_k -k/h (g_k . c_k).
  const double* g = partial_coeffs.data();
  const double* c = coeffs_.data();
  double* gbar = adjoint_.data();
  double k_weighted = 0.0;  // sum_k k (g_k . c_k)
  for (int i = 0; i < num_pieces_; ++i) {
    for (int k = 0; k < 6; ++k) {
      const int r = 3 * (6 * i + k);
      k_weighted += k * (g[r] * c[r] + g[r + 1] * c[r + 1] + g[r + 2] * c[r + 2]);
      for (int a = 0; a < 3; ++a) gbar[r + a] = g[r + a] * inv.t[k];  // dF/dcbar
    }
  }
  double d_h = -k_weighted * inv.t[1];
  unit_system_.solveTranspose<3>(adjoint_.data());  // G = M(1)^{-T} dF/dcbar
  const CoefficientMatrix& G = adjoint_;
  const int rt = 6 * num_pieces_ - 3;
  // b depends on h through the scaled boundary derivatives h v and h^2 a.
  d_h += G.row(1).dot(head_.col(1)) + 2.0 * h * G.row(2).dot(head_.col(2)) +
         G.row(rt + 1).dot(tail_.col(1)) + 2.0 * h * G.row(rt + 2).dot(tail_.col(2));
  const Eigen::Vector3d scale(1.0, h, h * h);
  out->head = G.topRows<3>().transpose() * scale.asDiagonal();
  out->tail = G.bottomRows<3>().transpose() * scale.asDiagonal();
  out->waypoints.resize(3, num_pieces_ - 1);
  for (int i = 0; i < num_pieces_ - 1; ++i) out->waypoints.col(i) = G.row(6 * i + 5).transpose();
  out->durations.resize(1);
  out->durations[0] = partial_total_time + d_h / num_pieces_;
}

core::PiecewisePolynomial UniformMinco::trajectory(double start_time) const {
  return toTrajectory(
      coeffs_, num_pieces_, [this](int) { return piece_duration_; }, start_time);
}

}  // namespace racer::planning
