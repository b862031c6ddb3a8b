#include "racer/planning/racing_optimizer.h"

#include <gtest/gtest.h>

#include <memory>
#include <random>

#include "racer/planning/replanner.h"
#include "racing_test_support.h"

namespace racer::planning {
namespace {

constexpr double kGradientTolerance = 1e-5;  // relative, vs central differences
constexpr double kFdStep = 1e-6;
constexpr double kGateTolerance = 1e-6;    // m, hard gate constraint
constexpr double kLimitOvershoot = 0.03;   // relative, dense validation
constexpr double kFloorTolerance = 1e-12;  // m, exact arithmetic of loweredFloor
// Plans from rest through these tight test tracks overshoot between constraint points by more
// than the validation tolerance at 97 % of the limits; they are planned at 93 %.
constexpr double kColdStartLimitMargin = 0.93;

/// Tightly converged settings (the planner's defaults stop local replans early, at a relative
/// cost change of 1e-5): for tests that compare optima or check the soft floor closely.
RacingOptions convergedOptions() {
  RacingOptions o;
  o.samples_per_piece = 16;
  o.limit_margin = 0.97;
  o.max_iterations = 400;
  o.function_tolerance = 1e-10;
  return o;
}

std::shared_ptr<core::TimeFunction> staticAt(double x, double y, double z) {
  return std::make_shared<core::StaticMotion>(Eigen::Vector3d(x, y, z));
}

/// Three gates, the middle one moving back and forth at 2 m/s, an obstacle moving across the
/// route, an attitude gate: every term of the cost is active.
RacingProblem fullProblem() {
  RacingProblem p;
  p.start.col(0) = Eigen::Vector3d(0, 0, 1.5);
  p.start.col(1) = Eigen::Vector3d(2, 0, 0);
  p.start_time = 0.5;
  GateTarget g1{staticAt(6, 1, 2), Eigen::Vector3d::UnitX(), std::nullopt, {}};
  GateTarget g2{std::make_shared<core::BackAndForthMotion>(Eigen::Vector3d(12, -1, 2),
                                                           Eigen::Vector3d::UnitY(), 1.0, 2.0, 0.3),
                Eigen::Vector3d::UnitX(),
                std::nullopt,
                {}};
  GateTarget g3{staticAt(18, 2, 1.5),
                Eigen::Vector3d::UnitX(),
                core::GateAttitude{Eigen::Vector3d(0, 0.6, 0.8).normalized(), 0.2},
                {}};
  p.gates = {g1, g2, g3};
  p.obstacles = {swingingObstacle(Eigen::Vector3d(9, 0, 2))};
  return p;
}

/// fullProblem() without the obstacle and the attitude gate, every gate static.
RacingProblem staticGatesProblem() {
  RacingProblem problem = fullProblem();
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  problem.gates[1].center = staticAt(12, -1, 2);
  return problem;
}

struct GradientCase {
  std::string name;
  GateConstraintMode mode;
  bool drag;
  bool yaw_free;
  double jerk_weight = 0.0;  ///< lambda_j
  bool earliest = false;     ///< earliest crossings beyond the guess (that term active)
};

class RacingCostGradientTest : public ::testing::TestWithParam<GradientCase> {};

/// fullProblem() with the gates' openings: a 2.4 m square, a 1.2 m radius ring, a 2 x 1.6 m
/// rectangle.
RacingProblem fullProblemWithOpenings() {
  RacingProblem p = fullProblem();
  p.gates[0].opening = makeOpening(OpeningShape::kRectangle, {1.2, 1.2}, p.gates[0].normal);
  p.gates[1].opening = makeOpening(OpeningShape::kDisk, {1.2, 1.2}, p.gates[1].normal);
  p.gates[2].opening = makeOpening(OpeningShape::kRectangle, {1.0, 0.8}, p.gates[2].normal);
  return p;
}

TEST_P(RacingCostGradientTest, MatchesCentralDifferences) {
  const GradientCase& c = GetParam();
  const bool opening = c.mode == GateConstraintMode::kOpening;
  RacingProblem problem = opening ? fullProblemWithOpenings() : fullProblem();
  if (c.earliest) {  // the guess crosses gates 1 and 2 about 1.3 and 2 s after the start
    problem.gates[1].earliest_crossing = problem.start_time + 2.0;
    problem.gates[2].earliest_crossing = problem.start_time + 3.0;
  }
  RacingOptions options;
  options.gate_constraint = c.mode;
  options.yaw_free_body_rate = c.yaw_free;
  options.jerk_continuity_weight = c.jerk_weight;
  options.samples_per_piece = 6;
  options.initial_speed = 9.0;  // fast enough that thrust/rate penalties are active
  const core::QuadrotorParams quadrotor = testQuadrotor(c.drag);
  RacingCost cost(problem, quadrotor, options);
  std::vector<double> x = cost.pack(initialGuess(problem, options));
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.05);
  for (double& v : x) v += noise(rng);
  if (opening) {  // crossing parameters (the last 2 N) away from the centre, up to |xi| ~ 2
    ASSERT_EQ(x.size(), static_cast<std::size_t>(cost.numParameters()));
    for (std::size_t a = x.size() - 2 * problem.gates.size(); a < x.size(); ++a)
      x[a] = 20.0 * noise(rng);
  }
  std::vector<double> grad(x.size());
  double value = 0.0;
  ASSERT_TRUE(cost.evaluate(x.data(), &value, grad.data()));
  RacingSummary breakdown;
  cost.fillBreakdown(&breakdown);
  int active_terms = 0;
  for (const auto& term : breakdown.penalty_costs) active_terms += term.second > 0.0;
  EXPECT_GE(active_terms, 3) << "the test point should exercise most penalties";
  if (c.earliest) {
    EXPECT_GT(breakdown.earliest_crossing_cost, 0.0);
  }
  double err = 0.0, scale = 0.0;
  for (std::size_t a = 0; a < x.size(); ++a) {
    const double h = kFdStep * std::max(1.0, std::abs(x[a]));
    std::vector<double> xp = x, xm = x;
    xp[a] += h;
    xm[a] -= h;
    double fp = 0.0, fm = 0.0;
    ASSERT_TRUE(cost.evaluate(xp.data(), &fp, nullptr));
    ASSERT_TRUE(cost.evaluate(xm.data(), &fm, nullptr));
    const double fd = (fp - fm) / (2 * h);
    err += (fd - grad[a]) * (fd - grad[a]);
    scale += fd * fd;
  }
  EXPECT_LT(std::sqrt(err / std::max(scale, 1.0)), kGradientTolerance)
      << "cost " << value << " over " << x.size() << " parameters";
}

INSTANTIATE_TEST_SUITE_P(
    Variants, RacingCostGradientTest,
    ::testing::Values(
        GradientCase{"hard", GateConstraintMode::kHard, false, true},
        GradientCase{"hard_drag", GateConstraintMode::kHard, true, true},
        GradientCase{"soft_drag", GateConstraintMode::kSoft, true, true},
        GradientCase{"hard_zero_yaw_rates", GateConstraintMode::kHard, true, false},
        GradientCase{"opening_drag", GateConstraintMode::kOpening, true, true},
        GradientCase{"hard_jerk_continuity", GateConstraintMode::kHard, true, true, 10.0},
        GradientCase{"hard_earliest_crossing", GateConstraintMode::kHard, true, true, 0.0, true},
        GradientCase{"opening_earliest_crossing", GateConstraintMode::kOpening, true, true, 0.0,
                     true}),
    [](const auto& info) { return info.param.name; });

TEST(RacingCost, DurationMapIsPositiveAndInvertible) {
  for (double T : {0.01, 0.5, 1.0, 3.0, 40.0}) {
    const double tau = RacingCost::parameterFromDuration(T);
    double d = 0.0;
    EXPECT_NEAR(RacingCost::durationFromParameter(tau, &d), T, 1e-12 * T);
    const double h = 1e-6;
    EXPECT_NEAR(
        d,
        (RacingCost::durationFromParameter(tau + h) - RacingCost::durationFromParameter(tau - h)) /
            (2 * h),
        1e-6 * std::max(1.0, d));
  }
}

class RacingOptimizerTest : public ::testing::TestWithParam<bool> {};

TEST_P(RacingOptimizerTest, HardGatesAreMetExactlyAndLimitsHold) {
  const bool moving = GetParam();
  RacingProblem problem = fullProblem();
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  if (!moving) problem.gates[1].center = staticAt(12, -1, 2);
  RacingOptions options;
  options.max_iterations = 300;
  const core::QuadrotorParams quadrotor = testQuadrotor(true);
  const RacingResult r = RacingOptimizer(quadrotor, options).solve(problem);
  ASSERT_TRUE(r.summary.usable) << r.summary.message;
  ASSERT_EQ(r.summary.gate_errors.size(), 3u);
  for (double e : r.summary.gate_errors) EXPECT_LE(e, kGateTolerance);
  // Independent dense check at 50 samples per piece.
  const TrajectoryStats stats = checkTrajectory(r.trajectory, quadrotor, 50);
  EXPECT_LE(stats.max_thrust, quadrotor.thrust_max * (1 + kLimitOvershoot));
  EXPECT_GE(stats.min_thrust, quadrotor.thrust_min * (1 - kLimitOvershoot));
  EXPECT_LE(stats.max_body_rate, quadrotor.body_rate_max * (1 + kLimitOvershoot));
  EXPECT_NEAR(r.trajectory.startTime(), problem.start_time, 1e-12);
  EXPECT_NEAR(r.summary.total_time, r.trajectory.totalDuration(), 1e-9);
}

INSTANTIATE_TEST_SUITE_P(StaticAndMoving, RacingOptimizerTest, ::testing::Bool(),
                         [](const auto& info) { return info.param ? "moving" : "static"; });

TEST(RacingOptimizer, PenaltyEscalationBringsAnOverLimitSolveInside) {
  // Limit penalties 1e4 times weaker than the defaults: the first solve trades the limits for
  // time and fails validation; two escalated re-solves from there (x100 each, back to the
  // default weights) end inside.
  const RacingProblem problem = staticGatesProblem();
  RacingOptions options;
  options.max_iterations = 300;
  options.thrust_weight = 1e-2;
  options.body_rate_weight = 1e-2;
  options.penalty_escalation_factor = 100.0;
  const core::QuadrotorParams quadrotor = testQuadrotor(true);
  options.penalty_escalations = 0;
  const RacingResult weak = RacingOptimizer(quadrotor, options).solve(problem);
  ASSERT_FALSE(weak.summary.usable);
  EXPECT_NE(weak.summary.message.find("limits violated"), std::string::npos)
      << weak.summary.message;
  options.penalty_escalations = 2;
  const RacingResult escalated = RacingOptimizer(quadrotor, options).solve(problem);
  ASSERT_TRUE(escalated.summary.usable) << escalated.summary.message;
  EXPECT_NE(escalated.summary.message.find("penalty weights x"), std::string::npos)
      << escalated.summary.message;
  EXPECT_GT(escalated.summary.iterations, weak.summary.iterations);
  // Hard gates still met, limits held under an independent dense check.
  for (double e : escalated.summary.gate_errors) EXPECT_LE(e, kGateTolerance);
  const TrajectoryStats stats = checkTrajectory(escalated.trajectory, quadrotor, 50);
  EXPECT_LE(stats.max_thrust, quadrotor.thrust_max * (1 + kLimitOvershoot));
  EXPECT_LE(stats.max_body_rate, quadrotor.body_rate_max * (1 + kLimitOvershoot));
}

TEST(RacingOptimizer, PenaltyEscalationOptionsAreChecked) {
  RacingOptions options;
  std::string why;
  options.penalty_escalations = -1;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("penalty_escalations"), std::string::npos);
  options.penalty_escalations = 2;
  options.penalty_escalation_factor = 1.0;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("penalty_escalation_factor"), std::string::npos);
}

