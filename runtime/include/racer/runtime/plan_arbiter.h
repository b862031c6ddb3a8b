#pragma once
// Which plan flies. The replanner returns a usable candidate or not; the arbiter decides
// whether an accepted candidate replaces the plan in flight, and keeps the record of what the
// flown plan assumed (its crossing time and the predicted gate position per sequence gate) that
// the replan triggers and the freeze rule need.
//
// Rules (each measured on the default track; see the architecture document):
//  - freeze: no replan when the plan in flight reaches the next gate sooner than
//    freeze_before_gate (the last segment would be too short to move);
//  - keep a better plan: a periodic (untriggered) candidate that reaches the farthest gate it
//    shares with the plan in flight more than keep_better_plan later is not flown;
//  - no detours: a candidate that reaches the next gate later than
//    max(max_detour_ratio x, 1 s +) the straight-line time at max(speed, detour_min_speed),
//    and later than the plan in flight, is not flown;
//  - the two keep rules hold only while the plan in flight is still good on the current
//    estimates: keep_clearance outside every predicted obstacle until it ends, within
//    keep_gate_error of the next gate's prediction at its planned crossing, and not crossing
//    the next gate's plane outside its opening before then, and not crossing any gate of the
//    candidate's horizon more than keep_early_crossing before its earliest_crossing
//    (planning::GateTarget);
//  - frame clearance: a candidate passing closer than frame_clearance to the frame of the
//    next gate is rejected; a plan in flight doing so is no longer kept;
//  - rescue: a rejected candidate's rescue (a usable plan from penalty continuation) flies,
//    after the checks below, only when there is no plan in flight or it is no longer still good;
//  - no early misses: a candidate that crosses the plane of one of its gates outside the
//    opening before its planned crossing (within the passage zone of GateProgress, so the
//    drone would be scored as missing the gate there) is rejected. With moving gates the
//    optimiser can pass under or beside a gate and plan to come back to it later.

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "racer/core/piecewise_polynomial.h"
#include "racer/core/track.h"
#include "racer/planning/replanner.h"

namespace racer::runtime {

struct PlanArbiterOptions {
  double freeze_before_gate = 0.15;  ///< s
  double keep_better_plan = 0.05;    ///< s; 0 disables the rule
  double max_detour_ratio = 2.0;     ///< 0 disables the rule
  double detour_min_speed = 2.0;     ///< m/s
  double keep_clearance = 0.15;      ///< m
  double keep_gate_error = 0.25;     ///< m
  /// s: nor crossing a gate more than this before its earliest_crossing.
  double keep_early_crossing = 0.1;
  /// m: a candidate that passes closer than this to the (predicted) frame of the next gate
  /// before it has left it (frame_check_after past its planned crossing) is rejected, and a
  /// plan in flight that does so is no longer kept by the keep rules. The simulator's collision
  /// sphere is 0.15 m (the arm length); 0.1 m more for tracking error. The default track's
  /// narrowest opening (GAP, 0.7 m wide) leaves 0.35 m at its centre. 0 disables the rule.
  double frame_clearance = 0.25;
  /// s after the planned crossing of a gate during which the frame is still checked (the
  /// drone is still beside it).
  double frame_check_after = 0.3;
  /// s: every gate of the map (not only the next) is checked for frame_clearance over this
  /// first part of a candidate or of the plan in flight (flown before the next replans): a plan
  /// that turned back through a passed gate hit its frame (fault soak seed 67). Farther ahead
  /// only the next gate is checked: rejecting for gates seconds away left stale plans in force.
  /// 0 disables.
  double frame_check_horizon = 1.0;
  /// m: world z (the ground is z = 0) that no candidate, and no plan kept in flight, may go
  /// below: the simulator's collision sphere (0.15 m). The planner's floor gives way to the
  /// lowest gate target (planning::RacingOptimizer), so a gate estimate underground would
  /// otherwise be flown into. -inf disables the rule.
  double min_height = 0.15;
  bool isValid(std::string* why) const;
};

/// A replan as the arbiter sees it.
struct PlanCandidate {
  bool triggered = false;  ///< by a crossed gate or a moved estimate (not periodic)
  planning::ReplanInput input;
  planning::ReplanOutcome outcome;
  /// When outcome.accepted, else outcome.rescue's trajectory when there is one.
  std::shared_ptr<const core::PiecewisePolynomial> trajectory;
  core::Track estimate;  ///< the map the candidate was planned on
};

/// kRescue: the candidate was rejected, but its rescue (planning::ReplanOutcome::rescue) flies
/// because the plan in flight is no longer still good (the keep rules' test above).
enum class Verdict { kFly, kRejected, kKeptSlower, kKeptDetour, kRescue };
const char* toString(Verdict verdict);

struct Decision {
  Verdict verdict = Verdict::kRejected;
  std::string reason;  ///< why (empty for kFly; kRescue: the rescue's solver message)
};

/// What the flown plan assumed about a gate of the sequence.
struct PlannedGate {
  int sequence_index = 0;
  double time = 0.0;                                   ///< s, planned crossing
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< prediction at that time
};

/// First time in [t0, t1] at which `trajectory` passes the plane of `gate` (as GateProgress
/// counts a passage: - to + side, within crossing_zone extents of the centre) outside its
/// opening; NaN when it does not.
double crossingOutsideOpening(const core::PiecewisePolynomial& trajectory, const core::Gate& gate,
                              double t0, double t1, double crossing_zone);

/// Smallest distance of `trajectory` over [t0, t1] (sampled every 0.01 s) to the frame of
/// `gate` moving with its motion (core::Gate::frameDistance); +inf when the window is empty.
/// *at (optional) gets the time of that distance.
double minFrameDistance(const core::PiecewisePolynomial& trajectory, const core::Gate& gate,
                        double t0, double t1, double* at = nullptr);

/// Lowest world z of `trajectory` from t0 to its end (sampled every 0.01 s); +inf when empty.
/// *at (optional) gets its time.
double lowestHeight(const core::PiecewisePolynomial& trajectory, double t0, double* at = nullptr);

class PlanArbiter {
 public:
  /// num_sequence: gates in the sequence (the finish, if any, is target num_sequence);
  /// crossing_zone: gate extents within which a plane crossing counts as a passage (as
  /// GateProgress). Throws std::invalid_argument on invalid options.
  PlanArbiter(int num_sequence, const PlanArbiterOptions& options, double crossing_zone = 3.0);

  /// True when no replan should start at t (see freeze above).
  bool frozen(double t, bool plan_in_flight, int next_gate) const;
  /// Decides on a candidate against the plan in flight (may be null). kFly and kRescue
  /// update the record.
  Decision decide(const PlanCandidate& candidate, const core::PiecewisePolynomial* in_flight);
  /// True when some planned gate at or after next_gate is now predicted more than `shift` (m)
  /// from where the flown plan expected it at its planned time.
  bool plannedGateMoved(const std::function<Eigen::Vector3d(int sequence_index, double t)>& predict,
                        int next_gate, double shift) const;
  /// Planned crossing time of a sequence target (NaN when none was planned).
  double plannedTime(int sequence_index) const;
  const std::vector<PlannedGate>& plannedGates() const { return planned_gates_; }
  const PlanArbiterOptions& options() const { return options_; }

 private:
  bool stillGood(const PlanCandidate& c, const core::PiecewisePolynomial& in_flight) const;

  int num_sequence_;
  PlanArbiterOptions options_;
  double crossing_zone_;
  std::vector<double> planned_time_;  // per sequence target (+ finish)
  std::vector<PlannedGate> planned_gates_;
};

}  // namespace racer::runtime
