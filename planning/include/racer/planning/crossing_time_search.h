#pragma once
// Crossing-time search for moving gates. With a gate g_n(t) that moves, the racing cost is
// non-smooth and multimodal in the crossing times t_n (a triangle wave has kinks, a sinusoid or
// circle several phases that are "close"), and L-BFGS from one guess settles in slow minima.
// Before the continuous solve, a dynamic programme over candidate crossing times per gate picks
// the times (and so the gate positions g_n(t_n)) under a point-mass surrogate:
//   J = (t_N - t_0) + sum_n D_n [ w_s |a_n|^2 / F^2 + w_l max(0, |a_n + g e_z| / F - 1)^2 ]
// where a_n = 2 (u_{n+1} - u_n) / (T_n + T_{n+1}) is the second difference of the positions at
// the crossing times (u_n the chord velocity of segment n, T_n its duration; a_0 uses the start
// velocity), D_n = (T_n + T_{n+1}) / 2 the time it acts over and F a fraction of the thrust
// acceleration. a_n depends on three consecutive times, so the DP state is the pair
// (t_{n-1}, t_n): O(N K^3) for K candidates per gate. Candidates of gate n span a window that
// starts at a reachability bound from the candidates of gate n-1 (at most the thrust
// acceleration along the chord) and is extended when the best state lies at its end.
// Candidates never precede a gate's earliest_crossing.
// The search reads only the predicted motions (GateTarget::center), never the truth.
// Its result seeds the optimiser: times, positions, velocities and accelerations at the gates
// and quintic Hermite waypoints in between.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "racer/core/quadrotor.h"

namespace racer::planning {

struct RacingProblem;
struct RacingOptions;
struct RacingSolution;
struct RacingResult;
class RacingOptimizer;

/// Settings (config/planner.yaml keys in brackets). Times in s, distances in m.
struct CrossingTimeSearchOptions {
  /// Search before the continuous solve when some target moves [crossing_time_search].
  bool enabled = true;
  /// K: candidate crossing times per gate and window [crossing_candidates].
  int candidates_per_gate = 24;
  /// s: length of each gate's candidate window after its reachability bound
  /// [crossing_window]. Extended (up to max_window_extensions times) when the best crossing
  /// lies in its last candidate.
  double window = 1.5;
  int max_window_extensions = 4;
  /// Solves from this many distinct searched seeds (no warm start), best kept
  /// [crossing_seeds]; local replans use the best seed only.
  int seeds = 1;
  /// s: two seeds must differ by more than this at some gate.
  double seed_separation = 0.15;
  /// Surrogate thrust acceleration F = g + this * (thrust_max / mass - g): 0 hover only, 1 full
  /// thrust (the chord model sees only the average acceleration between gates, the peak is
  /// higher). The optimiser hooks lower it
  /// (x 0.8 per step) until the seed's penalties do not outweigh its energy and time.
  double acceleration_fraction = 0.6;
  double smoothness_weight = 0.02;  ///< w_s, s per s of full-thrust acceleration
  double limit_weight = 100.0;      ///< w_l, s per s at (relative excess)^2 over F
  /// m: targets that move less than this over their windows count as static; with only static
  /// targets the search is skipped (the plain initial guess is used, results unchanged).
  double min_motion = 0.05;
  /// s of surrogate cost: a local replan leaves its warm start only for a seed this much
  /// better (avoids flipping between equally good crossing phases from one replan to the next).
  double replan_hysteresis = 0.05;

  bool isValid(std::string* why) const;
};

enum class CrossingSearchStatus { kSearched, kStaticTargets, kInvalidInput };
const char* toString(CrossingSearchStatus status);

struct CrossingTimeSummary {
  CrossingSearchStatus status = CrossingSearchStatus::kInvalidInput;
  std::string message;
  int candidates = 0;    ///< candidate times over all gates
  long evaluations = 0;  ///< surrogate node evaluations
  int window_extensions = 0;
  double compute_ms = 0.0;
  double best_cost = 0.0;       ///< surrogate J of the best plan, s
  double reference_cost = 0.0;  ///< surrogate J of the reference times (if given), s
};

/// One searched schedule: crossing times and the surrogate's state at each gate.
struct CrossingTimePlan {
  std::vector<double> times;                   ///< absolute t_n, N increasing
  std::vector<Eigen::Vector3d> positions;      ///< g_n(t_n)
  std::vector<Eigen::Vector3d> velocities;     ///< finite-difference estimate at t_n
  std::vector<Eigen::Vector3d> accelerations;  ///< a_n (the last repeats a_{N-1})
  double cost = 0.0;                           ///< surrogate J, s
};

struct CrossingTimeResult {
  CrossingTimeSummary summary;
  std::vector<CrossingTimePlan> plans;  ///< best first, up to options.seeds (empty if skipped)
};

/// The search over `problem`'s gates with `options.crossing_search` (speed_max and
/// min_segment_time of `options` also bound the surrogate). `reference_times` (absolute, N),
/// when given, are added to the candidates and their surrogate cost reported.
CrossingTimeResult searchCrossingTimes(const RacingProblem& problem,
                                       const core::QuadrotorParams& quadrotor,
                                       const RacingOptions& options,
                                       const std::vector<double>* reference_times = nullptr);

/// Surrogate J of one schedule (absolute times, N); fills `plan` when given. +inf when the
/// times do not increase by at least min_segment_time or a time is before its gate's
/// earliest_crossing (the search's candidates never are).
double crossingTimeCost(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                        const RacingOptions& options, const std::vector<double>& times,
                        CrossingTimePlan* plan = nullptr);

/// Initial decision values from a schedule: durations, end velocities and accelerations at the
/// gates, waypoints on the quintic Hermite curves between them, gate points at g_n(t_n).
RacingSolution seedFromCrossingTimes(const RacingProblem& problem, const CrossingTimePlan& plan,
                                     int pieces_per_segment);

/// Global plans (no warm start): searches and solves from each seed with `optimizer`, keeping
/// the best usable result (else the lowest cost). Returns false (and leaves `result`) when the
/// search is off or was skipped (static targets), so the caller solves as before.
bool solveFromCrossingTimeSearch(const RacingOptimizer& optimizer, const RacingProblem& problem,
                                 RacingResult* result);

/// Local replans: `base` (a warm start) is replaced by the best searched seed when that is
/// better by options.crossing_search.replan_hysteresis in the surrogate. True when replaced.
/// `fraction_hint` (in/out, 0 = none): the acceleration fraction whose seed passed last time;
/// the descent starts one step above it.
bool retimeWithCrossingTimeSearch(const RacingProblem& problem,
                                  const core::QuadrotorParams& quadrotor,
                                  const RacingOptions& options, RacingSolution* base,
                                  CrossingTimeSummary* summary = nullptr,
                                  double* fraction_hint = nullptr);

}  // namespace racer::planning
