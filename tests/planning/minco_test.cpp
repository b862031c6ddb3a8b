#include "racer/planning/minco.h"

#include <gtest/gtest.h>

#include <random>

namespace racer::planning {
namespace {

constexpr double kConditionTolerance = 1e-9;  // relative, boundary/waypoint/continuity
constexpr double kEnergyTolerance = 1e-9;     // relative, vs Gauss-Legendre quadrature
constexpr double kGradientTolerance = 1e-5;   // relative, vs central differences
constexpr double kUniformTolerance = 1e-10;   // relative, uniform vs general MINCO
constexpr double kFdRelativeStep = 1e-6;

struct Problem {
  BoundaryState head, tail;
  Eigen::Matrix3Xd waypoints;
  Eigen::VectorXd durations;
};

Problem randomProblem(int pieces, std::mt19937* rng) {
  std::uniform_real_distribution<double> pos(-5.0, 5.0), deriv(-2.0, 2.0), dur(0.5, 2.0);
  Problem p;
  for (int k = 0; k < 3; ++k) {
    p.head(k, 0) = pos(*rng);
    p.tail(k, 0) = pos(*rng);
    for (int d = 1; d < 3; ++d) {
      p.head(k, d) = deriv(*rng);
      p.tail(k, d) = deriv(*rng);
    }
  }
  p.waypoints.resize(3, pieces - 1);
  for (int i = 0; i < pieces - 1; ++i)
    for (int k = 0; k < 3; ++k) p.waypoints(k, i) = pos(*rng);
  p.durations.resize(pieces);
  for (int i = 0; i < pieces; ++i) p.durations[i] = dur(*rng);
  return p;
}

double relativeError(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / std::max(1.0, b.norm());
}

class MincoTest : public ::testing::TestWithParam<int> {};

TEST_P(MincoTest, MeetsBoundaryWaypointAndContinuityConditions) {
  const int pieces = GetParam();
  std::mt19937 rng(1000 + pieces);
  const Problem p = randomProblem(pieces, &rng);
  Minco minco;
  minco.reset(pieces);
  ASSERT_TRUE(minco.setParameters(p.head, p.tail, p.waypoints, p.durations));
  const core::PiecewisePolynomial traj = minco.trajectory(0.0);
  for (int d = 0; d < 3; ++d) {
    EXPECT_LT(relativeError(core::PiecewisePolynomial::evaluatePiece(traj.piece(0), 0.0, d),
                            p.head.col(d)),
              kConditionTolerance);
    const auto& last = traj.piece(pieces - 1);
    EXPECT_LT(relativeError(core::PiecewisePolynomial::evaluatePiece(last, last.duration, d),
                            p.tail.col(d)),
              kConditionTolerance);
  }
  for (int i = 0; i + 1 < pieces; ++i) {
    const auto& a = traj.piece(i);
    const auto& b = traj.piece(i + 1);
    EXPECT_LT(relativeError(core::PiecewisePolynomial::evaluatePiece(a, a.duration, 0),
                            p.waypoints.col(i)),
              kConditionTolerance);
    for (int d = 0; d <= 4; ++d) {  // C4 continuity at junctions
      const Eigen::Vector3d left = core::PiecewisePolynomial::evaluatePiece(a, a.duration, d);
      const Eigen::Vector3d right = core::PiecewisePolynomial::evaluatePiece(b, 0.0, d);
      EXPECT_LT(relativeError(left, right), kConditionTolerance) << "junction " << i << " d" << d;
    }
  }
}

TEST_P(MincoTest, EnergyEqualsQuadratureOfSquaredJerk) {
  const int pieces = GetParam();
  std::mt19937 rng(2000 + pieces);
  const Problem p = randomProblem(pieces, &rng);
  Minco minco;
  minco.reset(pieces);
  ASSERT_TRUE(minco.setParameters(p.head, p.tail, p.waypoints, p.durations));
  const core::PiecewisePolynomial traj = minco.trajectory();
  // 3-point Gauss-Legendre is exact for |jerk|^2 (degree 4) on each piece.
  const double nodes[3] = {-std::sqrt(0.6), 0.0, std::sqrt(0.6)};
  const double weights[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
  double quadrature = 0.0;
  for (const auto& piece : traj.pieces()) {
    for (int q = 0; q < 3; ++q) {
      const double tau = 0.5 * piece.duration * (nodes[q] + 1.0);
      quadrature += 0.5 * piece.duration * weights[q] *
                    core::PiecewisePolynomial::evaluatePiece(piece, tau, 3).squaredNorm();
    }
  }
  EXPECT_NEAR(minco.energy(), quadrature, kEnergyTolerance * quadrature);
}

/// Test objective F(C, T) = energy + <W, C> + <w, T>: exercises both the energy partials and a
/// general dF/dC in the adjoint propagation.
struct TestObjective {
  CoefficientMatrix weight_coeffs;
  Eigen::VectorXd weight_durations;
  double value(const Minco& m) const {
    return m.energy() + (weight_coeffs.array() * m.coefficients().array()).sum() +
           weight_durations.dot(m.durations());
  }
};

TEST_P(MincoTest, GradientsMatchCentralDifferences) {
  const int pieces = GetParam();
  std::mt19937 rng(3000 + pieces);
  const Problem p = randomProblem(pieces, &rng);
  TestObjective f{CoefficientMatrix::Random(6 * pieces, 3), Eigen::VectorXd::Random(pieces)};
  Minco minco;
  minco.reset(pieces);
  ASSERT_TRUE(minco.setParameters(p.head, p.tail, p.waypoints, p.durations));
  CoefficientMatrix gc = f.weight_coeffs;
  Eigen::VectorXd gt = f.weight_durations;
  minco.addEnergyPartials(&gc, &gt);
  MincoGradient grad;
  minco.propagateGradient(gc, gt, &grad);

  auto eval = [&](const Problem& q) {
    Minco m;
    m.reset(pieces);
    EXPECT_TRUE(m.setParameters(q.head, q.tail, q.waypoints, q.durations));
    return f.value(m);
  };
  auto central = [&](auto&& perturb, double scale) {
    const double h = kFdRelativeStep * std::max(1.0, std::abs(scale));
    Problem plus = p, minus = p;
    perturb(plus, h);
    perturb(minus, -h);
    return (eval(plus) - eval(minus)) / (2 * h);
  };
  Eigen::VectorXd fd_t(pieces);
  for (int i = 0; i < pieces; ++i)
    fd_t[i] = central([i](Problem& q, double h) { q.durations[i] += h; }, p.durations[i]);
  EXPECT_LT(relativeError(grad.durations, fd_t), kGradientTolerance);
  Eigen::Matrix3Xd fd_q(3, pieces - 1);
  for (int i = 0; i < pieces - 1; ++i)
    for (int k = 0; k < 3; ++k)
      fd_q(k, i) =
          central([i, k](Problem& q, double h) { q.waypoints(k, i) += h; }, p.waypoints(k, i));
  if (pieces > 1) EXPECT_LT(relativeError(grad.waypoints, fd_q), kGradientTolerance);
  BoundaryState fd_head, fd_tail;
  for (int k = 0; k < 3; ++k)
    for (int d = 0; d < 3; ++d) {
      fd_head(k, d) = central([k, d](Problem& q, double h) { q.head(k, d) += h; }, p.head(k, d));
      fd_tail(k, d) = central([k, d](Problem& q, double h) { q.tail(k, d) += h; }, p.tail(k, d));
    }
  EXPECT_LT(relativeError(grad.head, fd_head), kGradientTolerance);
  EXPECT_LT(relativeError(grad.tail, fd_tail), kGradientTolerance);
}

TEST_P(MincoTest, UniformEqualsGeneralWithEqualDurations) {
  const int pieces = GetParam();
  std::mt19937 rng(4000 + pieces);
  Problem p = randomProblem(pieces, &rng);
  const double total_time = 1.3 * pieces;
  p.durations.setConstant(total_time / pieces);
  Minco general;
  general.reset(pieces);
  ASSERT_TRUE(general.setParameters(p.head, p.tail, p.waypoints, p.durations));
  UniformMinco uniform;
  uniform.reset(pieces);
  ASSERT_TRUE(uniform.setParameters(p.head, p.tail, p.waypoints, total_time));
  EXPECT_LT(relativeError(uniform.coefficients(), general.coefficients()), kUniformTolerance);
  EXPECT_NEAR(uniform.energy(), general.energy(), kUniformTolerance * general.energy());

  // Same objective on both; the uniform time gradient is the sum of the per-piece ones / ...
  const CoefficientMatrix w = CoefficientMatrix::Random(6 * pieces, 3);
  CoefficientMatrix gc_general = w, gc_uniform = w;
  Eigen::VectorXd gt_general = Eigen::VectorXd::Zero(pieces);
  double gt_uniform = 0.0;
  general.addEnergyPartials(&gc_general, &gt_general);
  uniform.addEnergyPartials(&gc_uniform, &gt_uniform);
  EXPECT_LT(relativeError(gc_uniform, gc_general), kUniformTolerance);
  MincoGradient g_general, g_uniform;
  general.propagateGradient(gc_general, gt_general, &g_general);
  uniform.propagateGradient(gc_uniform, gt_uniform, &g_uniform);
  EXPECT_LT(relativeError(g_uniform.waypoints, g_general.waypoints), kUniformTolerance);
  EXPECT_LT(relativeError(g_uniform.head, g_general.head), kUniformTolerance);
  EXPECT_LT(relativeError(g_uniform.tail, g_general.tail), kUniformTolerance);
  // T_i = T / M for all i, so dH/dT = sum_i dH/dT_i / M.
  EXPECT_NEAR(g_uniform.durations[0], g_general.durations.sum() / pieces,
              kUniformTolerance * std::max(1.0, std::abs(g_uniform.durations[0])));
}

TEST_P(MincoTest, UniformGradientsMatchCentralDifferences) {
  const int pieces = GetParam();
  std::mt19937 rng(5000 + pieces);
  const Problem p = randomProblem(pieces, &rng);
  const double total_time = p.durations.sum();
  const CoefficientMatrix w = CoefficientMatrix::Random(6 * pieces, 3);
  const double w_t = 0.7;
  UniformMinco minco;
  minco.reset(pieces);
  ASSERT_TRUE(minco.setParameters(p.head, p.tail, p.waypoints, total_time));
  CoefficientMatrix gc = w;
  double gt = w_t;
  minco.addEnergyPartials(&gc, &gt);
  MincoGradient grad;
  minco.propagateGradient(gc, gt, &grad);

  auto eval = [&](const Problem& q, double T) {
    UniformMinco m;
    m.reset(pieces);
    EXPECT_TRUE(m.setParameters(q.head, q.tail, q.waypoints, T));
    return m.energy() + (w.array() * m.coefficients().array()).sum() + w_t * T;
  };
  auto central = [&](auto&& perturb, double scale) {
    const double h = kFdRelativeStep * std::max(1.0, std::abs(scale));
    Problem plus = p, minus = p;
    double t_plus = total_time, t_minus = total_time;
    perturb(plus, t_plus, h);
    perturb(minus, t_minus, -h);
    return (eval(plus, t_plus) - eval(minus, t_minus)) / (2 * h);
  };
  const double fd_total = central([](Problem&, double& T, double h) { T += h; }, total_time);
  EXPECT_NEAR(grad.durations[0], fd_total, kGradientTolerance * std::max(1.0, std::abs(fd_total)));
  Eigen::Matrix3Xd fd_q(3, pieces - 1);
  for (int i = 0; i < pieces - 1; ++i)
    for (int k = 0; k < 3; ++k)
      fd_q(k, i) = central([i, k](Problem& q, double&, double h) { q.waypoints(k, i) += h; },
                           p.waypoints(k, i));
  if (pieces > 1) EXPECT_LT(relativeError(grad.waypoints, fd_q), kGradientTolerance);
  BoundaryState fd_head, fd_tail;
  for (int k = 0; k < 3; ++k)
    for (int d = 0; d < 3; ++d) {
      fd_head(k, d) =
          central([k, d](Problem& q, double&, double h) { q.head(k, d) += h; }, p.head(k, d));
      fd_tail(k, d) =
          central([k, d](Problem& q, double&, double h) { q.tail(k, d) += h; }, p.tail(k, d));
    }
  EXPECT_LT(relativeError(grad.head, fd_head), kGradientTolerance);
  EXPECT_LT(relativeError(grad.tail, fd_tail), kGradientTolerance);
}

INSTANTIATE_TEST_SUITE_P(PieceCounts, MincoTest, ::testing::Range(1, 21),
                         [](const auto& info) { return "M" + std::to_string(info.param); });

TEST(Minco, RejectsNonFiniteInput) {
  Minco minco;
  minco.reset(2);
  BoundaryState head = BoundaryState::Zero(), tail = BoundaryState::Zero();
  Eigen::Matrix3Xd q = Eigen::Matrix3Xd::Zero(3, 1);
  Eigen::Vector2d durations(1.0, std::nan(""));
  EXPECT_FALSE(minco.setParameters(head, tail, q, durations));
  UniformMinco uniform;
  uniform.reset(2);
  EXPECT_FALSE(uniform.setParameters(head, tail, q, -1.0));
  EXPECT_FALSE(uniform.setParameters(head, tail, q, std::nan("")));
}

}  // namespace
}  // namespace racer::planning
