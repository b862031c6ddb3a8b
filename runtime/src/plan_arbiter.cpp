#include "racer/runtime/plan_arbiter.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "racer/core/status.h"
#include "racer/runtime/gate_progress.h"

namespace racer::runtime {
namespace {
std::string fmt(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}
}  // namespace

const char* toString(Verdict verdict) {
  switch (verdict) {
    case Verdict::kFly:
      return "fly";
    case Verdict::kRejected:
      return "rejected";
    case Verdict::kKeptSlower:
      return "kept (new plan slower)";
    case Verdict::kKeptDetour:
      return "kept (new plan a detour)";
    case Verdict::kRescue:
      return "rescue";
  }
  return "?";
}

bool PlanArbiterOptions::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!non_negative(freeze_before_gate)) return core::fail(why, "freeze_before_gate: must be >= 0");
  if (!non_negative(keep_better_plan)) return core::fail(why, "keep_better_plan: must be >= 0");
  if (!non_negative(max_detour_ratio)) return core::fail(why, "max_detour_ratio: must be >= 0");
  if (!positive(detour_min_speed)) return core::fail(why, "detour_min_speed: must be > 0");
  if (!non_negative(keep_clearance)) return core::fail(why, "keep_clearance: must be >= 0");
  if (!positive(keep_gate_error)) return core::fail(why, "keep_gate_error: must be > 0");
  if (!non_negative(keep_early_crossing))
    return core::fail(why, "keep_early_crossing: must be >= 0");
  if (!non_negative(frame_clearance)) return core::fail(why, "frame_clearance: must be >= 0");
  if (!non_negative(frame_check_horizon))
    return core::fail(why, "frame_check_horizon: must be >= 0");
  if (std::isnan(min_height) || min_height == std::numeric_limits<double>::infinity())
    return core::fail(why, "min_height: must be finite or -inf (off)");
  if (!non_negative(frame_check_after)) return core::fail(why, "frame_check_after: must be >= 0");
  return true;
}

double crossingOutsideOpening(const core::PiecewisePolynomial& trajectory, const core::Gate& gate,
                              double t0, double t1, double crossing_zone) {
  constexpr double kStep = 0.01;  // s; at 20 m/s a 0.2 m step, well inside a gate's extent
  const double nan = std::numeric_limits<double>::quiet_NaN();
  t0 = std::max(t0, trajectory.startTime());
  t1 = std::min(t1, trajectory.endTime());
  if (!(t1 > t0) || !gate.motion) return nan;
  core::Track one_gate;
  one_gate.gates = {gate};
  one_gate.sequence = {0};
  GateProgress progress(one_gate, crossing_zone);
  const int steps = static_cast<int>(std::ceil((t1 - t0) / kStep));
  for (int k = 0; k <= steps; ++k) {
    const double t = std::min(t0 + k * kStep, t1);
    const std::optional<GateCrossingEvent> event =
        progress.update(t, trajectory.position(t), gate.motion->position(t));
    if (event) return insideOpening(gate, event->offset) ? nan : event->t;
  }
  return nan;
}

namespace {

/// Smallest value(t, position(t)) over [t0, t1] of `trajectory` (clamped to its span), sampled
/// every 0.01 s (at 9 m/s 9 cm, so a distance minimum is off by < 5 cm); +inf when the window
/// is empty. *at (optional) gets its time.
template <typename Value>
double sampledMinimum(const core::PiecewisePolynomial& trajectory, double t0, double t1,
                      const Value& value, double* at) {
  constexpr double kStep = 0.01;  // s
  t0 = std::max(t0, trajectory.startTime());
  t1 = std::min(t1, trajectory.endTime());
  double best = std::numeric_limits<double>::infinity();
  if (!(t1 >= t0)) return best;
  const int steps = static_cast<int>(std::ceil((t1 - t0) / kStep));
  for (int k = 0; k <= steps; ++k) {
    const double t = std::min(t0 + k * kStep, t1);
    const double v = value(t, trajectory.position(t));
    if (v < best) {
      best = v;
      if (at) *at = t;
    }
  }
  return best;
}

}  // namespace