TEST(RacingOptimizer, EarliestCrossingDelaysTheMovingGate) {
  // The moving gate of fullProblem() without the bound, then with it 0.6 s later: the plan
  // crosses no earlier than the bound allows (sqrt(rho / (3 lambda_e)) ~ 0.02 s early at the
  // equilibrium of the cubic penalty and the time cost), with the gate met exactly, and no
  // later than the bound plus what the slower approach costs the optimum (0.15 s).
  constexpr double kEarlyTolerance = 0.05;  // s
  constexpr double kLateTolerance = 0.15;   // s
  RacingProblem problem = fullProblem();
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  RacingOptions options = convergedOptions();
  const core::QuadrotorParams quadrotor = testQuadrotor(true);
  const RacingResult free = RacingOptimizer(quadrotor, options).solve(problem);
  ASSERT_TRUE(free.summary.usable) << free.summary.message;
  EXPECT_EQ(free.summary.earliest_crossing_cost, 0.0);
  const double bound = free.summary.gate_times[1] + 0.6;
  problem.gates[1].earliest_crossing = bound;
  const RacingResult held = RacingOptimizer(quadrotor, options).solve(problem);
  ASSERT_TRUE(held.summary.usable) << held.summary.message;
  EXPECT_GE(held.summary.gate_times[1], bound - kEarlyTolerance);
  EXPECT_LE(held.summary.gate_times[1], bound + kLateTolerance);
  for (double e : held.summary.gate_errors) EXPECT_LE(e, kGateTolerance);
}

