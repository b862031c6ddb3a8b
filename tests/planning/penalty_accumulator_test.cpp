#if defined(__GNUC__) && !defined(__clang__)
// The counting operator new/delete below pair malloc/free; GCC 12 flags the inlined pairs.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
// PenaltyAccumulator (the sum of weighted cubic penalties per term), the flatness + penalty
// chain, and that the hot paths allocate nothing (counting operator new below).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <memory>
#include <new>
#include <random>

#include "penalty_test_support.h"
#include "racer/core/random.h"
#include "racer/planning/flatness.h"
#include "racer/planning/penalties.h"

// Counts heap allocations in this test program (to check the hot paths allocate nothing).
namespace {
long g_allocations = 0;
}  // namespace
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace racer::planning {
namespace {

TEST(PenaltyAccumulator, SumsWeightedCubicPenaltiesPerTerm) {
  const ThrustPenalty thrust({2.0, 20.0, 10.0});
  const BodyRatePenalty rate({5.0, 3.0});
  GapTiltPenaltyOptions go;
  go.segment = 1;
  go.sample_range = 1;
  go.z_des = Eigen::Vector3d(0, 1, 0);
  go.weight = 7.0;
  const GapTiltPenalty gap(go);
  PenaltyAccumulator acc({&thrust, &rate, nullptr, &gap});
  ASSERT_EQ(acc.terms().size(), 3u);

  PenaltySample s;
  s.flat.thrust = 22.0;                     // G_t = 121 - 81 = 40
  s.flat.omega = Eigen::Vector3d(1, 2, 2);  // G_b = 9 - 25 < 0
  s.segment = 0;                            // gap not applicable
  s.index = 3;
  s.samples_in_segment = 8;
  const double factor = 0.25;
  PenaltyGradient g;
  g.setZero();
  const double unscaled = acc.accumulate(s, factor, &g);
  EXPECT_NEAR(unscaled, 10.0 * 40 * 40 * 40, kExactTolerance);
  EXPECT_NEAR(acc.costs()[0], factor * 10.0 * 40 * 40 * 40, kExactTolerance);
  EXPECT_EQ(acc.costs()[1], 0.0);
  EXPECT_EQ(acc.costs()[2], 0.0);
  EXPECT_NEAR(g.thrust, factor * 10.0 * 3 * 40 * 40 * 2 * (22.0 - 11.0), kExactTolerance);
  EXPECT_EQ(g.omega.norm(), 0.0);
  EXPECT_EQ(acc.violations()[0], 1);
  EXPECT_EQ(acc.violations()[1], 0);
  EXPECT_NEAR(acc.maxConstraint()[1], -16.0, kExactTolerance);
  EXPECT_EQ(acc.maxConstraint()[2], -std::numeric_limits<double>::infinity());

  // Second sample: at the end of segment 0 the gap term applies (level: G_g = 2 - 0.1).
  s.index = 8;
  s.flat.thrust = 10.0;
  const double gap_G = 2.0 - 0.1;
  const double unscaled2 = acc.accumulate(s, factor, &g);
  EXPECT_NEAR(unscaled2, 7.0 * gap_G * gap_G * gap_G, kExactTolerance);
  EXPECT_NEAR(acc.costs()[2], factor * 7.0 * gap_G * gap_G * gap_G, kExactTolerance);
  EXPECT_NEAR(acc.total(), acc.costs()[0] + acc.costs()[2], kExactTolerance);
  EXPECT_GT(g.quat.norm(), 0.0);
  acc.clear();
  EXPECT_EQ(acc.total(), 0.0);
  EXPECT_EQ(acc.violations()[0], 0);
}

TEST(PenaltyAccumulator, JournalReplayedInOrderEqualsTheDirectSumAndStatisticsMerge) {
  // What the planner's evaluation threads rely on: contributions written per sample, then
  // added with addCosts() in the serial order, give the direct sum to the last bit; violation
  // counts and largest constraint values merge from the accumulators that wrote them.
  const ThrustPenalty thrust({2.0, 20.0, 10.0});
  const BodyRatePenalty rate({5.0, 3.0});
  const std::vector<const PenaltyTerm*> terms = {&thrust, &rate};
  PenaltyAccumulator direct(terms), part_a(terms), part_b(terms), merged(terms);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  constexpr int kSamples = 200;
  std::vector<double> journal(kSamples * terms.size());
  for (int k = 0; k < kSamples; ++k) {
    PenaltySample s;
    s.flat.thrust = 30.0 * u(rng);  // outside [2, 20] about 40 % of the time
    s.flat.omega = core::drawVector3(u, rng) * 8.0;
    const double factor = 0.01 + u(rng);
    PenaltyGradient g_direct, g_journal;
    g_direct.setZero();
    g_journal.setZero();
    const double a = direct.accumulate(s, factor, &g_direct);
    PenaltyAccumulator& part = k < kSamples / 2 ? part_a : part_b;
    const double b = part.accumulate(s, factor, &g_journal, &journal[k * terms.size()]);
    EXPECT_EQ(a, b);
    EXPECT_EQ(g_direct.thrust, g_journal.thrust);
    EXPECT_EQ(g_direct.omega, g_journal.omega);
  }
  EXPECT_EQ(part_a.total() + part_b.total(), 0.0) << "journalled costs are not added";
  for (const PenaltyAccumulator* part : {&part_a, &part_b}) merged.mergeStatistics(*part);
  for (int k = 0; k < kSamples; ++k) merged.addCosts(&journal[k * terms.size()]);
  EXPECT_EQ(merged.costs(), direct.costs());
  EXPECT_EQ(merged.violations(), direct.violations());
  EXPECT_EQ(merged.maxConstraint(), direct.maxConstraint());
  EXPECT_GT(direct.violations()[0], 0);
  EXPECT_GT(direct.violations()[1], 0);
}
TEST(PenaltyAccumulator, GradientMatchesFiniteDifferencesOfTheCost) {
  std::mt19937 rng(106);
  const ThrustPenalty thrust({5.0, 18.0, 2.0});
  const BodyRatePenalty rate({4.0, 1.5});
  EllipsoidObstaclePenaltyOptions oo;
  oo.motion = std::make_shared<core::SinusoidMotion>(Eigen::Vector3d(0, 0, 0),
                                                     Eigen::Vector3d(1, 0, 0), 2.0, 3.0, 0.0);
  oo.shape = Eigen::Vector3d(1.0 / 9, 1.0 / 16, 1.0 / 25).asDiagonal();
  oo.threshold = 1.5;
  oo.weight = 5.0;
  const EllipsoidObstaclePenalty obstacle(oo);
  const SpeedPenalty speed({8.0, 0.5});
  const GapTiltPenalty gap(GapTiltPenaltyOptions{});
  const std::vector<const PenaltyTerm*> terms = {&thrust, &rate, &obstacle, &speed, &gap};
  const double factor = 0.0625;
  for (int k = 0; k < kRandomSamples; ++k) {
    PenaltySample s = randomSample(&rng);
    s.pos *= 0.5;  // mostly inside the obstacle
    s.segment = 1;
    s.index = 0;
    s.samples_in_segment = 8;
    PenaltyAccumulator acc(terms);
    PenaltyGradient g;
    g.setZero();
    acc.accumulate(s, factor, &g);
    EXPECT_GT(acc.total(), 0.0);
    auto cost = [&](const PenaltySample& p) {
      PenaltyAccumulator a(terms);
      a.accumulate(p, factor, nullptr);
      return a.total();
    };
    expectGradientMatches(
        cost, [&](int f) { return gradientField(g, f); }, s, "accumulator");
  }
}

TEST(PenaltyAccumulator, PropagatesNaN) {
  const ThrustPenalty thrust({2.0, 20.0, 1.0});
  PenaltyAccumulator acc({&thrust});
  PenaltySample s = withThrust(std::numeric_limits<double>::quiet_NaN());
  EXPECT_TRUE(std::isnan(acc.accumulate(s, 1.0, nullptr)));
  EXPECT_TRUE(std::isnan(acc.total()));
  EXPECT_EQ(acc.violations()[0], 1);
}

// --- chained: flatness forward -> penalties -> flatness backward -----------------------------

TEST(PenaltyChain, FlatnessAndPenaltiesGiveDerivativeGradients) {
  core::QuadrotorParams q;
  q.mass = 0.9;
  q.drag = {0.3, 0.2, 0.02};
  q.thrust_min = 7.0;  // hover needs 8.8 N
  q.thrust_max = 11.0;
  q.body_rate_max = 2.0;
  const ThrustPenalty thrust(ThrustPenaltyOptions::fromQuadrotor(q));
  const BodyRatePenalty rate(BodyRatePenaltyOptions::fromQuadrotor(q));
  GapTiltPenaltyOptions go;
  go.z_des = Eigen::Vector3d(0.4, -0.3, 1.0);
  go.tolerance = 0.02;
  const GapTiltPenalty gap(go);
  const std::vector<const PenaltyTerm*> terms = {&thrust, &rate, &gap};
  const double factor = 0.1;

  // Inputs x = (vel, acc, jerk, yaw, yaw_rate); cost = factor * sum lambda max(G, 0)^3.
  using Input = Eigen::Matrix<double, 11, 1>;
  auto cost = [&](const Input& x, PenaltyGradient* grad, double* gyaw, double* gyaw_rate) {
    FlatnessMap map(q);
    PenaltySample s;
    s.vel = x.segment<3>(0);
    s.acc = x.segment<3>(3);
    s.jerk = x.segment<3>(6);
    s.segment = 1;
    s.index = 1;
    s.samples_in_segment = 8;
    map.forward(s.vel, s.acc, s.jerk, x(9), x(10), &s.flat.thrust, &s.flat.quat, &s.flat.omega);
    PenaltyAccumulator acc(terms);
    if (grad != nullptr) grad->setZero();
    acc.accumulate(s, factor, grad);
    if (grad != nullptr) backpropagateFlatOutputs(map, grad, gyaw, gyaw_rate);
    return acc.total();
  };

  std::mt19937 rng(107);
  std::uniform_real_distribution<double> u(-1, 1);
  int active[3] = {0, 0, 0};
  for (int k = 0; k < kRandomSamples; ++k) {
    Input x;
    for (int i = 0; i < 3; ++i) {
      x(i) = 8.0 * u(rng);
      x(3 + i) = 6.0 * u(rng);
      x(6 + i) = 20.0 * u(rng);
    }
    x(9) = 3.0 * u(rng);
    x(10) = 1.5 * u(rng);
    PenaltyGradient g;
    double gyaw = 0, gyaw_rate = 0;
    const double c = cost(x, &g, &gyaw, &gyaw_rate);
    ASSERT_TRUE(std::isfinite(c));
    {
      FlatnessMap map(q);
      PenaltySample s;
      s.segment = 1;
      s.index = 1;
      s.samples_in_segment = 8;
      map.forward(x.segment<3>(0), x.segment<3>(3), x.segment<3>(6), x(9), x(10), &s.flat.thrust,
                  &s.flat.quat, &s.flat.omega);
      for (int t = 0; t < 3; ++t) active[t] += terms[t]->constraint(s, nullptr) > 0.0;
    }
    Input analytic;
    analytic << g.vel, g.acc, g.jerk, gyaw, gyaw_rate;
    const double scale = std::max(1.0, analytic.cwiseAbs().maxCoeff());
    for (int i = 0; i < 11; ++i) {
      const double fd = fivePoint(
          [&](double d) {
            Input y = x;
            y(i) += d;
            return cost(y, nullptr, nullptr, nullptr);
          },
          kChainFdStep);
      const double denom = std::max(std::abs(analytic(i)), kGradientFloor * scale);
      EXPECT_LT(std::abs(fd - analytic(i)) / denom, kGradientTolerance)
          << "sample " << k << " input " << i << " analytic " << analytic(i) << " fd " << fd;
    }
  }
  // The configurations must exercise every term.
  for (int t = 0; t < 3; ++t) EXPECT_GT(active[t], kRandomSamples / 4) << terms[t]->name();
}

TEST(PenaltyHotPaths, DoNotAllocate) {
  core::QuadrotorParams q;
  q.drag = {0.3, 0.2, 0.02};
  q.thrust_max = 11.0;
  q.body_rate_max = 0.1;
  const ThrustPenalty thrust(ThrustPenaltyOptions::fromQuadrotor(q));
  const BodyRatePenalty rate(BodyRatePenaltyOptions::fromQuadrotor(q));
  const GapTiltPenalty gap(GapTiltPenaltyOptions{});
  EllipsoidObstaclePenaltyOptions oo;
  oo.motion = std::make_shared<core::CircleMotion>(Eigen::Vector3d::Zero(),
                                                   Eigen::Vector3d::UnitZ(), 1.0, 2.0, 0.0);
  oo.threshold = 4.0;
  const EllipsoidObstaclePenalty obstacle(oo);
  const SpeedPenalty speed({1.0, 1.0});
  PenaltyAccumulator acc({&thrust, &rate, &gap, &obstacle, &speed});
  FlatnessMap map(q);
  PenaltySample s;
  s.t = 0.3;
  s.vel = Eigen::Vector3d(3, 1, 0.5);
  s.acc = Eigen::Vector3d(2, -4, 3);
  s.jerk = Eigen::Vector3d(10, 5, -7);
  s.segment = 1;
  s.index = 0;
  s.samples_in_segment = 8;
  PenaltyGradient g;
  const long before = g_allocations;
  for (int k = 0; k < 10; ++k) {
    map.forward(s.vel, s.acc, s.jerk, 0.2, 0.1, &s.flat.thrust, &s.flat.quat, &s.flat.omega);
    g.setZero();
    acc.accumulate(s, 0.1, &g);
    backpropagateFlatOutputs(map, &g);
  }
  EXPECT_EQ(g_allocations - before, 0);
  const long probe = g_allocations;
  { std::vector<double> v(16); }
  EXPECT_GT(g_allocations - probe, 0) << "allocation counter is not live";
  EXPECT_GT(acc.total(), 0.0);
  for (int t = 0; t < 5; ++t) EXPECT_GT(acc.violations()[t], 0) << acc.terms()[t]->name();
}

}  // namespace
}  // namespace racer::planning
