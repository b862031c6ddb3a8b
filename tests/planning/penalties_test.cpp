// Each penalty term on its own: values against closed forms, gradients against finite
// differences (penalty_test_support.h). The accumulator and the flatness chain are in
// penalty_accumulator_test.cpp.
#include "racer/planning/penalties.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "penalty_test_support.h"
#include "racer/planning/flatness.h"

namespace racer::planning {
namespace {

TEST(Penalty, CubicPenaltyValues) {
  double d = -1.0;
  EXPECT_EQ(cubicPenalty(-2.0, &d), 0.0);
  EXPECT_EQ(d, 0.0);
  EXPECT_EQ(cubicPenalty(0.0, &d), 0.0);
  EXPECT_EQ(d, 0.0);
  EXPECT_NEAR(cubicPenalty(2.0, &d), 8.0, kExactTolerance);
  EXPECT_NEAR(d, 12.0, kExactTolerance);
  EXPECT_NEAR(cubicPenalty(0.5, nullptr), 0.125, kExactTolerance);
}

TEST(Penalty, TrapezoidWeights) {
  EXPECT_EQ(trapezoidWeight(0, 4), 0.5);
  EXPECT_EQ(trapezoidWeight(1, 4), 1.0);
  EXPECT_EQ(trapezoidWeight(3, 4), 1.0);
  EXPECT_EQ(trapezoidWeight(4, 4), 0.5);
  EXPECT_EQ(trapezoidWeight(0, 1), 0.5);
  EXPECT_EQ(trapezoidWeight(1, 1), 0.5);
  // Weights sum to kappa: the trapezoid rule integrates constants exactly over T with T/kappa.
  double sum = 0.0;
  for (int j = 0; j <= 16; ++j) sum += trapezoidWeight(j, 16);
  EXPECT_EQ(sum, 16.0);
}

// --- thrust -----------------------------------------------------------------------------------

TEST(ThrustPenalty, ValuesInsideAndOutsideTheLimits) {
  ThrustPenaltyOptions o;
  o.thrust_min = 2.0;
  o.thrust_max = 20.0;
  const ThrustPenalty term(o);
  EXPECT_EQ(term.weight(), 100.0);
  EXPECT_NEAR(term.constraint(withThrust(10.0), nullptr), 1.0 - 81.0, kExactTolerance);
  EXPECT_NEAR(term.constraint(withThrust(25.0), nullptr), 196.0 - 81.0, kExactTolerance);
  EXPECT_NEAR(term.constraint(withThrust(0.0), nullptr), 121.0 - 81.0, kExactTolerance);
  EXPECT_NEAR(term.constraint(withThrust(2.0), nullptr), 0.0, kExactTolerance);
  EXPECT_NEAR(term.constraint(withThrust(20.0), nullptr), 0.0, kExactTolerance);
  PenaltyGradient g;
  term.constraint(withThrust(25.0), &g);
  EXPECT_NEAR(g.thrust, 2.0 * (25.0 - 11.0), kExactTolerance);
}

TEST(ThrustPenalty, FromQuadrotor) {
  core::QuadrotorParams q;
  q.thrust_min = 1.5;
  q.thrust_max = 27.5;
  const ThrustPenalty term(ThrustPenaltyOptions::fromQuadrotor(q));
  EXPECT_LT(term.constraint(withThrust(27.4), nullptr), 0.0);
  EXPECT_GT(term.constraint(withThrust(27.6), nullptr), 0.0);
  EXPECT_LT(term.constraint(withThrust(1.6), nullptr), 0.0);
  EXPECT_GT(term.constraint(withThrust(1.4), nullptr), 0.0);
}

TEST(ThrustPenalty, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(101);
  const ThrustPenalty term({2.0, 20.0, 100.0});
  for (int k = 0; k < kRandomSamples; ++k) expectTermGradientMatches(term, randomSample(&rng));
}

// --- body rate --------------------------------------------------------------------------------

TEST(BodyRatePenalty, ValuesInsideAndOutsideTheLimit) {
  const BodyRatePenalty term({5.0, 100.0});
  PenaltySample s;
  s.flat.omega = Eigen::Vector3d(3, 4, 0);
  EXPECT_NEAR(term.constraint(s, nullptr), 0.0, kExactTolerance);
  s.flat.omega = Eigen::Vector3d(6, 8, 0);
  EXPECT_NEAR(term.constraint(s, nullptr), 75.0, kExactTolerance);
  s.flat.omega = Eigen::Vector3d(1, -2, 2);
  EXPECT_NEAR(term.constraint(s, nullptr), -16.0, kExactTolerance);
}

TEST(BodyRatePenalty, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(102);
  const BodyRatePenalty term({6.0, 100.0});
  for (int k = 0; k < kRandomSamples; ++k) expectTermGradientMatches(term, randomSample(&rng));
}

// --- narrow gap -------------------------------------------------------------------------------

TEST(GapTiltPenalty, ValuesForRolledAttitudes) {
  GapTiltPenaltyOptions o;
  const double roll_des = 0.9;
  o.z_des = 3.0 * Eigen::Vector3d(0, -std::sin(roll_des), std::cos(roll_des));  // normalised
  o.tolerance = 0.05;
  const GapTiltPenalty term(o);
  for (double roll : {0.0, 0.5, 0.9, 1.4}) {
    PenaltySample s;
    s.flat.quat = Eigen::Vector4d(std::cos(roll / 2), std::sin(roll / 2), 0, 0);
    // |R e3 - z_des|^2 = 2 - 2 cos(roll - roll_des) for two unit vectors in the y-z plane.
    EXPECT_NEAR(term.constraint(s, nullptr), 2 - 2 * std::cos(roll - roll_des) - 0.05,
                kExactTolerance)
        << roll;
  }
  PenaltySample level;
  EXPECT_GT(term.constraint(level, nullptr), 0.0);
  const GapTiltPenalty upright(GapTiltPenaltyOptions{});
  EXPECT_NEAR(upright.constraint(level, nullptr), -0.1, kExactTolerance);
}

TEST(GapTiltPenalty, AppliesAroundTheGapGateOnly) {
  GapTiltPenaltyOptions o;
  o.segment = 2;
  o.sample_range = 3;
  const GapTiltPenalty term(o);
  PenaltySample s;
  auto applies = [&](int segment, int index, int kappa) {
    s.segment = segment;
    s.index = index;
    s.samples_in_segment = kappa;
    return term.appliesTo(s);
  };
  for (int j = 0; j <= 10; ++j) {
    EXPECT_EQ(applies(2, j, 10), j <= 3) << j;  // start of segment n_g
    EXPECT_EQ(applies(1, j, 10), j >= 7) << j;  // end of segment n_g - 1
    EXPECT_FALSE(applies(0, j, 10)) << j;
    EXPECT_FALSE(applies(3, j, 10)) << j;
  }
  EXPECT_TRUE(applies(1, 13, 16));  // kappa of the sample's own segment is used
  EXPECT_FALSE(applies(1, 12, 16));
  // A gap at the very start (n_g = 0) only touches segment 0.
  o.segment = 0;
  const GapTiltPenalty first(o);
  s.segment = -1;
  s.index = 10;
  s.samples_in_segment = 10;
  EXPECT_FALSE(first.appliesTo(s));
  s.segment = 0;
  s.index = 3;
  EXPECT_TRUE(first.appliesTo(s));
}

TEST(GapTiltPenalty, FromGateAttitude) {
  core::GateAttitude a;
  a.z_des = Eigen::Vector3d(0, 1, 0);
  a.tolerance = 0.2;
  const GapTiltPenalty term(GapTiltPenaltyOptions::fromGateAttitude(a, 1, 4));
  EXPECT_EQ(term.options().segment, 1);
  EXPECT_EQ(term.options().sample_range, 4);
  EXPECT_NEAR(term.constraint(PenaltySample{}, nullptr), 2.0 - 0.2, kExactTolerance);
}

TEST(GapTiltPenalty, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(103);
  GapTiltPenaltyOptions o;
  o.z_des = Eigen::Vector3d(0.3, -0.5, 0.8);
  const GapTiltPenalty term(o);
  for (int k = 0; k < kRandomSamples; ++k) expectTermGradientMatches(term, randomSample(&rng));
}

// --- obstacle ---------------------------------------------------------------------------------

TEST(EllipsoidObstaclePenalty, ValuesForAStaticEllipsoid) {
  EllipsoidObstaclePenaltyOptions o;
  const Eigen::Vector3d c(1, 2, 3);
  o.motion = std::make_shared<core::StaticMotion>(c);
  o.shape = Eigen::Vector3d(1.0 / 4, 1.0, 1.0 / 9).asDiagonal();  // semi-axes 2, 1, 3
  o.threshold = 1.2;
  const EllipsoidObstaclePenalty term(o);
  PenaltySample s;
  s.pos = c;
  EXPECT_NEAR(term.constraint(s, nullptr), 1.2, kExactTolerance);
  s.pos = c + Eigen::Vector3d(2, 0, 0);  // on the surface
  EXPECT_NEAR(term.constraint(s, nullptr), 0.2, kExactTolerance);
  s.pos = c + Eigen::Vector3d(0, 0, -6);  // twice the semi-axis away
  EXPECT_NEAR(term.constraint(s, nullptr), 1.2 - 4.0, kExactTolerance);
  PenaltyGradient g;
  s.pos = c + Eigen::Vector3d(1, 0.5, 0);
  term.constraint(s, &g);
  EXPECT_NEAR((g.pos - Eigen::Vector3d(-0.5, -1.0, 0.0)).norm(), 0.0, kExactTolerance);
  EXPECT_EQ(g.t, 0.0);
}

TEST(EllipsoidObstaclePenalty, FromObstacleUsesRotationAndPrediction) {
  core::Obstacle ob;
  ob.center = Eigen::Vector3d(0, 0, 2);
  ob.semi_axes = Eigen::Vector3d(3, 1, 1);
  ob.rpy_deg = Eigen::Vector3d(0, 0, 90);  // long axis along world y
  ob.motion = std::make_shared<core::StaticMotion>(ob.center);
  const EllipsoidObstaclePenalty own(EllipsoidObstaclePenaltyOptions::fromObstacle(ob, 1.0));
  PenaltySample s;
  s.pos = ob.center + Eigen::Vector3d(0, 2.9, 0);
  EXPECT_GT(own.constraint(s, nullptr), 0.0);  // inside along the long axis
  s.pos = ob.center + Eigen::Vector3d(2.9, 0, 0);
  EXPECT_LT(own.constraint(s, nullptr), 0.0);  // outside across it
  auto moved = std::make_shared<core::StaticMotion>(Eigen::Vector3d(10, 0, 2));
  const EllipsoidObstaclePenalty predicted(
      EllipsoidObstaclePenaltyOptions::fromObstacle(ob, 1.0, moved));
  s.pos = Eigen::Vector3d(10, 2.9, 2);
  EXPECT_GT(predicted.constraint(s, nullptr), 0.0);
  EXPECT_THROW(EllipsoidObstaclePenalty(EllipsoidObstaclePenaltyOptions{}), std::invalid_argument);
}

TEST(EllipsoidObstaclePenalty, MovingObstacleTimeGradient) {
  EllipsoidObstaclePenaltyOptions o;
  o.motion =
      std::make_shared<core::LinearMotion>(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0), 0.0);
  o.threshold = 1.5;
  const EllipsoidObstaclePenalty term(o);
  PenaltySample s;
  s.pos = Eigen::Vector3d(2, 0, 1);
  s.t = 1.0;  // obstacle at (1, 0, 1), approaching the sample at 1 m/s
  PenaltyGradient g;
  EXPECT_NEAR(term.constraint(s, &g), 1.5 - 1.0, kExactTolerance);
  EXPECT_NEAR(g.t, 2.0, kExactTolerance);  // d/dt (1.5 - (2 - t)^2) = 2 (2 - t)
}

TEST(EllipsoidObstaclePenalty, GradientMatchesFiniteDifferences) {
  std::mt19937 rng(104);
  std::uniform_real_distribution<double> u(-1, 1);
  const Eigen::Matrix3d A = Eigen::Matrix3d::NullaryExpr([&] { return u(rng); });
  const Eigen::Matrix3d H = A * A.transpose() + 0.2 * Eigen::Matrix3d::Identity();
  std::vector<core::TimeFunctionPtr> motions = {
      std::make_shared<core::SinusoidMotion>(Eigen::Vector3d(1, 0, 2), Eigen::Vector3d(0, 1, 0.3),
                                             2.0, 3.0, 0.4),
      std::make_shared<core::CircleMotion>(Eigen::Vector3d(0, 1, 2), Eigen::Vector3d(0.2, 0, 1),
                                           1.5, 4.0, 0.1),
      std::make_shared<core::LinearMotion>(Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(2, -1, 0.5),
                                           0.3)};
  for (const auto& m : motions) {
    EllipsoidObstaclePenaltyOptions o;
    o.motion = m;
    o.shape = H;
    o.threshold = 2.0;
    const EllipsoidObstaclePenalty term(o);
    for (int k = 0; k < kRandomSamples; ++k) expectTermGradientMatches(term, randomSample(&rng));
  }
}

// --- speed ------------------------------------------------------------------------------------

TEST(SpeedPenalty, ValuesAndGradient) {
  const SpeedPenalty term({5.0, 100.0});
  PenaltySample s;
  s.vel = Eigen::Vector3d(3, 0, 4);
  EXPECT_NEAR(term.constraint(s, nullptr), 0.0, kExactTolerance);
  s.vel = Eigen::Vector3d(0, 6, 8);
  EXPECT_NEAR(term.constraint(s, nullptr), 75.0, kExactTolerance);
  s.vel = Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR(term.constraint(s, nullptr), -24.0, kExactTolerance);
  std::mt19937 rng(105);
  for (int k = 0; k < kRandomSamples; ++k) expectTermGradientMatches(term, randomSample(&rng));
}

// --- accumulator ------------------------------------------------------------------------------

TEST(FloorPenalty, ValueAndGradientOfGroundClearance) {
  constexpr double kTolerance = 1e-12;
  FloorPenaltyOptions options;
  options.height = 0.4;
  const FloorPenalty term(options);
  PenaltySample s;
  s.pos = Eigen::Vector3d(1.0, 2.0, 0.1);
  PenaltyGradient g;
  EXPECT_NEAR(term.constraint(s, &g), 0.3, kTolerance);  // 0.3 m below the floor: violated
  s.pos.z() = 2.0;
  EXPECT_LT(term.constraint(s, nullptr), 0.0);  // well above: satisfied
  // G is linear in z: the gradient is exact for any step.
  const double h = 0.25;
  PenaltySample up = s;
  up.pos.z() += h;
  EXPECT_NEAR((term.constraint(up, nullptr) - term.constraint(s, nullptr)) / h, g.pos.z(),
              kTolerance);
  EXPECT_EQ(g.pos.x(), 0.0);
  EXPECT_EQ(g.t, 0.0);
  EXPECT_DOUBLE_EQ(term.weight(), options.weight);
}

}  // namespace
}  // namespace racer::planning