// fullProblem()'s settings: 400 iterations from the plain initial guess (5.5 s lap). From the
// crossing-time search's seed the lap is 2.1 s and the soft gap-tilt penalty (lambda_g = 1e6)
// lets |z_b - z_des|^2 reach 0.26-0.29 > 0.2.
RacingOptions fullProblemOptions() {
  RacingOptions options;
  options.max_iterations = 400;
  options.crossing_search.enabled = false;
  return options;
}

TEST(RacingOptimizer, AvoidsMovingObstacleAndHoldsGapAttitude) {
  const RacingProblem problem = fullProblem();
  const core::QuadrotorParams quadrotor = testQuadrotor(true);
  const RacingResult r = RacingOptimizer(quadrotor, fullProblemOptions()).solve(problem);
  ASSERT_TRUE(r.summary.usable) << r.summary.message << " clearance "
                                << r.summary.stats.min_obstacle_clearance;
  EXPECT_GE(r.summary.stats.min_obstacle_clearance, 0.0);
  // Body z-axis at the attitude gate within the tolerance: |z_b - z_des|^2 <= theta_tol.
  FlatnessMap map(quadrotor);
  const double t3 = r.summary.gate_times[2];
  double thrust;
  Eigen::Vector4d quat;
  map.forward(r.trajectory.velocity(t3), r.trajectory.acceleration(t3), r.trajectory.jerk(t3), 0, 0,
              &thrust, &quat, nullptr);
  const Eigen::Vector3d z_b = bodyZAxis(quat);
  EXPECT_LE((z_b - problem.gates[2].attitude->z_des).squaredNorm(),
            problem.gates[2].attitude->tolerance * 1.1);
}

