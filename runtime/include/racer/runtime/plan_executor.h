#pragma once
// Where replans are solved. The pipeline hands a candidate (start state, targets, the map it
// was planned on) to an executor and later collects it solved:
//  - SimulatedPlanExecutor solves at once and releases the result after a latency on the
//    simulated clock (fixed, or the measured compute time): deterministic;
//  - ThreadedPlanExecutor solves on its own thread, so frames keep flowing while it solves;
//    the result is released as soon as it is done (wall clock).
// Each executor owns its planning::Replanner, whose warm start is the plan it accepted last.

#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "racer/core/quadrotor.h"
#include "racer/planning/replanner.h"
#include "racer/runtime/plan_arbiter.h"

namespace racer::runtime {

struct SolvedCandidate {
  PlanCandidate candidate;  ///< with outcome and trajectory filled in
  double compute_ms = 0.0;  ///< wall clock of the solve
  double available = 0.0;   ///< s, when the result may be used (executor's clock)
};

class PlanExecutor {
 public:
  virtual ~PlanExecutor() = default;
  /// Global reference for the replanner's warm starts (gate_times one per target).
  virtual void setReference(const core::PiecewisePolynomial& reference,
                            const std::vector<double>& gate_times) = 0;
  /// True when a new candidate may be submitted (one at a time is in flight).
  virtual bool idle() const = 0;
  /// Starts solving `candidate` at time `now`. Only when idle().
  virtual void submit(PlanCandidate candidate, double now) = 0;
  /// The solved candidate when its result is available at `now`.
  virtual std::optional<SolvedCandidate> poll(double now) = 0;
};

/// Builds an executor for the pipeline's replanner settings.
using ExecutorFactory = std::function<std::unique_ptr<PlanExecutor>(
    const core::QuadrotorParams& quadrotor, const planning::ReplannerOptions& options)>;
/// Simulated clock: results `latency` s after submit (or the measured compute time).
ExecutorFactory simulatedExecutor(double latency, bool measured_latency = false);
/// How the threaded executor runs its solves.
struct ThreadedExecutorOptions {
  /// Testing aid (a slow planner): every solve is repeated this many times. 1..1000.
  int repetitions = 1;
  /// Testing aid (a slow planner): a solve is repeated until it has taken at least this
  /// much wall clock, ms (0: no padding). 0..10000. Measured, so it is slow on any machine.
  double min_solve_ms = 0.0;
  /// Linux nice increment of the planner thread (0..19; default 10). A late plan is
  /// tolerated (the last good one stays in force), a late frame or command is not: when the
  /// cores are contended the frame thread wins. 0 keeps the caller's priority.
  int planner_nice = 10;
  bool isValid(std::string* why) const;
};
/// Own thread, real time.
ExecutorFactory threadedExecutor(ThreadedExecutorOptions options = {});

/// Solves one candidate with `replanner` (fills outcome, trajectory); returns compute ms.
/// The solve is repeated `repetitions` times and until `min_ms` of wall clock have passed.
double solveCandidate(planning::Replanner& replanner, PlanCandidate* candidate, int repetitions = 1,
                      double min_ms = 0.0);

class SimulatedPlanExecutor final : public PlanExecutor {
 public:
  /// latency: s on the simulated clock from submit to availability; measured_latency: use
  /// the measured compute time instead (not deterministic).
  SimulatedPlanExecutor(const core::QuadrotorParams& quadrotor,
                        const planning::ReplannerOptions& options, double latency,
                        bool measured_latency = false);
  void setReference(const core::PiecewisePolynomial& reference,
                    const std::vector<double>& gate_times) override;
  bool idle() const override { return !pending_; }
  void submit(PlanCandidate candidate, double now) override;
  std::optional<SolvedCandidate> poll(double now) override;

 private:
  planning::Replanner replanner_;
  double latency_;
  bool measured_latency_;
  std::optional<SolvedCandidate> pending_;
};

class ThreadedPlanExecutor final : public PlanExecutor {
 public:
  /// Throws std::invalid_argument naming the field when `threading` is not valid.
  ThreadedPlanExecutor(const core::QuadrotorParams& quadrotor,
                       const planning::ReplannerOptions& options,
                       ThreadedExecutorOptions threading = {});
  ~ThreadedPlanExecutor() override;
  void setReference(const core::PiecewisePolynomial& reference,
                    const std::vector<double>& gate_times) override;
  bool idle() const override;
  void submit(PlanCandidate candidate, double now) override;
  std::optional<SolvedCandidate> poll(double now) override;

 private:
  void work();
  planning::Replanner replanner_;
  ThreadedExecutorOptions threading_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::optional<PlanCandidate> job_;
  std::optional<SolvedCandidate> done_;
  bool busy_ = false, stop_ = false;
  std::thread worker_;
};

}  // namespace racer::runtime
