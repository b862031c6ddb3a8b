#include "racer/harness/batch.h"

#include <algorithm>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "racer/core/status.h"

namespace racer::harness {

bool BatchOptions::isValid(std::string* why) const {
  if (last_seed < first_seed) return core::fail(why, "last_seed: must be >= first_seed");
  if (last_seed - first_seed >= kMaxSeeds)
    return core::fail(why, "seeds: at most " + std::to_string(kMaxSeeds) + " per batch");
  if (threads < 1 || threads > 256) return core::fail(why, "threads: must be in 1..256");
  return true;
}

std::string failureCause(const std::string& failure) {
  std::string cause = failure.empty() ? std::string("incomplete") : failure;
  for (const char* cut : {" by ", " at t=", " after "}) {
    const auto at = cause.find(cut);
    if (at != std::string::npos) cause = cause.substr(0, at);
  }
  return cause;
}

namespace {

void pool(const std::vector<PredictionErrors>& run, std::vector<PredictionErrors>* pooled) {
  for (const PredictionErrors& e : run) {
    auto it = std::find_if(pooled->begin(), pooled->end(), [&](const PredictionErrors& p) {
      return p.id == e.id && p.horizon == e.horizon;
    });
    if (it == pooled->end()) it = pooled->insert(pooled->end(), {e.id, e.horizon, {}});
    it->errors.insert(it->errors.end(), e.errors.begin(), e.errors.end());
  }
}

}  // namespace

BatchSummary runBatch(const core::Track& track, const core::QuadrotorParams& quadrotor,
                      const core::PinholeCamera& camera, const ClosedLoopOptions& options,
                      const BatchOptions& batch, const RunObserver& observer) {
  std::string why;
  if (!batch.isValid(&why)) throw std::invalid_argument("batch: " + why);
  if (!options.isValid(&why)) throw std::invalid_argument("closed loop: " + why);
  const int count = batch.count();
  // Per-run results in seed order, whatever order the workers finish in.
  std::vector<RunSummary> summaries(count);
  BatchSummary out;
  out.runs = count;
  std::mutex mutex;
  int next = 0, done = 0;
  const core::Stopwatch watch;
  auto worker = [&] {
    for (;;) {
      int k;
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (next >= count) return;
        k = next++;
      }
      ClosedLoopOptions o = options;
      o.sim.seed = batch.first_seed + static_cast<std::uint32_t>(k);
      o.sim.threads = 1;
      RunSummary s = ClosedLoop(track, quadrotor, camera, o).run();
      std::lock_guard<std::mutex> lock(mutex);
      ++done;
      out.completed += s.completed ? 1 : 0;
      pool(s.prediction_errors, &out.prediction_errors);
      if (observer) {
        BatchProgress p;
        p.done = done;
        p.total = count;
        p.completed = out.completed;
        p.seconds_left = watch.ms() / 1000.0 / done * (count - done);
        observer(o.sim.seed, s, p);
      }
      s.log.clear();  // the per-step log is the observer's; the batch keeps the scores
      summaries[k] = std::move(s);
    }
  };
  std::vector<std::thread> workers;
  for (int i = 0; i < std::min(batch.threads, count); ++i) workers.emplace_back(worker);
  for (std::thread& t : workers) t.join();

  for (const RunSummary& s : summaries) {
    if (s.completed)
      out.lap_times.push_back(s.lap_time);
    else
      ++out.failures_by_cause[failureCause(s.failure)];
    out.collisions += static_cast<int>(s.collisions.size());
    out.safe_stops += s.safe_stop ? 1 : 0;
    out.wall_s.push_back(s.wall_s);
    if (s.replan_ms.count > 0) out.replan_medians.push_back(s.replan_ms.median);
  }
  std::sort(out.prediction_errors.begin(), out.prediction_errors.end(),
            [](const PredictionErrors& a, const PredictionErrors& b) {
              return a.id != b.id ? a.id < b.id : a.horizon < b.horizon;
            });
  return out;
}

}  // namespace racer::harness