// obstacle_clearance only enters validation: the same solve is usable below its clearance and
// rejected, saying why, above it.
TEST(RacingOptimizer, ObstacleClearanceRejectsPlansNearerThanIt) {
  const RacingProblem problem = fullProblem();
  RacingOptions options = fullProblemOptions();
  const core::QuadrotorParams quadrotor = testQuadrotor(true);
  const RacingResult free = RacingOptimizer(quadrotor, options).solve(problem);
  ASSERT_TRUE(free.summary.usable) << free.summary.message;
  const double clearance = free.summary.stats.min_obstacle_clearance;
  ASSERT_GT(clearance, 0.02);
  constexpr double kStep = 0.01;  // m either side of the measured clearance
  options.obstacle_clearance = clearance - kStep;
  const RacingResult below = RacingOptimizer(quadrotor, options).solve(problem);
  EXPECT_TRUE(below.summary.usable) << below.summary.message;
  options.obstacle_clearance = clearance + kStep;
  const RacingResult above = RacingOptimizer(quadrotor, options).solve(problem);
  EXPECT_FALSE(above.summary.usable);
  EXPECT_DOUBLE_EQ(above.summary.stats.min_obstacle_clearance, clearance);
  EXPECT_NE(above.summary.message.find("below obstacle_clearance"), std::string::npos)
      << above.summary.message;
  options.obstacle_clearance = -0.1;
  std::string why;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("obstacle_clearance"), std::string::npos) << why;
}

TEST(RacingOptimizer, SoftGatesTradeAccuracyForTime) {
  RacingProblem problem = fullProblem();
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  RacingOptions hard;
  hard.max_iterations = 300;
  RacingOptions soft = hard;
  soft.gate_constraint = GateConstraintMode::kSoft;
  soft.soft_gate_weight = 1e2;
  const core::QuadrotorParams quadrotor = testQuadrotor(false);
  const RacingResult rh = RacingOptimizer(quadrotor, hard).solve(problem);
  const RacingResult rs = RacingOptimizer(quadrotor, soft).solve(problem);
  ASSERT_TRUE(rh.summary.usable) << rh.summary.message;
  double soft_error = 0.0;
  for (double e : rs.summary.gate_errors) soft_error = std::max(soft_error, e);
  EXPECT_GT(soft_error, 1e-3);  // a weak soft weight misses the centres ...
  EXPECT_LT(rs.summary.total_time, rh.summary.total_time);  // ... and flies faster
}

TEST(RacingOptimizer, OpeningsAreCrossedInsideTheMarginAndFasterThanCentres) {
  RacingProblem problem = fullProblemWithOpenings();
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  problem.gates[1].center = staticAt(12, -1, 2);
  RacingOptions hard = convergedOptions();
  RacingOptions open = hard;
  open.gate_constraint = GateConstraintMode::kOpening;
  open.gate_margin = 0.3;
  const core::QuadrotorParams quadrotor = testQuadrotor(true);
  const RacingResult rh = RacingOptimizer(quadrotor, hard).solve(problem);
  const RacingResult ro = RacingOptimizer(quadrotor, open).solve(problem);
  ASSERT_TRUE(rh.summary.usable) << rh.summary.message;
  ASSERT_TRUE(ro.summary.usable) << ro.summary.message;
  double largest_offset = 0.0;
  for (std::size_t n = 0; n < problem.gates.size(); ++n) {
    const double t = ro.summary.gate_times[n];
    const Eigen::Vector3d miss = ro.trajectory.position(t) - problem.gates[n].center->position(t);
    const GateOpening& o = problem.gates[n].opening;
    // In the gate plane, and inside the opening minus the margin (independent check).
    EXPECT_LE(std::abs(miss.dot(problem.gates[n].normal)), kGateTolerance);
    const Eigen::Vector2d in_plane = o.axes().transpose() * miss;
    const Eigen::Vector2d h = o.usable(open.gate_margin);
    if (o.shape == OpeningShape::kDisk) {
      EXPECT_LE(in_plane.norm(), h.x() + kGateTolerance);
    } else {
      EXPECT_LE((in_plane.cwiseAbs() - h).maxCoeff(), kGateTolerance) << in_plane.transpose();
    }
    largest_offset = std::max(largest_offset, in_plane.norm());
    EXPECT_LE(ro.summary.gate_errors[n], kGateTolerance);
  }
  EXPECT_GT(largest_offset, 0.1);                           // it does use the opening ...
  EXPECT_LT(ro.summary.total_time, rh.summary.total_time);  // ... to fly a shorter lap
}

TEST(RacingOptimizer, JerkContinuityRemovesTheBodyRateJumpAtGates) {
  constexpr double kMaxJump = 0.3;  // rad/s, the bound on the body-rate jump at a gate
  const RacingProblem problem = staticGatesProblem();
  RacingOptions plain;
  plain.max_iterations = 400;
  RacingOptions smooth = plain;
  smooth.jerk_continuity_weight = 1.0e3;
  const core::QuadrotorParams quadrotor = testQuadrotor(true);
  const RacingResult rp = RacingOptimizer(quadrotor, plain).solve(problem);
  const RacingResult rs = RacingOptimizer(quadrotor, smooth).solve(problem);
  ASSERT_TRUE(rp.summary.usable) << rp.summary.message;
  ASSERT_TRUE(rs.summary.usable) << rs.summary.message;
  ASSERT_EQ(rs.summary.gate_body_rate_jumps.size(), 2u);  // gates followed by a segment
  EXPECT_GT(rp.summary.max_gate_body_rate_jump, kMaxJump);
  EXPECT_LE(rs.summary.max_gate_body_rate_jump, kMaxJump);
  for (double e : rs.summary.gate_errors) EXPECT_LE(e, kGateTolerance);
}

