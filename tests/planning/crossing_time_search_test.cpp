#include "racer/planning/crossing_time_search.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <random>

#include "racer/planning/racing_optimizer.h"
#include "racer/planning/replanner.h"

namespace racer::planning {
namespace {

constexpr double kCostTolerance = 1e-9;      // s, the DP and the direct sum add the same terms
constexpr double kPositionTolerance = 1e-9;  // m, seed end points vs g_n(t_n)
constexpr double kLapRatioBound = 1.3;       // moving / frozen lap (issue must-show)

core::QuadrotorParams racerQuadrotor() {  // config/quadrotors/racer.yaml
  core::QuadrotorParams q;
  q.mass = 1.0;
  q.thrust_min = 0.5;
  q.thrust_max = 29.0;
  q.body_rate_max = 10.0;
  q.drag = {0.2, 0.14, 0.05};  // kg/s, kg/s, s/m
  return q;
}

GateTarget target(core::TimeFunctionPtr motion) {
  return {std::move(motion), Eigen::Vector3d::UnitX(), std::nullopt, {}};
}

core::TimeFunctionPtr at(double x, double y, double z) {
  return std::make_shared<core::StaticMotion>(Eigen::Vector3d(x, y, z));
}

/// 30 m, 5 gates, the middle three moving (back and forth, sinusoid, circle); frozen: the same
/// gates at their centres. The track of config/tracks/moving_gates.yaml.
RacingProblem movingGates(bool frozen) {
  RacingProblem p;
  p.start.col(0) = Eigen::Vector3d(0, 0, 1.5);
  const Eigen::Vector3d c2(12, -2, 2.0), c3(18, 0, 2.2), c4(24, 2, 2.5);
  p.gates.push_back(target(at(6, 2, 1.5)));
  if (frozen) {
    p.gates.push_back(target(std::make_shared<core::StaticMotion>(c2)));
    p.gates.push_back(target(std::make_shared<core::StaticMotion>(c3)));
    p.gates.push_back(target(std::make_shared<core::StaticMotion>(c4)));
  } else {
    p.gates.push_back(target(
        std::make_shared<core::BackAndForthMotion>(c2, Eigen::Vector3d::UnitY(), 1.5, 2.0, 0.0)));
    p.gates.push_back(target(
        std::make_shared<core::SinusoidMotion>(c3, Eigen::Vector3d::UnitZ(), 0.8, 3.0, 0.0)));
    p.gates.push_back(
        target(std::make_shared<core::CircleMotion>(c4, Eigen::Vector3d::UnitX(), 1.0, 4.0, 0.0)));
  }
  p.gates.push_back(target(at(30, -1, 1.5)));
  return p;
}

TEST(CrossingTimeSearch, OptionsValidity) {
  std::string why;
  EXPECT_TRUE(CrossingTimeSearchOptions{}.isValid(&why)) << why;
  EXPECT_TRUE(RacingOptions{}.isValid(&why)) << why;
  CrossingTimeSearchOptions o;
  o.candidates_per_gate = 1;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("crossing_candidates"), std::string::npos);
  o = {};
  o.window = 0.0;
  EXPECT_FALSE(o.isValid(&why));
  o = {};
  o.seeds = 0;
  EXPECT_FALSE(o.isValid(&why));
  o = {};
  o.acceleration_fraction = 1.5;
  EXPECT_FALSE(o.isValid(&why));
  RacingOptions racing;
  racing.crossing_search.limit_weight = -1.0;
  EXPECT_FALSE(racing.isValid(&why));  // RacingOptions checks its search options
}

TEST(CrossingTimeSearch, StaticTargetsAreSkippedAndResultsUnchanged) {
  const RacingProblem problem = movingGates(true);
  const RacingOptions options;
  const CrossingTimeResult r = searchCrossingTimes(problem, racerQuadrotor(), options);
  EXPECT_EQ(r.summary.status, CrossingSearchStatus::kStaticTargets);
  EXPECT_TRUE(r.plans.empty());
  RacingOptions off = options;
  off.crossing_search.enabled = false;
  const auto with = RacingOptimizer(racerQuadrotor(), options).solve(problem);
  const auto without = RacingOptimizer(racerQuadrotor(), off).solve(problem);
  EXPECT_EQ(with.summary.total_time, without.summary.total_time);  // the same code path
  EXPECT_EQ(with.summary.iterations, without.summary.iterations);
}

TEST(CrossingTimeSearch, DynamicProgrammeCostMatchesTheDirectSum) {
  const RacingProblem problem = movingGates(false);
  RacingOptions options;
  options.crossing_search.seeds = 3;
  const CrossingTimeResult r = searchCrossingTimes(problem, racerQuadrotor(), options);
  ASSERT_EQ(r.summary.status, CrossingSearchStatus::kSearched) << r.summary.message;
  ASSERT_FALSE(r.plans.empty());
  double previous = -1.0;
  for (const CrossingTimePlan& plan : r.plans) {
    ASSERT_EQ(plan.times.size(), problem.gates.size());
    EXPECT_NEAR(crossingTimeCost(problem, racerQuadrotor(), options, plan.times), plan.cost,
                kCostTolerance);
    EXPECT_GE(plan.cost, previous);  // best first
    previous = plan.cost;
    double t = problem.start_time;
    for (std::size_t n = 0; n < plan.times.size(); ++n) {
      EXPECT_GE(plan.times[n] - t, options.min_segment_time - 1e-12);
      t = plan.times[n];
      EXPECT_LT((plan.positions[n] - problem.gates[n].center->position(t)).norm(),
                kPositionTolerance);
    }
  }
  // Seeds differ by more than seed_separation at some gate.
  for (std::size_t a = 0; a < r.plans.size(); ++a)
    for (std::size_t b = a + 1; b < r.plans.size(); ++b) {
      double gap = 0.0;
      for (std::size_t n = 0; n < problem.gates.size(); ++n)
        gap = std::max(gap, std::abs(r.plans[a].times[n] - r.plans[b].times[n]));
      EXPECT_GT(gap, options.crossing_search.seed_separation);
    }
}

TEST(CrossingTimeSearch, BestIsNoWorseThanAnyReferenceSchedule) {
  // Reference times are added to the candidates, so the optimum of the DP can only be better;
  // random schedules around a plausible lap (seeded).
  const RacingProblem problem = movingGates(false);
  const RacingOptions options;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> segment(0.4, 1.2);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<double> times;
    double t = problem.start_time;
    for (std::size_t n = 0; n < problem.gates.size(); ++n) times.push_back(t += segment(rng));
    const CrossingTimeResult r = searchCrossingTimes(problem, racerQuadrotor(), options, &times);
    ASSERT_FALSE(r.plans.empty());
    EXPECT_NEAR(r.summary.reference_cost,
                crossingTimeCost(problem, racerQuadrotor(), options, times), kCostTolerance);
    EXPECT_LE(r.summary.best_cost, r.summary.reference_cost + kCostTolerance) << trial;
  }
}

