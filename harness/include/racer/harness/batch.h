#pragma once
// Monte-Carlo batches of closed-loop runs: one ClosedLoop per seed, `threads` runs at a time
// (each run single-threaded), pooled into the statistics a batch reports.

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "racer/harness/closed_loop.h"

namespace racer::harness {

struct BatchOptions {
  std::uint32_t first_seed = 1;
  std::uint32_t last_seed = 1;  ///< inclusive, >= first_seed
  int threads = 2;              ///< runs at a time, 1..256
  /// At most this many seeds per batch (memory and time are linear in it).
  static constexpr std::uint32_t kMaxSeeds = 100000;
  bool isValid(std::string* why) const;
  int count() const { return static_cast<int>(last_seed - first_seed + 1); }
};

/// Where a batch stands after a run (for progress lines).
struct BatchProgress {
  int done = 0, total = 0, completed = 0;
  double seconds_left = 0.0;  ///< extrapolated from the mean wall clock per run so far
};

struct BatchSummary {
  int runs = 0, completed = 0;
  int collisions = 0;  ///< over all runs
  int safe_stops = 0;  ///< runs the pipeline ended with a safe stop (RunSummary::safe_stop)
  /// Failed runs by cause (RunSummary::failureCause), sorted by cause.
  std::map<std::string, int> failures_by_cause;
  std::vector<double> lap_times;       ///< s, completed runs only
  std::vector<double> wall_s;          ///< s, every run
  std::vector<double> replan_medians;  ///< ms, runs that replanned
  /// Every run's prediction errors pooled per object and horizon, sorted by (id, horizon).
  std::vector<PredictionErrors> prediction_errors;
};

/// "missed gate G2 (sequence 1) by 1.62 m" -> "missed gate G2 (sequence 1)": a failure
/// without the run's numbers, so that failures of the same kind count together.
std::string failureCause(const std::string& failure);

/// Called once per finished run, from the worker that ran it, serialised with the other
/// workers (so it may write files and print without its own lock).
using RunObserver = std::function<void(std::uint32_t seed, const RunSummary& summary,
                                       const BatchProgress& progress)>;

/// Runs seeds first_seed..last_seed with `options` (its sim.seed and sim.threads are set per
/// run). Throws std::invalid_argument when batch or closed-loop options are invalid.
BatchSummary runBatch(const core::Track& track, const core::QuadrotorParams& quadrotor,
                      const core::PinholeCamera& camera, const ClosedLoopOptions& options,
                      const BatchOptions& batch, const RunObserver& observer = {});

}  // namespace racer::harness