TEST(RacingOptimizer, DetourAndCrawlAreNotUsable) {
  // Two gates 10 m apart along x; a warm start looping 40 m sideways (a detour) and one 30x
  // slower than flying straight (a crawl), each optimised with a handful of iterations so the
  // solver cannot repair it: the guard must refuse both; without it they are "usable".
  RacingProblem problem;
  problem.start.col(0) = Eigen::Vector3d(0, 0, 2);
  problem.gates = {{staticAt(5, 0, 2), Eigen::Vector3d::UnitX(), std::nullopt, {}},
                   {staticAt(10, 0, 2), Eigen::Vector3d::UnitX(), std::nullopt, {}}};
  RacingOptions options;
  options.max_iterations = 1;
  RacingSolution detour = initialGuess(problem, options);
  for (auto& q : detour.waypoints) q.row(1).setConstant(40.0);
  for (auto& d : detour.durations) d *= 12.0;
  RacingSolution crawl = initialGuess(problem, options);
  for (auto& d : crawl.durations) d *= 30.0;
  for (auto& v : crawl.velocities) v /= 30.0;
  const core::QuadrotorParams quadrotor = testQuadrotor(false);
  for (const RacingSolution* guess : {&detour, &crawl}) {
    const RacingResult guarded = RacingOptimizer(quadrotor, options).solve(problem, guess);
    EXPECT_FALSE(guarded.summary.usable) << guarded.summary.message;
    RacingOptions off = options;
    off.max_detour_factor = 0.0;
    const RacingResult unguarded = RacingOptimizer(quadrotor, off).solve(problem, guess);
    EXPECT_TRUE(unguarded.summary.usable) << unguarded.summary.message;
  }
  EXPECT_NE(
      RacingOptimizer(quadrotor, options).solve(problem, &detour).summary.message.find("detour"),
      std::string::npos);
  EXPECT_NE(
      RacingOptimizer(quadrotor, options).solve(problem, &crawl).summary.message.find("crawl"),
      std::string::npos);
  EXPECT_DOUBLE_EQ(straightLineLength(problem), 10.0);
}

TEST(RacingOptimizer, QuadrotorThatCannotHoverIsInfeasible) {
  core::QuadrotorParams q = testQuadrotor(false);
  q.thrust_max = 0.9 * q.mass * q.gravity;
  const RacingResult r = RacingOptimizer(q, RacingOptions{}).solve(fullProblem());
  EXPECT_FALSE(r.summary.usable);
  EXPECT_EQ(r.summary.termination, RacingTermination::kInfeasible);
  EXPECT_NE(r.summary.message.find("cannot hover"), std::string::npos);
}

TEST(RacingOptimizer, CoincidentGatesAreInfeasible) {
  RacingProblem problem = fullProblem();
  problem.gates[1].center = problem.gates[0].center;
  const RacingResult r = RacingOptimizer(testQuadrotor(false), RacingOptions{}).solve(problem);
  EXPECT_FALSE(r.summary.usable);
  EXPECT_EQ(r.summary.termination, RacingTermination::kInfeasible);
  EXPECT_NE(r.summary.message.find("coincides"), std::string::npos) << r.summary.message;
}

TEST(RacingOptimizer, UnreachableGateIsReportedNotFlown) {
  // A gate running away at 200 m/s cannot be caught within the thrust limits and drag.
  RacingProblem problem;
  problem.start.col(0) = Eigen::Vector3d(0, 0, 1);
  problem.gates.push_back({std::make_shared<core::LinearMotion>(Eigen::Vector3d(5, 0, 1),
                                                                Eigen::Vector3d(200, 0, 0), 0.0),
                           Eigen::Vector3d::UnitX(),
                           std::nullopt,
                           {}});
  RacingOptions options;
  options.max_iterations = 100;
  // With rotor drag the top speed is bounded (~80 m/s here), so the gate is never caught.
  const RacingResult r = RacingOptimizer(testQuadrotor(true), options).solve(problem);
  EXPECT_FALSE(r.summary.usable) << r.summary.message << " T=" << r.summary.total_time << " thrust "
                                 << r.summary.stats.max_thrust << " rate "
                                 << r.summary.stats.max_body_rate;
  EXPECT_FALSE(r.summary.message.empty());
  if (!r.trajectory.empty()) {
    EXPECT_TRUE(r.trajectory.position(r.trajectory.endTime()).allFinite());
  }
}

TEST(RacingOptimizer, EarliestCrossingThatIsNotATimeIsInvalid) {
  RacingProblem problem = fullProblem();
  for (double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    problem.gates[0].earliest_crossing = bad;
    const RacingResult r = RacingOptimizer(testQuadrotor(false), RacingOptions{}).solve(problem);
    EXPECT_EQ(r.summary.termination, RacingTermination::kInvalidProblem);
    EXPECT_NE(r.summary.message.find("earliest_crossing"), std::string::npos) << r.summary.message;
  }
}

TEST(RacingOptimizer, InvalidInputIsRejectedWithReason) {
  RacingProblem problem = fullProblem();
  problem.start(0, 0) = std::nan("");
  const RacingResult r = RacingOptimizer(testQuadrotor(false), RacingOptions{}).solve(problem);
  EXPECT_EQ(r.summary.termination, RacingTermination::kInvalidProblem);
  EXPECT_FALSE(r.summary.usable);
  RacingOptions bad;
  bad.pieces_per_segment = 0;
  std::string why;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_FALSE(why.empty());
}