double minFrameDistance(const core::PiecewisePolynomial& trajectory, const core::Gate& gate,
                        double t0, double t1, double* at) {
  return sampledMinimum(
      trajectory, t0, t1,
      [&gate](double t, const Eigen::Vector3d& p) { return gate.frameDistance(t, p); }, at);
}

namespace {

/// The gate of `map` whose frame `trajectory` comes closest to over [t0, t1], and that
/// distance (+inf, gate -1 for none).
double nearestFrame(const core::PiecewisePolynomial& trajectory, const core::Track& map, double t0,
                    double t1, int* gate, double* at) {
  double best = std::numeric_limits<double>::infinity();
  *gate = -1;
  for (std::size_t g = 0; g < map.gates.size(); ++g) {
    if (!map.gates[g].motion) continue;
    double when = 0.0;
    const double d = minFrameDistance(trajectory, map.gates[g], t0, t1, &when);
    if (d < best) best = d, *gate = static_cast<int>(g), *at = when;
  }
  return best;
}

}  // namespace

double lowestHeight(const core::PiecewisePolynomial& trajectory, double t0, double* at) {
  return sampledMinimum(
      trajectory, t0, trajectory.endTime(), [](double, const Eigen::Vector3d& p) { return p.z(); },
      at);
}

PlanArbiter::PlanArbiter(int num_sequence, const PlanArbiterOptions& options, double crossing_zone)
    : num_sequence_(num_sequence),
      options_(options),
      crossing_zone_(crossing_zone),
      planned_time_(num_sequence + 1, std::numeric_limits<double>::quiet_NaN()) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("arbiter options: " + why);
  if (num_sequence < 0) throw std::invalid_argument("arbiter: num_sequence must be >= 0");
  if (!(std::isfinite(crossing_zone) && crossing_zone > 0.0))
    throw std::invalid_argument("arbiter: crossing_zone must be > 0");
}

double PlanArbiter::plannedTime(int sequence_index) const {
  if (sequence_index < 0 || sequence_index > num_sequence_)
    return std::numeric_limits<double>::quiet_NaN();
  return planned_time_[sequence_index];
}

bool PlanArbiter::frozen(double t, bool plan_in_flight, int next_gate) const {
  const double t_next = plannedTime(std::min(next_gate, num_sequence_));
  return plan_in_flight && std::isfinite(t_next) && t_next > t &&
         t_next - t < options_.freeze_before_gate;
}

bool PlanArbiter::plannedGateMoved(
    const std::function<Eigen::Vector3d(int sequence_index, double t)>& predict, int next_gate,
    double shift) const {
  for (const PlannedGate& g : planned_gates_) {
    if (g.sequence_index < next_gate) continue;
    if ((predict(g.sequence_index, g.time) - g.position).norm() > shift) return true;
  }
  return false;
}

