#pragma once
// Small helpers every module shares: the `isValid(std::string* why)` idiom, a wall-clock
// stopwatch for compute-time reporting, and the count / median / p95 / max summary that every
// timing in a JSON summary uses.

#include <chrono>
#include <string>
#include <vector>

namespace racer::core {

/// Writes `reason` to *why (when why is not null) and returns false: `return fail(why, "x: ...")`.
inline bool fail(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return false;
}

/// Wall-clock stopwatch (steady clock), for reporting compute times only: simulated runs
/// never branch on it unless a measured-latency mode is asked for.
class Stopwatch {
 public:
  Stopwatch() : start_(Clock::now()) {}
  void restart() { start_ = Clock::now(); }
  double ms() const {
    return std::chrono::duration<double, std::milli>(Clock::now() - start_).count();
  }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_;
};

/// v with `digits` decimals (fixed notation), for progress lines and messages.
std::string formatFixed(double v, int digits = 2);

/// count, median, p95 (nearest rank) and max of a list of values (e.g. timings in ms); all 0
/// for an empty list.
struct TimingStats {
  int count = 0;
  double median = 0.0, p95 = 0.0, max = 0.0;
  static TimingStats of(std::vector<double> values);
};

}  // namespace racer::core
