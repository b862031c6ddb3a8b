// Local replans (N = 2 gates ahead, M = 4 pieces) from states along the Split-S global plan,
// as in flight: one Replanner per run, warm-started from its last accepted plan and from the
// global reference. One benchmark iteration = the whole sequence of replans from
// kStates states evenly spaced in time along the plan. Two variants in one run:
//   legacy  - the local settings shipped before the speed work (listed in legacyOptions());
//   current - config/planner.yaml as shipped.
// Counters: median_ms, p95_ms (per replan, wall), median_cpu_ms, p95_cpu_ms (thread CPU), rejected
// (of kStates), mean_iterations. RACER_BENCH_LOG=1 prints every replan on stderr.
// bench/replan_table.py turns the JSON into the README table with the legacy/current ratio.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <stdexcept>
#include <vector>

#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/planning/replanner.h"
#include "racer/planning/track_problem.h"

namespace {

using namespace racer;

constexpr int kStates = 40;         // replan states along the plan (Must show: >= 40)
constexpr double kEndMargin = 0.3;  // s: no replan this close to the finish
constexpr double kGateEps = 1e-3;   // s: a gate crossed this long ago counts as passed

struct Setup {
  core::Track track;
  core::QuadrotorParams quadrotor;
  io::PlannerConfig config;
  planning::RacingResult global;
};

const Setup& setup() {
  static const Setup s = [] {
    const std::string dir = io::defaultConfigDir();
    Setup out;
    out.track = io::loadTrack(dir + "/tracks/split_s.yaml");
    out.quadrotor = io::loadQuadrotor(dir + "/quadrotors/split_s_quadrotor.yaml");
    out.config = io::loadPlannerConfig(dir + "/planner.yaml");
    planning::BoundaryState start = planning::BoundaryState::Zero();
    start.col(0) = out.track.start_position;
    const auto problem = planning::trackProblem(out.track, start, 0.0, 0,
                                                static_cast<int>(out.track.sequence.size()));
    out.global = planning::RacingOptimizer(out.quadrotor, out.config.global).solve(problem);
    if (!out.global.summary.usable)
      throw std::runtime_error("global plan failed: " + out.global.summary.message);
    return out;
  }();
  return s;
}

/// The local settings before the speed work (commit 5eb6fb0's config/planner.yaml).
planning::ReplannerOptions legacyOptions() {
  planning::ReplannerOptions o;
  o.horizon = 2;
  o.racing = planning::RacingOptions();
  o.racing.pieces_per_segment = 4;
  o.racing.samples_per_piece = 8;
  o.racing.time_weight = 1.0e4;
  o.racing.limit_margin = 0.93;
  o.racing.max_iterations = 200;
  o.racing.function_tolerance = 1.0e-5;
  o.racing.jerk_continuity_weight = 0.0;
  o.racing.max_detour_factor = 3.0;
  return o;
}

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

void runSequence(benchmark::State& state, const planning::ReplannerOptions& options) {
  const Setup& s = setup();
  const auto& gate_times = s.global.summary.gate_times;
  const double t_end = s.global.summary.total_time - kEndMargin;
  std::vector<double> ms, cpu_ms;
  int rejected = 0, iterations = 0, replans = 0;
  double planned_time = 0.0;                                   // s, summed over accepted replans
  const bool log = std::getenv("RACER_BENCH_LOG") != nullptr;  // one line per replan
  for (auto _ : state) {
    planning::Replanner replanner(s.quadrotor, options);
    replanner.setReference(s.global.trajectory, gate_times);
    for (int k = 0; k < kStates; ++k) {
      const double t = t_end * k / kStates;
      int next = 0;
      while (next < static_cast<int>(gate_times.size()) && gate_times[next] <= t + kGateEps) ++next;
      planning::ReplanInput input;
      input.state << s.global.trajectory.position(t), s.global.trajectory.velocity(t),
          s.global.trajectory.acceleration(t);
      input.time = t;
      input.next_sequence_index = next;
      const auto problem = planning::trackProblem(s.track, input.state, t, next, options.horizon);
      input.gates = problem.gates;
      input.obstacles = problem.obstacles;
      const auto begin = std::chrono::steady_clock::now();
      const double cpu_begin = threadCpuMs();
      const planning::ReplanOutcome outcome = replanner.replan(input);
      ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin)
              .count());
      cpu_ms.push_back(threadCpuMs() - cpu_begin);
      if (log)
        std::fprintf(stderr,
                     "t %.3f next %d accepted %d iterations %d evals %d time %.3f ms %.3f: %s\n", t,
                     next, outcome.accepted, outcome.best.summary.iterations,
                     outcome.best.summary.evaluations, outcome.best.summary.total_time,
                     cpu_ms.back(), outcome.reason.c_str());
      rejected += !outcome.accepted;
      if (outcome.accepted) planned_time += outcome.best.summary.total_time;
      iterations += outcome.best.summary.iterations;
      ++replans;
      benchmark::DoNotOptimize(outcome);
    }
  }
  state.counters["median_ms"] = percentile(ms, 0.5);
  state.counters["p95_ms"] = percentile(ms, 0.95);
  // Thread CPU time: what a replan costs without the other processes of a loaded machine
  // (no obstacles on Split-S, so the replan runs on the calling thread alone).
  state.counters["median_cpu_ms"] = percentile(cpu_ms, 0.5);
  state.counters["p95_cpu_ms"] = percentile(cpu_ms, 0.95);
  state.counters["rejected"] = static_cast<double>(rejected) / state.iterations();
  state.counters["mean_iterations"] = static_cast<double>(iterations) / replans;
  state.counters["states"] = kStates;
  // Mean duration of the accepted plans (through 2 gates), s: early stops must not be slower.
  state.counters["mean_plan_s"] = planned_time / std::max(1, replans - rejected);
}

void BM_ReplanSplitS_Legacy(benchmark::State& state) { runSequence(state, legacyOptions()); }
void BM_ReplanSplitS_Current(benchmark::State& state) {
  runSequence(state, setup().config.replanner);
}

BENCHMARK(BM_ReplanSplitS_Legacy)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReplanSplitS_Current)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