bool PlanArbiter::stillGood(const PlanCandidate& c, const core::PiecewisePolynomial& active) const {
  const double ts = c.input.time;
  const double end = active.endTime();
  // A plan in flight whose crossing of the next gate (or arrival at the finish) is already
  // past, though the gate is not crossed, has nothing left to keep: on moving_gate.yaml every
  // replan after B was "slower" than the expired plan, and the drone flew on into the ground.
  const int next = c.input.next_sequence_index;
  if (next >= 0 && next <= num_sequence_ && planned_time_[next] < ts) return false;
  constexpr int kChecks = 60;  // samples of the plan in flight against the predicted obstacles
  // A plan in flight from below min_height (a take-off) only may not go lower than it is now.
  const double lowest_allowed = std::min(options_.min_height, active.position(ts).z());
  for (int k = 0; k <= kChecks; ++k) {
    const double tau = ts + (end - ts) * k / kChecks;
    const Eigen::Vector3d p = active.position(tau);
    if (p.z() < lowest_allowed) return false;
    for (const core::Obstacle& ob : c.estimate.obstacles)
      if (ob.ellipsoidValue(tau, p, options_.keep_clearance) < 1.0) return false;
  }
  if (options_.frame_clearance > 0.0 && options_.frame_check_horizon > 0.0) {
    int gate = -1;
    double at = 0.0;
    if (nearestFrame(active, c.estimate, ts, ts + options_.frame_check_horizon, &gate, &at) <
        options_.frame_clearance)
      return false;
  }
  const int next_gate = c.input.next_sequence_index;
  for (const PlannedGate& g : planned_gates_) {
    // Crossing a gate before its motion can be known (GateTarget::earliest_crossing).
    const int j = g.sequence_index - next_gate;
    if (j >= 0 && j < static_cast<int>(c.input.gates.size()) &&
        g.time < c.input.gates[j].earliest_crossing - options_.keep_early_crossing)
      return false;
    if (g.sequence_index != next_gate) continue;
    const core::Gate& gate = c.estimate.gates[c.estimate.sequence[g.sequence_index]];
    if ((gate.motion->position(g.time) - active.position(g.time)).norm() > options_.keep_gate_error)
      return false;
    if (std::isfinite(crossingOutsideOpening(active, gate, ts, g.time, crossing_zone_)))
      return false;
    if (options_.frame_clearance > 0.0 &&
        minFrameDistance(active, gate, ts, g.time + options_.frame_check_after) <
            options_.frame_clearance)
      return false;
  }
  return true;
}

