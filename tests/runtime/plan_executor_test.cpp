// Plan executors: the simulated one releases a solve after its latency on the simulated clock;
// the threaded one solves on its own thread and gives the same result (the replanner is
// deterministic), so live and simulated modes plan alike.
#include "racer/runtime/plan_executor.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <thread>

#include "racer/planning/track_problem.h"

namespace racer::runtime {
namespace {

constexpr double kLatency = 0.005;                   // s, the closed loop's planning latency
constexpr double kSameResult = 1e-12;                // s, identical solves
constexpr auto kMaxWait = std::chrono::seconds(30);  // a solve takes milliseconds

PlanCandidate twoGateCandidate() {
  core::Track track;
  for (int i = 0; i < 2; ++i) {
    core::Gate g;
    g.id = "G" + std::to_string(i);
    g.center = Eigen::Vector3d(8.0 * (i + 1), 2.0 * i, 2.0);
    g.motion = std::make_shared<core::StaticMotion>(g.center);
    track.gates.push_back(g);
    track.sequence.push_back(i);
  }
  planning::BoundaryState x0 = planning::BoundaryState::Zero();
  x0.col(0) = Eigen::Vector3d(0, 0, 2);
  const planning::RacingProblem problem = planning::trackProblem(track, x0, 0.0, 0, 2, true);
  PlanCandidate c;
  c.estimate = track;
  c.input.state = x0;
  c.input.gates = problem.gates;
  return c;
}

planning::ReplannerOptions options() {
  planning::ReplannerOptions o;
  o.topologies = false;
  o.threads = 1;
  return o;
}

TEST(SimulatedPlanExecutor, ReleasesTheSolveAfterItsLatency) {
  SimulatedPlanExecutor executor(core::QuadrotorParams{}, options(), kLatency);
  ASSERT_TRUE(executor.idle());
  executor.submit(twoGateCandidate(), 1.0);
  EXPECT_FALSE(executor.idle());
  EXPECT_FALSE(executor.poll(1.0 + 0.5 * kLatency).has_value());
  const std::optional<SolvedCandidate> solved = executor.poll(1.0 + kLatency);
  ASSERT_TRUE(solved.has_value());
  EXPECT_DOUBLE_EQ(solved->available, 1.0 + kLatency);
  EXPECT_TRUE(solved->candidate.outcome.accepted) << solved->candidate.outcome.reason;
  ASSERT_TRUE(solved->candidate.trajectory);
  EXPECT_TRUE(executor.idle());
}

TEST(ThreadedPlanExecutor, SolvesOffTheCallingThreadWithTheSameResult) {
  SimulatedPlanExecutor reference(core::QuadrotorParams{}, options(), 0.0);
  reference.submit(twoGateCandidate(), 0.0);
  const std::optional<SolvedCandidate> expected = reference.poll(0.0);
  ASSERT_TRUE(expected.has_value());

  ThreadedPlanExecutor executor(core::QuadrotorParams{}, options());
  executor.submit(twoGateCandidate(), 0.0);
  std::optional<SolvedCandidate> solved;
  const auto deadline = std::chrono::steady_clock::now() + kMaxWait;
  while (!solved && std::chrono::steady_clock::now() < deadline) {
    solved = executor.poll(0.0);
    if (!solved) std::this_thread::yield();
  }
  ASSERT_TRUE(solved.has_value()) << "no result within the wait bound";
  const std::vector<double>& a = expected->candidate.outcome.best.summary.gate_times;
  const std::vector<double>& b = solved->candidate.outcome.best.summary.gate_times;
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_NEAR(a[k], b[k], kSameResult);
  EXPECT_TRUE(executor.idle());
}

TEST(ThreadedPlanExecutor, RejectsInvalidThreadOptions) {
  for (const auto& set : std::vector<std::function<void(ThreadedExecutorOptions*)>>{
           [](ThreadedExecutorOptions* o) { o->repetitions = 0; },
           [](ThreadedExecutorOptions* o) { o->repetitions = 1001; },
           [](ThreadedExecutorOptions* o) { o->min_solve_ms = -1.0; },
           [](ThreadedExecutorOptions* o) { o->min_solve_ms = std::nan(""); },
           [](ThreadedExecutorOptions* o) { o->planner_nice = 20; }}) {
    ThreadedExecutorOptions threading;
    set(&threading);
    EXPECT_THROW(ThreadedPlanExecutor(core::QuadrotorParams{}, options(), threading),
                 std::invalid_argument);
  }
}

TEST(SolveCandidate, PadsTheSolveToTheMinimumWallClock) {
  // The slow-planner aid must take at least the requested time, whatever the machine.
  constexpr double kMinMs = 30.0;
  planning::Replanner replanner(core::QuadrotorParams{}, options());
  PlanCandidate candidate = twoGateCandidate();
  const double ms = solveCandidate(replanner, &candidate, 1, kMinMs);
  EXPECT_GE(ms, kMinMs);
  EXPECT_TRUE(candidate.outcome.accepted) << candidate.outcome.reason;
  EXPECT_TRUE(candidate.trajectory);
}

}  // namespace
}  // namespace racer::runtime
