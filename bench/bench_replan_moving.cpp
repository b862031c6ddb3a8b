// Local replans (N = 2, M = 4, config/planner.yaml) through moving gates, with the
// crossing-time search on and off. Each iteration replays a whole flight: a global plan through
// the track's gates, then a replan from its state every 100 ms, warm-started from the previous
// accepted plan (as `racer experiment replan` does on Split-S). Counters: median_ms / p95_ms of
// the replans' wall times, cpu_median_ms of their process CPU times, accepted = accepted / replans.
// Tracks: 0 = config/tracks/moving_gates.yaml (5 gates, 3 moving), 1 = config/tracks/default.yaml
// (12 gates, 3 moving, 2 moving obstacles, flight settings).
//   build/bin/bench_replan_moving --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// Also the search alone (BM_CrossingTimeSearch): N = 2 from the start of moving_gates, and all
// gates.
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <string>
#include <vector>

#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/planning/crossing_time_search.h"
#include "racer/planning/replanner.h"
#include "racer/planning/track_problem.h"

namespace {
using namespace racer;

constexpr double kReplanPeriod = 0.1;   // s, as the closed loop and `racer experiment replan`
constexpr double kStopBeforeEnd = 0.3;  // s: no replan in the last moments of the flight

struct Flight {
  core::Track track;
  core::QuadrotorParams quadrotor;
  io::PlannerConfig config;
  planning::RacingResult global;
};

const Flight& flight(int which) {
  static Flight flights[2];
  static bool ready[2] = {false, false};
  Flight& f = flights[which];
  if (!ready[which]) {
    const std::string dir = io::defaultConfigDir();
    f.track =
        io::loadTrack(dir + (which == 0 ? "/tracks/moving_gates.yaml" : "/tracks/default.yaml"));
    f.quadrotor = io::loadQuadrotor(dir + "/quadrotors/racer.yaml");
    f.config = io::loadPlannerConfig(dir + "/planner.yaml");
    if (which == 1)
      io::applyPlannerConfig(io::YamlField::loadFile(dir + "/planner_flight.yaml"), &f.config);
    planning::BoundaryState start = planning::BoundaryState::Zero();
    start.col(0) = f.track.start_position;
    const auto problem = planning::trackProblem(f.track, start, 0.0, 0,
                                                static_cast<int>(f.track.sequence.size()), true);
    f.global = planning::RacingOptimizer(f.quadrotor, f.config.global).solve(problem);
    ready[which] = true;
  }
  return f;
}

/// CPU time of the process (all threads), ms: on a loaded machine the wall time of a replan
/// includes waiting for a core.
double processCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return 1e3 * ts.tv_sec + 1e-6 * ts.tv_nsec;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

void BM_ReplanAlongFlight(benchmark::State& state) {
  const Flight& f = flight(static_cast<int>(state.range(0)));
  planning::ReplannerOptions options = f.config.replanner;
  options.racing.crossing_search.enabled = state.range(1) != 0;
  const auto& gate_times = f.global.summary.gate_times;
  const int sequence = static_cast<int>(f.track.sequence.size());
  std::vector<double> ms, cpu_ms;
  int replans = 0, accepted = 0;
  for (auto _ : state) {
    planning::Replanner replanner(f.quadrotor, options);
    replanner.setReference(f.global.trajectory, gate_times);
    for (double t = 0.0; t < f.global.summary.total_time - kStopBeforeEnd; t += kReplanPeriod) {
      int next = 0;
      while (next < static_cast<int>(gate_times.size()) && gate_times[next] <= t + 1e-3) ++next;
      if (next >= sequence) break;
      planning::ReplanInput input;
      input.state << f.global.trajectory.position(t), f.global.trajectory.velocity(t),
          f.global.trajectory.acceleration(t);
      input.time = t;
      input.next_sequence_index = next;
      const auto problem =
          planning::trackProblem(f.track, input.state, t, next, options.horizon, false);
      input.gates = problem.gates;
      input.obstacles = problem.obstacles;
      const double cpu_before = processCpuMs();
      const auto outcome = replanner.replan(input);
      cpu_ms.push_back(processCpuMs() - cpu_before);
      benchmark::DoNotOptimize(outcome.accepted);
      ms.push_back(outcome.compute_ms);
      ++replans;
      accepted += outcome.accepted;
    }
  }
  state.counters["median_ms"] = percentile(ms, 0.5);
  state.counters["p95_ms"] = percentile(ms, 0.95);
  state.counters["cpu_median_ms"] = percentile(cpu_ms, 0.5);
  state.counters["accepted"] = replans > 0 ? static_cast<double>(accepted) / replans : 0.0;
  state.counters["replans"] = replans / static_cast<double>(state.iterations());
  state.counters["global_lap_s"] = f.global.summary.total_time;
  state.counters["global_usable"] = f.global.summary.usable;
}
BENCHMARK(BM_ReplanAlongFlight)
    ->ArgNames({"track", "search"})
    ->Args({0, 0})
    ->Args({0, 1})
    ->Args({1, 0})
    ->Args({1, 1})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

void BM_CrossingTimeSearch(benchmark::State& state) {
  const Flight& f = flight(0);
  planning::BoundaryState start = planning::BoundaryState::Zero();
  start.col(0) = f.track.start_position;
  const bool all = state.range(0) != 0;
  const planning::RacingOptions& options = all ? f.config.global : f.config.replanner.racing;
  const auto problem = planning::trackProblem(
      f.track, start, 0.0, 0, all ? static_cast<int>(f.track.sequence.size()) : 2, all);
  for (auto _ : state) {
    const auto r = planning::searchCrossingTimes(problem, f.quadrotor, options);
    benchmark::DoNotOptimize(r.plans.data());
  }
}
void BM_RetimeWarmStart(benchmark::State& state) {
  // The replanner's hook alone: search (N = 2) with its acceleration descent and the seed test.
  const Flight& f = flight(0);
  const planning::RacingOptions& options = f.config.replanner.racing;
  planning::BoundaryState start = planning::BoundaryState::Zero();
  start.col(0) = f.track.start_position;
  const auto problem = planning::trackProblem(f.track, start, 0.0, 0, 2, false);
  const planning::RacingSolution base = planning::initialGuess(problem, options);
  for (auto _ : state) {
    planning::RacingSolution guess = base;
    benchmark::DoNotOptimize(
        planning::retimeWithCrossingTimeSearch(problem, f.quadrotor, options, &guess));
  }
}
BENCHMARK(BM_RetimeWarmStart)->Unit(benchmark::kMicrosecond);

BENCHMARK(BM_CrossingTimeSearch)
    ->ArgName("all_gates")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
