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
/// Own thread; every solve repeated `repetitions` times (testing aid: a slow planner).
ExecutorFactory threadedExecutor(int repetitions = 1);

/// Solves one candidate with `replanner` (fills outcome, trajectory); returns compute ms.
double solveCandidate(planning::Replanner& replanner, PlanCandidate* candidate,
                      int repetitions = 1);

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
  /// repetitions: testing aid, every solve runs this many times (a slow planner).
  ThreadedPlanExecutor(const core::QuadrotorParams& quadrotor,
                       const planning::ReplannerOptions& options, int repetitions = 1);
  ~ThreadedPlanExecutor() override;
  void setReference(const core::PiecewisePolynomial& reference,
                    const std::vector<double>& gate_times) override;
  bool idle() const override;
  void submit(PlanCandidate candidate, double now) override;
  std::optional<SolvedCandidate> poll(double now) override;

 private:
  void work();
  planning::Replanner replanner_;
  int repetitions_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::optional<PlanCandidate> job_;
  std::optional<SolvedCandidate> done_;
  bool busy_ = false, stop_ = false;
  std::thread worker_;
};

}  // namespace racer::runtime