TEST(CrossingTimeSearch, NoCandidateIsBeforeAnEarliestCrossing) {
  // Bound the moving gates 0.5 s after the unbounded optimum: every searched time respects it,
  // and a schedule that does not costs +inf in the surrogate.
  RacingProblem problem = movingGates(false);
  const RacingOptions options;
  const CrossingTimeResult free = searchCrossingTimes(problem, racerQuadrotor(), options);
  ASSERT_FALSE(free.plans.empty());
  const std::vector<double> free_times = free.plans.front().times;
  for (std::size_t n = 0; n < problem.gates.size(); ++n)
    problem.gates[n].earliest_crossing = free_times[n] + 0.5;
  const CrossingTimeResult held = searchCrossingTimes(problem, racerQuadrotor(), options);
  ASSERT_FALSE(held.plans.empty()) << held.summary.message;
  for (std::size_t n = 0; n < problem.gates.size(); ++n)
    EXPECT_GE(held.plans.front().times[n], problem.gates[n].earliest_crossing) << n;
  EXPECT_EQ(crossingTimeCost(problem, racerQuadrotor(), options, free_times),
            std::numeric_limits<double>::infinity());
}

TEST(CrossingTimeSearch, FindsTheBruteForceOptimumPhase) {
  // One gate 12 m ahead sliding +-3 m along the flight direction (period 4 s), then a static
  // gate: the DP's schedule against an exhaustive search of the same surrogate on a 10 ms grid.
  RacingProblem problem;
  problem.start.col(0) = Eigen::Vector3d(0, 0, 2);
  const auto motion = std::make_shared<core::SinusoidMotion>(
      Eigen::Vector3d(12, 0, 2), Eigen::Vector3d::UnitX(), 3.0, 4.0, 0.0);
  problem.gates.push_back(target(motion));
  problem.gates.push_back(target(at(20, 0, 2)));
  const core::QuadrotorParams quadrotor = racerQuadrotor();
  const RacingOptions options;
  const CrossingTimeResult r = searchCrossingTimes(problem, quadrotor, options);
  ASSERT_FALSE(r.plans.empty());
  constexpr double kStep = 0.01;  // s
  double best = std::numeric_limits<double>::infinity(), best_t1 = 0.0;
  for (double t1 = 0.3; t1 < 6.0; t1 += kStep)
    for (double t2 = t1 + options.min_segment_time; t2 < t1 + 3.0; t2 += kStep) {
      const double c = crossingTimeCost(problem, quadrotor, options, {t1, t2});
      if (c < best) best = c, best_t1 = t1;
    }
  // The DP's candidates are window / (K - 1) = 65 ms apart: it may lose about one spacing.
  const double spacing =
      options.crossing_search.window / (options.crossing_search.candidates_per_gate - 1);
  EXPECT_LE(r.plans.front().cost, best + spacing);
  EXPECT_GE(r.plans.front().cost, best - kStep);  // and it is no better than exhaustive
  EXPECT_NEAR(r.plans.front().times[0], best_t1, 2.0 * spacing);  // the same phase
  // The surrogate's accelerations stay within its thrust bound F up to the hinge's slack.
  const double F =
      quadrotor.gravity + options.crossing_search.acceleration_fraction *
                              (quadrotor.thrust_max / quadrotor.mass - quadrotor.gravity);
  for (const Eigen::Vector3d& a : r.plans.front().accelerations)
    EXPECT_LE((a + Eigen::Vector3d(0, 0, quadrotor.gravity)).norm(), 1.05 * F);
}