Decision PlanArbiter::decide(const PlanCandidate& c, const core::PiecewisePolynomial* active) {
  const planning::ReplanOutcome& outcome = c.outcome;
  // A rescue replaces only a plan in flight that is in trouble: flying every rescued plan took
  // the drone into moving obstacles while it waited (RacingOptions::penalty_escalations).
  const bool rescue =
      !outcome.accepted && outcome.rescue && c.trajectory && !(active && stillGood(c, *active));
  if (!(outcome.accepted || rescue) || !c.trajectory)
    return {Verdict::kRejected,
            outcome.reason.empty() ? outcome.best.summary.message : outcome.reason};
  const planning::RacingSummary& summary = outcome.flyable()->summary;
  // A start below min_height (a take-off) only may not go lower than the start.
  double lowest_at = 0.0;
  const double lowest = lowestHeight(*c.trajectory, c.input.time, &lowest_at);
  if (lowest < std::min(options_.min_height, c.input.state(2, 0)))
    return {Verdict::kRejected, "goes down to z = " + fmt(lowest) + " m at t=" + fmt(lowest_at) +
                                    " s (min_height " + fmt(options_.min_height) + " m)"};
  const int next_gate = c.input.next_sequence_index;
  const std::vector<double>& new_times = summary.gate_times;
  double window_start = c.input.time;
  for (std::size_t j = 0; j < new_times.size() && j < c.input.gates.size(); ++j) {
    const int seq = next_gate + static_cast<int>(j);
    if (seq >= num_sequence_ || seq >= static_cast<int>(c.estimate.sequence.size())) break;
    const core::Gate& gate = c.estimate.sequenceGate(seq);
    const double t_miss =
        crossingOutsideOpening(*c.trajectory, gate, window_start, new_times[j], crossing_zone_);
    if (std::isfinite(t_miss))
      return {Verdict::kRejected,
              "crosses the plane of gate " + gate.id + " outside its opening at t=" + fmt(t_miss) +
                  " s, before its planned crossing at " + fmt(new_times[j]) + " s"};
    window_start = new_times[j];
  }
  // Only the next gate: farther ones are replanned many times before they are reached, and
  // rejecting a candidate for them left stale plans in force (default track seed 1073).
  if (options_.frame_clearance > 0.0 && !new_times.empty() && next_gate < num_sequence_ &&
      next_gate < static_cast<int>(c.estimate.sequence.size())) {
    const core::Gate& gate = c.estimate.sequenceGate(next_gate);
    double at = 0.0;
    const double d = minFrameDistance(*c.trajectory, gate, c.input.time,
                                      new_times[0] + options_.frame_check_after, &at);
    if (d < options_.frame_clearance)
      return {Verdict::kRejected, "passes " + fmt(d) + " m from the frame of gate " + gate.id +
                                      " at t=" + fmt(at) + " s (frame_clearance " +
                                      fmt(options_.frame_clearance) + " m)"};
  }
  if (options_.frame_clearance > 0.0 && options_.frame_check_horizon > 0.0) {
    int gate = -1;
    double at = 0.0;
    const double d = nearestFrame(*c.trajectory, c.estimate, c.input.time,
                                  c.input.time + options_.frame_check_horizon, &gate, &at);
    if (d < options_.frame_clearance)
      return {Verdict::kRejected, "passes " + fmt(d) + " m from the frame of gate " +
                                      c.estimate.gates[gate].id + " at t=" + fmt(at) +
                                      " s (frame_clearance " + fmt(options_.frame_clearance) +
                                      " m)"};
  }
  const bool in_flight_still_good = !rescue && active && stillGood(c, *active);
  // Periodic replans arriving later than the plan in flight at the farthest gate both cover are
  // not flown (the optimiser can fall into a slower local minimum); triggered ones always are.
  if (!c.triggered && in_flight_still_good && options_.keep_better_plan > 0.0) {
    for (int j = static_cast<int>(std::min(new_times.size(), c.input.gates.size())) - 1; j >= 0;
         --j) {
      const int seq = next_gate + j;
      if (seq > num_sequence_ || !std::isfinite(planned_time_[seq])) continue;
      if (new_times[j] > planned_time_[seq] + options_.keep_better_plan)
        return {Verdict::kKeptSlower, "new plan slower: " + fmt(new_times[j]) + " > " +
                                          fmt(planned_time_[seq]) + " s at sequence " +
                                          std::to_string(seq)};
      break;
    }
  }
  // A plan much later at the next gate than flying straight is a detour (a loop found around a
  // moving target); kept out only when the plan in flight gets there sooner.
  const double in_flight_next = next_gate <= num_sequence_
                                    ? planned_time_[next_gate]
                                    : std::numeric_limits<double>::quiet_NaN();
  if (in_flight_still_good && options_.max_detour_ratio > 0.0 && !new_times.empty() &&
      std::isfinite(in_flight_next) && in_flight_next <= new_times[0]) {
    const Eigen::Vector3d p0 = c.input.state.col(0);
    const double distance = (c.input.gates[0].center->position(new_times[0]) - p0).norm();
    const double speed = std::max(c.input.state.col(1).norm(), options_.detour_min_speed);
    const double straight = distance / speed;
    const double to_gate = new_times[0] - c.input.time;
    if (to_gate > std::max(options_.max_detour_ratio * straight, straight + 1.0))
      return {Verdict::kKeptDetour,
              "detour: " + fmt(to_gate) + " s to the next gate, straight " + fmt(straight) + " s"};
  }
  planned_gates_.clear();
  for (std::size_t j = 0; j < new_times.size() && j < c.input.gates.size(); ++j) {
    const int seq = next_gate + static_cast<int>(j);
    if (seq <= num_sequence_) planned_time_[seq] = new_times[j];
    if (seq < num_sequence_)
      planned_gates_.push_back(
          {seq, new_times[j], c.input.gates[j].center->position(new_times[j])});
  }
  if (rescue) return {Verdict::kRescue, outcome.rescue->summary.message};
  return {Verdict::kFly, ""};
}

}  // namespace racer::runtime
