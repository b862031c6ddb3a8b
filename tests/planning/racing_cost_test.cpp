// RacingCost with evaluation threads (RacingOptions::evaluation_threads): the segments'
// constraint points are shared out between threads and the sums merged in segment order, so
// cost and gradient must be bit-identical to one thread's, and so must a whole solve.
#include <gtest/gtest.h>

#include <memory>
#include <random>

#include "racer/core/worker_pool.h"
#include "racer/planning/racing_optimizer.h"
#include "racing_test_support.h"

namespace racer::planning {
namespace {

constexpr int kGates = 7;
constexpr int kRandomPoints = 5;

core::QuadrotorParams quadrotor() { return testQuadrotor(true); }

/// A zig-zag of gates (the last one moving), an obstacle moving across the route and an
/// attitude gate: every kind of penalty term is on some segment.
RacingProblem problem() {
  RacingProblem p;
  p.start.col(0) = Eigen::Vector3d(0, 0, 1.5);
  p.start.col(1) = Eigen::Vector3d(2, 0, 0);
  p.start_time = 0.25;
  for (int n = 0; n < kGates; ++n) {
    const Eigen::Vector3d at(5.0 * (n + 1), n % 2 == 0 ? 1.5 : -1.5, 2.0 + 0.3 * (n % 3));
    GateTarget g{
        std::make_shared<core::StaticMotion>(at), Eigen::Vector3d::UnitX(), std::nullopt, {}};
    if (n == kGates - 1)
      g.center =
          std::make_shared<core::BackAndForthMotion>(at, Eigen::Vector3d::UnitY(), 1.0, 2.0, 0.3);
    p.gates.push_back(g);
  }
  p.gates[3].attitude = core::GateAttitude{Eigen::Vector3d(0, 0.6, 0.8).normalized(), 0.2};
  p.obstacles = {swingingObstacle(Eigen::Vector3d(12, 0, 2))};
  return p;
}

class RacingCostThreadsTest : public ::testing::TestWithParam<int> {};

TEST_P(RacingCostThreadsTest, CostAndGradientAreTheSameForAnyThreadCount) {
  const RacingProblem p = problem();
  RacingOptions options;
  options.samples_per_piece = 10;  // 41 points per segment: three batches, the last partial
  options.initial_speed = 9.0;     // fast enough that the thrust and rate penalties are on
  options.jerk_continuity_weight = GetParam() % 2 == 0 ? 0.0 : 20.0;
  RacingCost serial(p, quadrotor(), options);
  RacingOptions threaded_options = options;
  threaded_options.evaluation_threads = 2 + GetParam() % 2;
  core::WorkerPool pool(threaded_options.evaluation_threads);
  RacingCost threaded(p, quadrotor(), threaded_options, &pool);

  std::vector<double> x = serial.pack(initialGuess(p, options));
  std::mt19937 rng(100 + GetParam());
  std::normal_distribution<double> noise(0.0, 0.05);
  for (double& v : x) v += noise(rng);
  std::vector<double> grad_serial(x.size()), grad_threaded(x.size());
  for (int repeat = 0; repeat < kRandomPoints; ++repeat) {
    double cost_serial = 0.0, cost_threaded = 0.0;
    ASSERT_TRUE(serial.evaluate(x.data(), &cost_serial, grad_serial.data()));
    ASSERT_TRUE(threaded.evaluate(x.data(), &cost_threaded, grad_threaded.data()));
    EXPECT_EQ(cost_threaded, cost_serial);
    for (std::size_t a = 0; a < x.size(); ++a)
      ASSERT_EQ(grad_threaded[a], grad_serial[a]) << "parameter " << a;
    RacingSummary breakdown;
    serial.fillBreakdown(&breakdown);
    double penalties = 0.0;
    for (const auto& term : breakdown.penalty_costs) penalties += term.second;
    EXPECT_GT(penalties, 0.0) << "the point should exercise the penalties";
    for (double& v : x) v += noise(rng);
  }
}

TEST_P(RacingCostThreadsTest, SolveIsTheSameForAnyThreadCount) {
  const RacingProblem p = problem();
  RacingOptions options;
  options.samples_per_piece = 6 + GetParam();
  options.limit_margin = 0.93;
  options.max_iterations = 150;
  const RacingResult serial = RacingOptimizer(quadrotor(), options).solve(p);
  options.evaluation_threads = 2;
  const RacingResult threaded = RacingOptimizer(quadrotor(), options).solve(p);
  EXPECT_EQ(threaded.summary.iterations, serial.summary.iterations);
  EXPECT_EQ(threaded.summary.cost, serial.summary.cost);
  EXPECT_EQ(threaded.summary.total_time, serial.summary.total_time);
  ASSERT_EQ(threaded.trajectory.pieces().size(), serial.trajectory.pieces().size());
  for (std::size_t i = 0; i < serial.trajectory.pieces().size(); ++i)
    EXPECT_EQ(threaded.trajectory.pieces()[i].coeffs, serial.trajectory.pieces()[i].coeffs)
        << "piece " << i;
}

INSTANTIATE_TEST_SUITE_P(Seeds, RacingCostThreadsTest, ::testing::Range(0, 4));

TEST(RacingOptions, EvaluationThreadsOutsideTheirRangeAreInvalid) {
  RacingOptions options;
  std::string why;
  options.evaluation_threads = 0;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("evaluation_threads"), std::string::npos) << why;
  options.evaluation_threads = 65;
  EXPECT_FALSE(options.isValid(&why));
  options.evaluation_threads = 2;
  EXPECT_TRUE(options.isValid(&why)) << why;
}

}  // namespace
}  // namespace racer::planning