TEST(CrossingTimeSearch, SeedEndsEverySegmentAtTheGate) {
  const RacingProblem problem = movingGates(false);
  RacingOptions options = RacingOptions::globalDefaults();
  const CrossingTimeResult r = searchCrossingTimes(problem, racerQuadrotor(), options);
  ASSERT_FALSE(r.plans.empty());
  const CrossingTimePlan& plan = r.plans.front();
  const RacingSolution seed = seedFromCrossingTimes(problem, plan, options.pieces_per_segment);
  ASSERT_EQ(seed.durations.size(), problem.gates.size());
  RacingCost cost(problem, racerQuadrotor(), options);
  std::vector<double> x = cost.pack(seed);
  double value = 0.0;
  ASSERT_TRUE(cost.evaluate(x.data(), &value, nullptr));
  const core::PiecewisePolynomial trajectory = cost.trajectory();
  for (std::size_t n = 0; n < problem.gates.size(); ++n) {
    EXPECT_NEAR(problem.start_time +
                    std::accumulate(seed.durations.begin(), seed.durations.begin() + n + 1, 0.0),
                plan.times[n], 1e-12);
    EXPECT_LT((trajectory.position(plan.times[n]) - plan.positions[n]).norm(), 1e-6);
    EXPECT_LT((seed.velocities[n] - plan.velocities[n]).norm(), 1e-12);
  }
  // Quintic Hermite: a straight constant-velocity schedule gives waypoints on the line.
  RacingProblem line;
  line.start.col(0) = Eigen::Vector3d::Zero();
  line.start.col(1) = Eigen::Vector3d(5, 0, 0);
  line.gates.push_back(target(at(5, 0, 0)));
  CrossingTimePlan straight;
  straight.times = {1.0};
  straight.positions = {Eigen::Vector3d(5, 0, 0)};
  straight.velocities = {Eigen::Vector3d(5, 0, 0)};
  straight.accelerations = {Eigen::Vector3d::Zero()};
  const RacingSolution s = seedFromCrossingTimes(line, straight, 4);
  for (int i = 0; i < 3; ++i)
    EXPECT_LT((s.waypoints[0].col(i) - Eigen::Vector3d(5.0 * (i + 1) / 4, 0, 0)).norm(), 1e-12);
}