// Floor (ground clearance): a plan that starts at 1.5 m diving at 2.5 m/s sags well below its
// start without a floor; with one it stays above floor_height to within floor_tolerance.
TEST(RacingOptimizer, FloorKeepsThePlanAboveTheGround) {
  RacingProblem problem = fullProblem();
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  problem.start.col(1) = Eigen::Vector3d(2.0, 0.0, -2.5);
  RacingOptions options = convergedOptions();
  options.max_iterations = 300;
  const RacingResult free_fall = RacingOptimizer(testQuadrotor(true), options).solve(problem);
  ASSERT_TRUE(free_fall.summary.usable) << free_fall.summary.message;
  options.floor_height = 1.3;  // the highest a floor may be: start height - floor_tolerance
  ASSERT_LT(free_fall.summary.stats.min_height, options.floor_height - options.floor_tolerance);
  const RacingResult r = RacingOptimizer(testQuadrotor(true), options).solve(problem);
  ASSERT_TRUE(r.summary.usable) << r.summary.message;
  const TrajectoryStats stats = checkTrajectory(r.trajectory, testQuadrotor(true), 50);
  EXPECT_GE(stats.min_height, options.floor_height - options.floor_tolerance);
  EXPECT_NEAR(stats.min_height, r.summary.stats.min_height, 0.05);  // same dense samples
}

// A floor above a gate target cannot be met: it is lowered to floor_tolerance under the lowest
// target instead of rejecting every plan (a prior map can put a gate below the floor).
TEST(RacingOptimizer, FloorAboveATargetIsLoweredUnderIt) {
  RacingProblem problem = fullProblem();
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  problem.gates[2].center = staticAt(18, 2, 0.6);
  RacingOptions options;
  options.max_iterations = 300;
  options.floor_height = 1.0;
  const RacingResult r = RacingOptimizer(testQuadrotor(true), options).solve(problem);
  ASSERT_TRUE(r.summary.usable) << r.summary.message;
  EXPECT_LE(r.summary.gate_errors.back(), kGateTolerance);
  EXPECT_GE(r.summary.stats.min_height, 0.6 - 2.0 * options.floor_tolerance);
}

// floor_lowest bounds how far a low gate target lowers the floor (to what the flights' arbiter
// accepts), not how far a low start does (a take-off must stay possible).
TEST(RacingOptimizer, LowTargetLowersTheFloorOnlyToFloorLowest) {
  RacingProblem problem = fullProblem();  // start at z = 1.5, gates at 2, 2 and 1.5
  RacingOptions options;
  options.floor_height = 1.0;
  options.floor_tolerance = 0.2;
  EXPECT_FALSE(loweredFloor(problem, options).has_value());
  problem.gates[0].center = staticAt(6, 1, 0.3);
  ASSERT_TRUE(loweredFloor(problem, options).has_value());
  EXPECT_NEAR(*loweredFloor(problem, options), 0.1, kFloorTolerance);
  options.floor_lowest = 0.45;
  EXPECT_NEAR(*loweredFloor(problem, options), 0.45, kFloorTolerance);
  problem.start(2, 0) = 0.2;  // a take-off below floor_lowest
  EXPECT_NEAR(*loweredFloor(problem, options), 0.0, kFloorTolerance);
  options.floor_lowest = 2.0;  // above floor_height: no lowering by the gates at all
  problem.start(2, 0) = 1.5;
  EXPECT_FALSE(loweredFloor(problem, options).has_value());
  // The lowered floor holds in the solve: the plan through the gate at 0.3 m stays above
  // floor_lowest - floor_tolerance.
  options.floor_lowest = 0.45;
  options.max_iterations = 300;
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  const RacingResult r = RacingOptimizer(testQuadrotor(true), options).solve(problem);
  ASSERT_TRUE(r.summary.usable) << r.summary.message;
  EXPECT_GE(r.summary.stats.min_height, options.floor_lowest - options.floor_tolerance);
  options.floor_lowest = std::numeric_limits<double>::quiet_NaN();
  std::string why;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("floor_lowest"), std::string::npos) << why;
}

// Warm starts from a reference whose targets have moved since bend onto the new targets: the
// guess's waypoints shift by the blend of the start and gate moves.
TEST(Replanner, GuessFromReferenceBlendsOntoMovedTargets) {
  const RacingProblem problem = staticGatesProblem();
  RacingOptions options;
  options.max_iterations = 300;
  const RacingResult reference = RacingOptimizer(testQuadrotor(false), options).solve(problem);
  ASSERT_TRUE(reference.summary.usable) << reference.summary.message;
  std::vector<double> times{problem.start_time};
  for (double t : reference.summary.gate_times) times.push_back(t);
  const Eigen::Vector3d moved(0.0, 1.0, 0.0);
  RacingProblem shifted = problem;
  shifted.gates[0].center = staticAt(6, 2, 2);  // first gate 1 m to the left
  const int M = options.pieces_per_segment;
  const RacingSolution guess = guessFromReference(reference.trajectory, shifted, times, M);
  ASSERT_EQ(guess.waypoints.size(), 3u);
  for (int i = 1; i < M; ++i) {
    const double f = static_cast<double>(i) / M;
    const double r0 = times[0] + (times[1] - times[0]) * f;
    const double r1 = times[1] + (times[2] - times[1]) * f;
    // Segment 0: start unmoved, gate moved -> shift f * moved; segment 1: (1 - f) * moved.
    EXPECT_LT(
        (guess.waypoints[0].col(i - 1) - reference.trajectory.position(r0) - f * moved).norm(),
        1e-9);
    EXPECT_LT((guess.waypoints[1].col(i - 1) - reference.trajectory.position(r1) - (1 - f) * moved)
                  .norm(),
              1e-9);
  }
  EXPECT_LT((guess.gate_points[0] - Eigen::Vector3d(6, 2, 2)).norm(), 1e-12);
}

