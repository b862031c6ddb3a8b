#include "racer/core/time_function.h"

#include <gtest/gtest.h>

#include <memory>
#include <random>

namespace racer::core {
namespace {

// Central differences with h = 1e-5 on O(1..10) quantities: truncation ~h^2 * |p'''| ~ 1e-8,
// rounding ~1e-16 / h ~ 1e-11; 1e-6 leaves margin.
constexpr double kFdStep = 1e-5;
constexpr double kFdTolerance = 1e-6;

struct MotionCase {
  std::string name;
  std::function<TimeFunctionPtr()> make;
};

class TimeFunctionTest : public ::testing::TestWithParam<MotionCase> {};

TEST_P(TimeFunctionTest, VelocityAndAccelerationMatchFiniteDifferences) {
  const TimeFunctionPtr f = GetParam().make();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> time(-3.0, 12.0);
  for (int k = 0; k < 200; ++k) {
    const double t = time(rng);
    const KinematicState s = f->evaluate(t);
    const auto p_plus = f->position(t + kFdStep), p_minus = f->position(t - kFdStep);
    const auto v_plus = f->velocity(t + kFdStep), v_minus = f->velocity(t - kFdStep);
    // Skip the kinks of piecewise-linear motion (velocity jumps inside the stencil).
    if ((v_plus - v_minus).norm() > 1e-3 && s.acceleration.isZero()) continue;
    // Relative to the magnitude: extrapolated polynomials grow large.
    EXPECT_LT(((p_plus - p_minus) / (2 * kFdStep) - s.velocity).norm(),
              kFdTolerance * (1.0 + s.velocity.norm()))
        << t;
    EXPECT_LT(((v_plus - v_minus) / (2 * kFdStep) - s.acceleration).norm(),
              kFdTolerance * (1.0 + s.acceleration.norm()))
        << t;
  }
}

const Eigen::Vector3d kCenter(1.0, -2.0, 3.0);

INSTANTIATE_TEST_SUITE_P(
    Motions, TimeFunctionTest,
    ::testing::Values(MotionCase{"static", [] { return std::make_shared<StaticMotion>(kCenter); }},
                      MotionCase{"linear",
                                 [] {
                                   return std::make_shared<LinearMotion>(
                                       kCenter, Eigen::Vector3d(1, 2, -0.5), 0.3);
                                 }},
                      MotionCase{"back_and_forth",
                                 [] {
                                   return std::make_shared<BackAndForthMotion>(
                                       kCenter, Eigen::Vector3d(0, 1, 0), 1.0, 2.0, 0.1);
                                 }},
                      MotionCase{"sinusoid",
                                 [] {
                                   return std::make_shared<SinusoidMotion>(
                                       kCenter, Eigen::Vector3d(0, 0, 2), 0.8, 3.0, 0.4);
                                 }},
                      MotionCase{"circle",
                                 [] {
                                   return std::make_shared<CircleMotion>(
                                       kCenter, Eigen::Vector3d(1, 1, 0), 1.5, 4.0, 0.2);
                                 }},
                      MotionCase{"trajectory",
                                 [] {
                                   // One piece: a random two-piece polynomial jumps at the
                                   // junction.
                                   PolynomialPiece a{1.5, Eigen::Matrix<double, 3, 6>::Random()};
                                   return std::make_shared<TrajectoryMotion>(
                                       PiecewisePolynomial(-1.0, {a}));
                                 }}),
    [](const auto& info) { return info.param.name; });

TEST(BackAndForthMotion, FollowsTriangleWaveOfDesign) {
  // A = 1, v = 2: tri period 4 in x = t v / A, i.e. 2 s. At t = 0 at c moving to +axis.
  const BackAndForthMotion m(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitY(), 1.0, 2.0, 0.0);
  EXPECT_NEAR(m.position(0.0).y(), 0.0, 1e-12);
  EXPECT_NEAR(m.velocity(0.1).y(), 2.0, 1e-12);
  EXPECT_NEAR(m.position(0.5).y(), 1.0, 1e-12);
  EXPECT_NEAR(m.position(1.0).y(), 0.0, 1e-12);
  EXPECT_NEAR(m.velocity(1.0).y(), -2.0, 1e-12);
  EXPECT_NEAR(m.position(1.5).y(), -1.0, 1e-12);
  EXPECT_NEAR(m.position(2.25).y(), 0.5, 1e-12);
  EXPECT_NEAR(m.position(-0.25).y(), -0.5, 1e-12);
}

TEST(CircleMotion, StaysOnCircleInPlaneNormalToAxis) {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.2, 1.0).normalized();
  const CircleMotion m(kCenter, axis, 2.0, 5.0, 0.0);
  for (double t = 0; t < 5; t += 0.37) {
    const Eigen::Vector3d d = m.position(t) - kCenter;
    EXPECT_NEAR(d.norm(), 2.0, 1e-12);
    EXPECT_NEAR(d.dot(axis), 0.0, 1e-12);
    EXPECT_NEAR(m.velocity(t).norm(), 2.0 * 2 * M_PI / 5.0, 1e-12);
  }
}

TEST(SinusoidMotion, PeriodAndAmplitude) {
  const SinusoidMotion m(kCenter, Eigen::Vector3d::UnitX(), 0.7, 2.0, 0.0);
  EXPECT_NEAR(m.position(0.5).x() - kCenter.x(), 0.7, 1e-12);
  EXPECT_NEAR(m.position(2.5).x() - kCenter.x(), 0.7, 1e-12);
  EXPECT_NEAR(m.position(1.0).x() - kCenter.x(), 0.0, 1e-12);
}

}  // namespace
}  // namespace racer::core