TEST(CrossingTimeSearch, GlobalPlanThroughMovingGatesIsUsableAndNearTheFrozenLap) {
  // The must-show as a unit test (the planner's global settings).
  RacingOptions options = RacingOptions::globalDefaults();
  const auto frozen = RacingOptimizer(racerQuadrotor(), options).solve(movingGates(true));
  ASSERT_TRUE(frozen.summary.usable) << frozen.summary.message;
  const auto moving = RacingOptimizer(racerQuadrotor(), options).solve(movingGates(false));
  EXPECT_TRUE(moving.summary.usable) << moving.summary.message;
  EXPECT_LE(moving.summary.total_time, kLapRatioBound * frozen.summary.total_time)
      << moving.summary.message;
  EXPECT_NE(moving.summary.message.find("crossing-time search"), std::string::npos);
}

TEST(CrossingTimeSearch, ReplanKeepsAGoodWarmStartAndReplacesABadOne) {
  const RacingProblem full = movingGates(false);
  RacingProblem problem;
  problem.start = full.start;
  problem.gates = {full.gates[0], full.gates[1]};
  const RacingOptions options;
  const CrossingTimeResult r = searchCrossingTimes(problem, racerQuadrotor(), options);
  ASSERT_FALSE(r.plans.empty());
  // Twice as slow as the searched schedule: replaced by a faster one.
  RacingSolution slow = seedFromCrossingTimes(problem, r.plans.front(), options.pieces_per_segment);
  for (double& d : slow.durations) d *= 2.0;
  const RacingSolution before = slow;
  CrossingTimeSummary summary;
  EXPECT_TRUE(retimeWithCrossingTimeSearch(problem, racerQuadrotor(), options, &slow, &summary));
  EXPECT_LT(summary.best_cost, summary.reference_cost - options.crossing_search.replan_hysteresis);
  EXPECT_LT(slow.durations[0] + slow.durations[1], before.durations[0] + before.durations[1]);
  // The replacement itself is kept (nothing better by the hysteresis).
  RacingSolution good = slow;
  EXPECT_FALSE(retimeWithCrossingTimeSearch(problem, racerQuadrotor(), options, &good, &summary));
  EXPECT_EQ(good.durations, slow.durations);
  // Off: never touched.
  RacingOptions off = options;
  off.crossing_search.enabled = false;
  RacingSolution untouched = before;
  EXPECT_FALSE(retimeWithCrossingTimeSearch(problem, racerQuadrotor(), off, &untouched));
}

TEST(CrossingTimeSearch, InvalidInputIsReported) {
  RacingProblem problem;
  const RacingOptions options;
  EXPECT_EQ(searchCrossingTimes(problem, racerQuadrotor(), options).summary.status,
            CrossingSearchStatus::kInvalidInput);
  problem = movingGates(false);
  const std::vector<double> wrong_size{1.0};
  const auto r = searchCrossingTimes(problem, racerQuadrotor(), options, &wrong_size);
  EXPECT_EQ(r.summary.status, CrossingSearchStatus::kInvalidInput);
  EXPECT_TRUE(r.plans.empty());
  EXPECT_TRUE(std::isinf(crossingTimeCost(problem, racerQuadrotor(), options, wrong_size)));
}

}  // namespace
}  // namespace racer::planning