TEST(Replanner, KeepsLastGoodTrajectoryWhenAReplanFails) {
  ReplannerOptions options;
  options.racing.max_iterations = 200;
  Replanner replanner(testQuadrotor(false), options);
  RacingProblem problem = fullProblem();
  problem.obstacles.clear();
  problem.gates[2].attitude.reset();
  ReplanInput input;
  input.state = problem.start;
  input.time = problem.start_time;
  input.gates = problem.gates;
  const ReplanOutcome first = replanner.replan(input);
  ASSERT_TRUE(first.accepted) << first.reason;
  const double end_before = replanner.trajectory().endTime();
  // A NaN state cannot be planned from: rejected, the previous trajectory stays.
  input.state(1, 1) = std::nan("");
  const ReplanOutcome second = replanner.replan(input);
  EXPECT_FALSE(second.accepted);
  EXPECT_FALSE(second.reason.empty());
  EXPECT_DOUBLE_EQ(replanner.trajectory().endTime(), end_before);
}

TEST(Replanner, RescueOfALimitBreakingReplanIsUsableButNotAccepted) {
  // Limit penalties 1e4 times weaker than the defaults (as
  // PenaltyEscalationBringsAnOverLimitSolveInside): the candidate breaks the limits and is
  // rejected. Without rescues nothing else comes back; with two, the rescue is within the
  // limits, and the replanner still has no trajectory of its own (nothing was accepted).
  const RacingProblem problem = staticGatesProblem();
  const core::QuadrotorParams quadrotor = testQuadrotor(true);
  ReplannerOptions options;
  options.horizon = static_cast<int>(problem.gates.size());
  options.racing.max_iterations = 300;
  options.racing.thrust_weight = 1e-2;
  options.racing.body_rate_weight = 1e-2;
  options.racing.penalty_escalation_factor = 100.0;
  ReplanInput input;
  input.state = problem.start;
  input.time = problem.start_time;
  input.gates = problem.gates;
  Replanner plain(quadrotor, options);
  const ReplanOutcome rejected = plain.replan(input);
  ASSERT_FALSE(rejected.accepted);
  EXPECT_NE(rejected.reason.find("limits violated"), std::string::npos) << rejected.reason;
  EXPECT_FALSE(rejected.rescue.has_value());

  options.rescue_escalations = 2;
  Replanner rescuing(quadrotor, options);
  const ReplanOutcome outcome = rescuing.replan(input);
  EXPECT_FALSE(outcome.accepted);
  EXPECT_EQ(outcome.reason, rejected.reason);  // the rejected candidate is reported as before
  ASSERT_TRUE(outcome.rescue.has_value());
  const RacingResult& rescue = *outcome.rescue;
  ASSERT_TRUE(rescue.summary.usable) << rescue.summary.message;
  EXPECT_EQ(rescue.summary.message.rfind("rescue of direct: ", 0), 0u) << rescue.summary.message;
  EXPECT_FALSE(rescuing.hasTrajectory());
  for (double e : rescue.summary.gate_errors) EXPECT_LE(e, kGateTolerance);
  const TrajectoryStats stats = checkTrajectory(rescue.trajectory, quadrotor, 50);
  EXPECT_LE(stats.max_thrust, quadrotor.thrust_max * (1 + kLimitOvershoot));
  EXPECT_LE(stats.max_body_rate, quadrotor.body_rate_max * (1 + kLimitOvershoot));

  std::string why;
  options.rescue_escalations = 11;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("rescue_escalations"), std::string::npos) << why;
}

