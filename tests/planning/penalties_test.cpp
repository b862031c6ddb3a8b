#if defined(__GNUC__) && !defined(__clang__)
// The counting operator new/delete below pair malloc/free; GCC 12 flags the inlined pairs.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
#include "racer/planning/penalties.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <memory>
#include <new>
#include <random>

#include "racer/planning/flatness.h"
#include "racer/planning/penalty.h"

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

constexpr double kExactTolerance = 1e-12;    // absolute, closed-form values of O(1..100)
constexpr double kGradientTolerance = 1e-5;  // relative, analytic vs finite differences
constexpr double kGradientFloor = 1e-4;      // relative-error denominator floor (x max|g|)
constexpr double kFdStep = 1e-4;             // 4-point central-difference step
constexpr double kChainFdStep = 1e-4;        // step for the flatness + penalty chain
constexpr int kRandomSamples = 30;

// --- helpers ---------------------------------------------------------------------------------

constexpr int kNumFields = 21;  // t, pos 3, vel 3, acc 3, jerk 3, thrust, quat 4, omega 3
const char* const kFieldNames[kNumFields] = {
    "t",      "pos.x",  "pos.y",  "pos.z",  "vel.x",   "vel.y",   "vel.z",
    "acc.x",  "acc.y",  "acc.z",  "jerk.x", "jerk.y",  "jerk.z",  "thrust",
    "quat.w", "quat.x", "quat.y", "quat.z", "omega.x", "omega.y", "omega.z"};

double& sampleField(PenaltySample* s, int k) {
  if (k == 0) return s->t;
  if (k < 4) return s->pos(k - 1);
  if (k < 7) return s->vel(k - 4);
  if (k < 10) return s->acc(k - 7);
  if (k < 13) return s->jerk(k - 10);
  if (k == 13) return s->flat.thrust;
  if (k < 18) return s->flat.quat(k - 14);
  return s->flat.omega(k - 18);
}

double gradientField(const PenaltyGradient& g, int k) {
  if (k == 0) return g.t;
  if (k < 4) return g.pos(k - 1);
  if (k < 7) return g.vel(k - 4);
  if (k < 10) return g.acc(k - 7);
  if (k < 13) return g.jerk(k - 10);
  if (k == 13) return g.thrust;
  if (k < 18) return g.quat(k - 14);
  return g.omega(k - 18);
}

double fivePoint(const std::function<double(double)>& f, double h) {
  return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h);
}

/// Compares `analytic(k)` with finite differences of `value` along every sample field.
void expectGradientMatches(const std::function<double(const PenaltySample&)>& value,
                           const std::function<double(int)>& analytic, const PenaltySample& s,
                           const std::string& what) {
  double scale = 1.0;
  for (int k = 0; k < kNumFields; ++k) scale = std::max(scale, std::abs(analytic(k)));
  for (int k = 0; k < kNumFields; ++k) {
    const double fd = fivePoint(
        [&](double d) {
          PenaltySample p = s;
          sampleField(&p, k) += d;
          return value(p);
        },
        kFdStep);
    const double denom = std::max(std::abs(analytic(k)), kGradientFloor * scale);
    EXPECT_LT(std::abs(fd - analytic(k)) / denom, kGradientTolerance)
        << what << " field " << kFieldNames[k] << " analytic " << analytic(k) << " fd " << fd;
  }
}

void expectTermGradientMatches(const PenaltyTerm& term, const PenaltySample& s) {
  PenaltyGradient g;
  g.t = std::numeric_limits<double>::quiet_NaN();  // must be overwritten
  g.pos.setConstant(std::numeric_limits<double>::quiet_NaN());
  term.constraint(s, &g);
  expectGradientMatches([&](const PenaltySample& p) { return term.constraint(p, nullptr); },
                        [&](int k) { return gradientField(g, k); }, s, term.name());
}

PenaltySample randomSample(std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  PenaltySample s;
  s.t = 3.0 * u(*rng) + 3.0;
  s.pos = 5.0 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  s.vel = 10.0 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  s.acc = 10.0 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  s.jerk = 30.0 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  s.flat.thrust = 20.0 * u(*rng) + 15.0;
  s.flat.quat = Eigen::Vector4d(u(*rng), u(*rng), u(*rng), u(*rng)).normalized();
  s.flat.omega = 8.0 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng));
  return s;
}

PenaltySample withThrust(double f) {
  PenaltySample s;
  s.flat.thrust = f;
  return s;
}

// --- cubic penalty, trapezoid ------------------------------------------------------------------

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

namespace racer::planning {
namespace {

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
