// Global plan from rest through every gate of the Split-S benchmark (config/problems/
// split_s_global.yaml, as `racer plan` runs it). One benchmark iteration = one whole solve.
// Variants in one run, so they can be compared as a ratio on a shared machine:
//   shipped - the problem file as it is (the global default: 2 evaluation threads);
//   serial  - the same on the calling thread alone (evaluation_threads: 1).
// Both give the same plan: the per-segment sums are merged in segment order.
// Counters: lap_s (planned lap), usable (1/0), iterations, evaluations, max_body_rate,
// max_thrust, compute_ms (the solver's own wall clock), process_cpu_ms (CPU time of all threads
// per solve).
#include <benchmark/benchmark.h>

#include <ctime>
#include <fstream>
#include <sstream>
#include <string>

#include "racer/apps/json_commands.h"
#include "racer/io/planner_config.h"
#include "racer/io/yaml_field.h"

namespace {

using namespace racer;

double processCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

/// The problem file's text with `extra` lines added to its `planner:` map.
std::string problemText(const std::string& file, const std::string& extra) {
  std::ifstream in(file);
  std::stringstream text;
  std::string line;
  while (std::getline(in, line)) {
    text << line << '\n';
    if (line == "planner:") text << extra;
  }
  return text.str();
}

void runPlan(benchmark::State& state, const std::string& extra) {
  const std::string config_dir = io::defaultConfigDir();
  const std::string file = config_dir + "/problems/split_s_global.yaml";
  const io::YamlField root = io::YamlField::loadText(problemText(file, extra), file);
  nlohmann::json out;
  double cpu_ms = 0.0, compute_ms = 0.0;
  for (auto _ : state) {
    const double cpu_begin = processCpuMs();
    out = apps::planJson(root, config_dir);
    cpu_ms += processCpuMs() - cpu_begin;
    compute_ms += out["compute_ms"].get<double>();
    benchmark::DoNotOptimize(out);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["lap_s"] = out["total_time"].get<double>();
  state.counters["usable"] = out["status"] == "ok" ? 1.0 : 0.0;
  state.counters["iterations"] = out["iterations"].get<double>();
  state.counters["max_body_rate"] = out["max_body_rate"].get<double>();
  state.counters["max_thrust"] = out["max_thrust"].get<double>();
  state.counters["compute_ms"] = compute_ms / n;
  state.counters["process_cpu_ms"] = cpu_ms / n;
}

void BM_SplitSGlobal_Shipped(benchmark::State& state) { runPlan(state, ""); }
void BM_SplitSGlobal_Serial(benchmark::State& state) {
  runPlan(state, "  evaluation_threads: 1\n");
}

BENCHMARK(BM_SplitSGlobal_Shipped)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SplitSGlobal_Serial)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