// Replans from states along a time-optimal reference (as `racer experiment replan` does along
// Split-S): the warm start must start from where the drone is, and must not be slowed into a
// loop (a plan that starts fast and has to last many times longer can only circle: before, half
// of such replans were detours or crawls). Every replan is accepted and takes about the
// reference's own time to the same gates.
TEST(Replanner, ReplansAlongAFastReferenceAreAcceptedAndNotSlower) {
  constexpr int kStates = 12;
  constexpr double kTimeSlack = 1.25;  // plan time / reference time to the same gates
  RacingProblem global;
  global.start.col(0) = Eigen::Vector3d(0, 0, 2);
  const Eigen::Vector3d centres[6] = {{6, 2, 2},     {12, -2, 2.5}, {18, 2, 2},
                                      {24, -2, 1.5}, {30, 2, 2},    {36, 0, 2}};
  for (const auto& c : centres)
    global.gates.push_back(
        {staticAt(c.x(), c.y(), c.z()), Eigen::Vector3d::UnitX(), std::nullopt, {}});
  core::QuadrotorParams quadrotor = testQuadrotor(false);
  quadrotor.body_rate_max = 12.0;  // rad/s: thrust, not the rate, limits this track
  RacingOptions reference_options = RacingOptions::globalDefaults();
  reference_options.limit_margin = kColdStartLimitMargin;
  const RacingResult reference = RacingOptimizer(quadrotor, reference_options).solve(global);
  ASSERT_TRUE(reference.summary.usable) << reference.summary.message;
  const std::vector<double>& gate_times = reference.summary.gate_times;
  ReplannerOptions options;  // the shipped local settings (N = 2, M = 4)
  options.racing.time_weight = RacingOptions::globalDefaults().time_weight;
  Replanner replanner(quadrotor, options);
  replanner.setReference(reference.trajectory, gate_times);
  for (int k = 0; k < kStates; ++k) {
    const double t = (gate_times[4] - 0.05) * k / kStates;
    int next = 0;
    while (gate_times[next] <= t) ++next;
    ReplanInput input;
    input.state << reference.trajectory.position(t), reference.trajectory.velocity(t),
        reference.trajectory.acceleration(t);
    input.time = t;
    input.next_sequence_index = next;
    input.gates.assign(global.gates.begin() + next, global.gates.end());
    const ReplanOutcome outcome = replanner.replan(input);
    ASSERT_TRUE(outcome.accepted) << "t " << t << ": " << outcome.reason;
    const double reference_time = gate_times[next + 1] - t;
    EXPECT_LE(outcome.best.summary.total_time, kTimeSlack * reference_time) << "t " << t;
  }
}

TEST(Replanner, TopologiesAroundAnObstacleAreAllReportedAndFastestWins) {
  RacingProblem problem;
  problem.start.col(0) = Eigen::Vector3d(0, 0, 2);
  problem.gates.push_back({staticAt(8, 0, 2), Eigen::Vector3d::UnitX(), std::nullopt, {}});
  problem.gates.push_back({staticAt(16, 0, 2), Eigen::Vector3d::UnitX(), std::nullopt, {}});
  ObstaclePrediction o;
  o.motion = staticAt(12, 0.3, 2.2);
  o.shape = Eigen::Matrix3d::Identity();  // 1 m sphere on the line of flight
  o.min_semi_axis = 1.0;
  problem.obstacles = {o};
  ReplannerOptions options;
  options.racing.max_iterations = 300;
  Replanner replanner(testQuadrotor(false), options);
  ReplanInput input;
  input.state = problem.start;
  input.gates = problem.gates;
  input.obstacles = problem.obstacles;
  const ReplanOutcome outcome = replanner.replan(input);
  ASSERT_GE(outcome.candidates.size(), 5u);  // direct + left, right, over, under
  ASSERT_TRUE(outcome.accepted) << outcome.reason;
  double fastest = std::numeric_limits<double>::infinity();
  for (const auto& c : outcome.candidates)
    if (c.usable) fastest = std::min(fastest, c.total_time);
  EXPECT_DOUBLE_EQ(outcome.best.summary.total_time, fastest);
  EXPECT_GE(outcome.best.summary.stats.min_obstacle_clearance, 0.0);
}

}  // namespace
}  // namespace racer::planning

namespace racer::planning {
namespace {

// The quality rules of the topology set: a candidate that is a detour (path > 3x the straight
// line) is never usable, so never chosen; and with topology_min_gain a usable direct path is
// kept unless a path around the obstacle is faster by more than that fraction.
TEST(Replanner, TopologySetNeverChoosesADetourOverAValidDirectPath) {
  RacingProblem problem;
  problem.start.col(0) = Eigen::Vector3d(0, 0, 2);
  problem.gates.push_back({staticAt(8, 0, 2), Eigen::Vector3d::UnitX(), std::nullopt, {}});
  problem.gates.push_back({staticAt(16, 0, 2), Eigen::Vector3d::UnitX(), std::nullopt, {}});
  ObstaclePrediction o;
  o.motion = staticAt(12, 2.2, 2.0);  // beside the line (0.9 m clear): direct is valid
  o.shape = Eigen::Matrix3d::Identity();
  o.min_semi_axis = 1.0;
  problem.obstacles = {o};
  ReplannerOptions options;
  options.racing.max_iterations = 300;
  options.topology_min_gain = 0.5;  // only a much faster path may replace the direct one
  Replanner replanner(testQuadrotor(false), options);
  ReplanInput input;
  input.state = problem.start;
  input.gates = problem.gates;
  input.obstacles = problem.obstacles;
  const ReplanOutcome outcome = replanner.replan(input);
  ASSERT_TRUE(outcome.accepted) << outcome.reason;
  ASSERT_GE(outcome.candidates.size(), 2u);
  ASSERT_EQ(outcome.candidates[0].name, "direct");
  ASSERT_TRUE(outcome.candidates[0].usable) << outcome.candidates[0].message;
  EXPECT_EQ(outcome.reason, "direct");
  for (const auto& c : outcome.candidates) {
    if (c.usable) {
      EXPECT_LE(c.length, 3.0 * straightLineLength(problem)) << c.name;
    }
  }
}

}  // namespace
}  // namespace racer::planning
