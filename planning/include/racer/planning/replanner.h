#pragma once
// Local replanning (paper §IV-E and §V-B): from the current state and time through the next N
// gates, warm-started from the previous plan or the global reference, optionally over several
// topologies around dynamic obstacles optimised in parallel. A result is only accepted when it
// is usable (solved, finite, within limits, gates met); otherwise the previous trajectory stays
// and the outcome says why.

#include <optional>
#include <string>
#include <vector>

#include "racer/core/piecewise_polynomial.h"
#include "racer/core/worker_pool.h"
#include "racer/planning/racing_optimizer.h"

namespace racer::planning {

struct ReplannerOptions {
  int horizon = 2;         ///< N gates ahead (paper: 2)
  RacingOptions racing;    ///< local optimiser settings (paper: M = 4)
  bool topologies = true;  ///< also try paths around each obstacle between gates
  /// Candidate initial paths pass an obstacle at its semi-axis + margin + this offset, m.
  double topology_offset = 0.5;
  /// A path around an obstacle replaces a usable direct path only when it is faster by more
  /// than this fraction of the direct time. 0 (default): the fastest usable candidate wins
  /// (0.02 made default-track seed 4 1.2 s slower in the closed loop).
  double topology_min_gain = 0.0;
  int threads = 2;  ///< parallel candidate optimisations, 1..kMaxPlannerThreads
  /// When no candidate is usable, the first one (direct, then the topologies in order) that
  /// failed only on the thrust or body-rate limits or the floor is solved again with penalty
  /// continuation (RacingOptions::penalty_escalations) up to this many times. A usable result
  /// is returned as ReplanOutcome::rescue, not accepted: the caller flies it only in place of a
  /// plan in flight that is no longer safe (flying every such plan was measured worse; see
  /// RacingOptions::penalty_escalations). 0 = off; 0..10.
  int rescue_escalations = 0;
  bool isValid(std::string* why) const;
};

/// One optimised candidate (the direct path or a path around an obstacle).
struct TopologyCandidate {
  std::string name;  ///< "direct", "left", "right", "over", "under"
  bool usable = false;
  double total_time = 0.0;
  double compute_ms = 0.0;
  double length = 0.0;  ///< m, path length of the optimised candidate
  std::string message;
};

struct ReplanInput {
  BoundaryState state = BoundaryState::Zero();  ///< p, v, a at `time`
  double time = 0.0;
  std::vector<GateTarget> gates;  ///< the next gates (predictions), first = next
  std::vector<ObstaclePrediction> obstacles;
  int next_sequence_index = 0;  ///< sequence index of gates[0] (for warm starts)
};

struct ReplanOutcome {
  bool accepted = false;
  std::string reason;  ///< why it was rejected, or the winning candidate
  RacingResult best;   ///< the best candidate (accepted or not)
  /// Not accepted only: a usable plan from penalty continuation of a rejected candidate
  /// (ReplannerOptions::rescue_escalations). Never stored as the replanner's trajectory.
  std::optional<RacingResult> rescue;
  std::vector<TopologyCandidate> candidates;
  double compute_ms = 0.0;  ///< wall time of the whole replan
  /// The result that may be flown: best when accepted, else the rescue; null for neither.
  const RacingResult* flyable() const {
    if (accepted) return &best;
    return rescue ? &*rescue : nullptr;
  }
};

/// Topology initial guesses: `base` plus, for each obstacle whose predicted position lies
/// between consecutive targets, copies whose waypoints pass it left, right, over and under
/// relative to the line of flight.
std::vector<std::pair<std::string, RacingSolution>> topologyGuesses(const RacingProblem& problem,
                                                                    const RacingSolution& base,
                                                                    const RacingOptions& options,
                                                                    double offset);

/// Initial values for the segments of `problem` sampled from a reference trajectory:
/// reference_times[0] is the reference time matching the start, reference_times[n + 1] the one
/// at which the reference crosses target n (N + 1 increasing values on the reference's clock).
/// With `keep_crossing_offsets` (opening mode) the guess crosses each target where the
/// reference did, projected onto the gate plane, instead of at its centre.
RacingSolution guessFromReference(const core::PiecewisePolynomial& reference,
                                  const RacingProblem& problem,
                                  const std::vector<double>& reference_times,
                                  int pieces_per_segment, bool keep_crossing_offsets = false);

class Replanner {
 public:
  Replanner(const core::QuadrotorParams& quadrotor, const ReplannerOptions& options);

  /// Global reference used to warm-start replans; gate_times[k] is when it crosses sequence
  /// position k.
  void setReference(core::PiecewisePolynomial reference, std::vector<double> gate_times);

  ReplanOutcome replan(const ReplanInput& input);

  bool hasTrajectory() const { return !trajectory_.empty(); }
  /// The last accepted trajectory (the one to fly).
  const core::PiecewisePolynomial& trajectory() const { return trajectory_; }
  const ReplannerOptions& options() const { return options_; }

 private:
  /// The initial guess of the direct candidate (see replanner.cpp).
  RacingSolution warmStart(const RacingProblem& problem, const ReplanInput& input) const;
  /// Sets outcome->rescue (ReplannerOptions::rescue_escalations) from the rejected results.
  void rescue(const RacingProblem& problem,
              const std::vector<std::pair<std::string, RacingSolution>>& guesses,
              const std::vector<RacingResult>& results, ReplanOutcome* outcome) const;

  core::QuadrotorParams quadrotor_;
  ReplannerOptions options_;
  core::PiecewisePolynomial reference_;
  std::vector<double> reference_gate_times_;
  core::PiecewisePolynomial trajectory_;
  // Gate times of the last accepted plan and the sequence index of its first gate.
  std::vector<double> last_gate_times_;
  int last_first_index_ = -1;
  double crossing_fraction_ = 0.0;  // crossing-time search: last passing acceleration fraction
  // Candidate solvers, started by the first replan with several candidates and kept (a thread
  // per candidate and replan was ~10 thread starts per second of flight).
  core::LazyWorkerPool pool_;
};

}  // namespace racer::planning
