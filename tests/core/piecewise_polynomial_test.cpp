#include "racer/core/piecewise_polynomial.h"

#include <gtest/gtest.h>

namespace racer::core {
namespace {

constexpr double kTolerance = 1e-12;

TEST(PiecewisePolynomial, EvaluatesDerivativesOfAscendingCoefficients) {
  // x(t) = 1 + 2 t + 3 t^2 + 4 t^3 + 5 t^4 + 6 t^5 on the first piece.
  Eigen::Matrix<double, 3, 6> c = Eigen::Matrix<double, 3, 6>::Zero();
  c.row(0) << 1, 2, 3, 4, 5, 6;
  PiecewisePolynomial traj(10.0, {{2.0, c}, {1.0, c}});
  const double tau = 0.7;
  const double t = 10.0 + tau;
  EXPECT_NEAR(traj.evaluate(t, 0).x(),
              1 + 2 * tau + 3 * tau * tau + 4 * std::pow(tau, 3) + 5 * std::pow(tau, 4) +
                  6 * std::pow(tau, 5),
              kTolerance);
  EXPECT_NEAR(traj.evaluate(t, 1).x(),
              2 + 6 * tau + 12 * tau * tau + 20 * std::pow(tau, 3) + 30 * std::pow(tau, 4),
              kTolerance);
  EXPECT_NEAR(traj.evaluate(t, 2).x(), 6 + 24 * tau + 60 * tau * tau + 120 * std::pow(tau, 3),
              kTolerance);
  EXPECT_NEAR(traj.evaluate(t, 3).x(), 24 + 120 * tau + 360 * tau * tau, kTolerance);
  EXPECT_NEAR(traj.evaluate(t, 4).x(), 120 + 720 * tau, kTolerance);
  // Second piece restarts local time at 0.
  EXPECT_NEAR(traj.evaluate(12.0 + tau, 0).x(), traj.evaluate(t, 0).x(), kTolerance);
  EXPECT_DOUBLE_EQ(traj.endTime(), 13.0);
  double local = 0;
  EXPECT_EQ(traj.locate(12.5, &local), 1);
  EXPECT_NEAR(local, 0.5, kTolerance);
  EXPECT_EQ(traj.sample(5).size(), 5u);
}

TEST(PiecewisePolynomial, RejectsNonPositiveDurations) {
  Eigen::Matrix<double, 3, 6> c = Eigen::Matrix<double, 3, 6>::Zero();
  EXPECT_THROW(PiecewisePolynomial(0.0, {{0.0, c}}), std::invalid_argument);
}

}  // namespace
}  // namespace racer::core
