#include "racer/runtime/pipeline.h"

#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "racer/planning/track_problem.h"

namespace racer::runtime {
namespace {
using core::formatFixed;

constexpr int kStopCoefficients = 6;  // degree 5, as the planner's pieces

// Rest at p_world for longer than any flight: the end of both stop plans.
core::PolynomialPiece holdPiece(const Eigen::Vector3d& p_world) {
  constexpr double kHoldDuration = 1e4;  // s
  core::PolynomialPiece hold;
  hold.duration = kHoldDuration;
  hold.coeffs = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, kStopCoefficients);
  hold.coeffs.col(0) = p_world;
  return hold;
}

// A target held at or above `height` (world z): the gate or finish estimate itself when above.
class AtLeastHeight final : public core::TimeFunction {
 public:
  AtLeastHeight(core::TimeFunctionPtr base, double height)
      : base_(std::move(base)), height_(height) {}
  core::KinematicState evaluate(double t) const override {
    core::KinematicState s = base_->evaluate(t);
    if (s.position.z() < height_) {
      s.position.z() = height_;
      s.velocity.z() = s.acceleration.z() = 0.0;
    }
    return s;
  }

 private:
  core::TimeFunctionPtr base_;
  double height_;
};

// Targets lower than the plans may fly are aimed at floor_lowest instead (the prior map is off
// by up to a gate's prior_uncertainty before detection: default track seed 37 of the fault
// soak had G8 at z = 0.12 m, every replan through it was refused, and the stale plan in flight
// hit G7). Inside a ring of radius r the crossing moves less than r when the gate is really
// there.
void liftLowTargets(double floor_lowest, planning::RacingProblem* problem) {
  if (!std::isfinite(floor_lowest)) return;
  for (planning::GateTarget& gate : problem->gates)
    if (gate.center) gate.center = std::make_shared<AtLeastHeight>(gate.center, floor_lowest);
}
}  // namespace

bool PipelineOptions::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  std::string inner;
  if (!perception.isValid(&inner)) return core::fail(why, "perception." + inner);
  if (!tracking.isValid(&inner)) return core::fail(why, "tracking." + inner);
  if (!replanner.isValid(&inner)) return core::fail(why, "replanner." + inner);
  if (!global.isValid(&inner)) return core::fail(why, "global." + inner);
  if (!arbiter.isValid(&inner)) return core::fail(why, "arbiter." + inner);
  if (!positive(replan_rate)) return core::fail(why, "replan_rate: must be > 0");
  if (!positive(replan_gate_shift)) return core::fail(why, "replan_gate_shift: must be > 0");
  if (!non_negative(plan_ahead)) return core::fail(why, "plan_ahead: must be >= 0");
  if (!positive(replan_from_state_distance))
    return core::fail(why, "replan_from_state_distance: must be > 0");
  if (!positive(crossing_zone)) return core::fail(why, "crossing_zone: must be > 0");
  if (!non_negative(odometry_jump_bound))
    return core::fail(why, "odometry_jump_bound: must be >= 0");
  if (!positive(safe_stop_deceleration))
    return core::fail(why, "safe_stop_deceleration: must be > 0");
  if (!non_negative(identification_reaction))
    return core::fail(why, "identification_reaction: must be >= 0");
  if (!non_negative(identification_min_speed))
    return core::fail(why, "identification_min_speed: must be >= 0");
  if (!(max_wait_ratio > 0.0))  // +inf: never skipped
    return core::fail(why, "max_wait_ratio: must be > 0 (+inf: never skipped)");
  if (!non_negative(opening_sigmas)) return core::fail(why, "opening_sigmas: must be >= 0");
  if (threads < 1) return core::fail(why, "threads: must be >= 1");
  return true;
}

Pipeline::Pipeline(core::Track prior_map, core::QuadrotorParams quadrotor,
                   core::PinholeCamera camera, PipelineOptions options,
                   const ExecutorFactory& make_executor)
    : prior_(std::move(prior_map)),
      quadrotor_(std::move(quadrotor)),
      options_(std::move(options)),
      arbiter_(static_cast<int>(prior_.sequence.size()), options_.arbiter, options_.crossing_zone),
      progress_(prior_, options_.crossing_zone) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("pipeline options: " + why);
  if (!quadrotor_.isValid(&why)) throw std::invalid_argument("quadrotor: " + why);
  if (prior_.gates.empty() || prior_.sequence.empty())
    throw std::invalid_argument("map: needs gates and a sequence");
  perception_ = std::make_unique<PerceptionStage>(std::move(camera), prior_, options_.perception);
  if (options_.track_map)
    tracks_ = std::make_unique<estimation::GateTracks>(prior_, options_.tracking);
  planning::ReplannerOptions replanner = options_.replanner;
  replanner.threads = std::min(replanner.threads, options_.threads);
  // Topologies are paths around the map's obstacles, never around the ground.
  if (prior_.obstacles.empty()) replanner.topologies = false;
  executor_ = make_executor(quadrotor_, replanner);
}

Pipeline::~Pipeline() = default;

bool Pipeline::done() const { return progress_.sequenceDone() && !prior_.finish_position; }

core::TimeFunctionPtr Pipeline::gatePrediction(int gate) const {
  return tracks_ ? tracks_->gatePrediction(gate) : prior_.gates[gate].motion;
}

core::Track Pipeline::estimatedTrack(double t) const {
  return tracks_ ? tracks_->predictedTrack(t) : prior_;
}

void Pipeline::planGlobal(const planning::BoundaryState& start, double t0) {
  if (!options_.global_reference) return;
  const int num_sequence = static_cast<int>(prior_.sequence.size());
  // Paper §IV-E "Global Planning": one plan through every gate of the map as given (before any
  // detection; learnt obstacles would only be inflated priors here).
  planning::RacingProblem problem =
      planning::trackProblem(prior_, start, t0, 0, num_sequence + 1, true);
  liftLowTargets(options_.global.floor_lowest, &problem);
  const planning::RacingOptimizer optimizer(quadrotor_, options_.global);
  const core::Stopwatch watch;
  const planning::RacingResult global = optimizer.solve(problem);
  stats_.global_plan_ms = watch.ms();
  stats_.global_usable = global.summary.usable;
  stats_.global_lap = global.summary.total_time;
  stats_.global_reference = global.trajectory;
  if (!global.trajectory.empty() && global.trajectory.endTime() > 0.0)
    executor_->setReference(global.trajectory, global.summary.gate_times);
  say("global reference: " + std::string(planning::toString(global.summary.termination)) +
      (global.summary.usable ? ", usable" : ", NOT usable (" + global.summary.message + ")") +
      ", lap " + formatFixed(global.summary.total_time) + " s, " +
      formatFixed(stats_.global_plan_ms, 0) + " ms");
}

MeasurementBatch Pipeline::perceive(const core::DepthImageView& frame,
                                    const Eigen::Isometry3d& world_T_body) {
  MeasurementBatch batch = perception_->process(frame, world_T_body);
  stats_.detect_ms.push_back(batch.detect_ms);
  return batch;
}

std::vector<int> Pipeline::integrate(const MeasurementBatch& batch) {
  if (!tracks_) return std::vector<int>(batch.gates.size(), -1);
  ++stats_.frames;
  std::vector<int> assignment = tracks_->updateGates(batch.gates);
  tracks_->updateObstacles(batch.obstacles);
  const auto predict = [this](int sequence_index, double t) {
    return Eigen::Vector3d(gatePrediction(prior_.sequence[sequence_index])->position(t));
  };
  if (arbiter_.plannedGateMoved(predict, progress_.next(), options_.replan_gate_shift))
    replan_triggered_ = true;
  return assignment;
}

planning::BoundaryState Pipeline::planState(double tau) const {
  // Past the plan's end: constant velocity from its end state.
  planning::BoundaryState x = planning::BoundaryState::Zero();
  const double end = active_->endTime();
  if (tau <= end) {
    x << active_->position(tau), active_->velocity(tau), active_->acceleration(tau);
  } else {
    x.col(1) = active_->velocity(end);
    x.col(0) = active_->position(end) + x.col(1) * (tau - end);
  }
  return x;
}

std::shared_ptr<const core::PiecewisePolynomial> brakeToHover(const Eigen::Vector3d& p0,
                                                              const Eigen::Vector3d& v0, double t0,
                                                              double deceleration) {
  std::vector<core::PolynomialPiece> pieces;
  const double speed = v0.norm();
  Eigen::Vector3d p_rest = p0;
  if (speed > 0.0) {
    const double duration = speed / deceleration;
    core::PolynomialPiece brake;
    brake.duration = duration;
    brake.coeffs = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, kStopCoefficients);
    brake.coeffs.col(0) = p0;
    brake.coeffs.col(1) = v0;
    brake.coeffs.col(2) = -0.5 * deceleration * v0 / speed;
    pieces.push_back(brake);
    p_rest = p0 + 0.5 * duration * v0;
  }
  pieces.push_back(holdPiece(p_rest));
  return std::make_shared<const core::PiecewisePolynomial>(t0, std::move(pieces));
}

std::shared_ptr<const core::PiecewisePolynomial> brakeAlongPlan(
    const core::PiecewisePolynomial& plan, const Eigen::Vector3d& shift, double t0,
    double brake_time) {
  const double T = brake_time;
  const double u_end = t0 + 0.5 * T;
  // Warp time s (since t0) of plan time u, s in [0, T].
  const auto warp_inverse = [&](double u) {
    const double r = std::max(0.0, 1.0 - 2.0 * (u - t0) / T);
    return T * (1.0 - std::sqrt(r));
  };
  std::vector<core::PolynomialPiece> pieces;
  double piece_start = plan.startTime();
  for (int k = 0; k < plan.numPieces(); ++k) {
    const core::PolynomialPiece& source = plan.piece(k);
    const bool last = k + 1 == plan.numPieces();
    const double a = piece_start, b = last ? std::max(u_end, a) : a + source.duration;
    piece_start += source.duration;
    const double ua = std::max(a, t0), ub = std::min(b, u_end);
    if (!(ub > ua)) continue;
    const double sa = warp_inverse(ua), sb = last ? T : warp_inverse(ub);
    if (!(sb > sa)) continue;
    // u - a = alpha + beta tau + gamma tau^2 over the new piece (tau = s - sa).
    const double alpha = (t0 - a) + sa - sa * sa / (2.0 * T);
    const double beta = 1.0 - sa / T, gamma = -1.0 / (2.0 * T);
    const int degree = static_cast<int>(source.coeffs.cols()) - 1;
    Eigen::Matrix<double, 3, Eigen::Dynamic> coeffs =
        Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, 2 * degree + 1);
    Eigen::VectorXd power = Eigen::VectorXd::Zero(2 * degree + 1);  // (alpha + ...)^i
    power(0) = 1.0;
    for (int i = 0; i <= degree; ++i) {
      coeffs += source.coeffs.col(i) * power.transpose();
      Eigen::VectorXd next = Eigen::VectorXd::Zero(power.size());
      for (int j = 0; j + 2 < power.size(); ++j) {
        next(j) += alpha * power(j);
        next(j + 1) += beta * power(j);
        next(j + 2) += gamma * power(j);
      }
      power = next;
    }
    coeffs.col(0) += shift;
    pieces.push_back({sb - sa, coeffs});
  }
  pieces.push_back(holdPiece(plan.position(u_end) + shift));
  return std::make_shared<const core::PiecewisePolynomial>(t0, std::move(pieces));
}

bool Pipeline::checkOdometryJump(double t, const core::QuadrotorState& estimate) {
  const bool had = have_last_estimate_;
  const double gap = t - last_estimate_t_;
  const Eigen::Vector3d predicted = last_p_ + last_v_ * gap;
  have_last_estimate_ = true;
  last_estimate_t_ = t;
  last_p_ = estimate.p_world;
  last_v_ = estimate.v_world;
  // Across a gap in the estimates (a stalled recording) the propagation says nothing.
  constexpr double kMaxGap = 0.2;  // s
  if (!had || options_.odometry_jump_bound <= 0.0 || gap > kMaxGap) return false;
  const double jump = (estimate.p_world - predicted).norm();
  if (!(jump > options_.odometry_jump_bound)) return false;
  safe_stop_ = "safe stop (odometry jump) at t=" + formatFixed(t) + ": the estimate jumped " +
               formatFixed(jump, 2) + " m (bound " + formatFixed(options_.odometry_jump_bound, 2) +
               " m); braking to a hover along the planned path";
  // The world did not move, the odometry frame did: the planned path moved by the jump is still
  // the physical path through the next gates, so the drone stops along it.
  const Eigen::Vector3d shift = estimate.p_world - predicted;
  if (active_ && t >= active_->startTime()) {
    const double speed = active_->velocity(t).norm();
    active_ =
        speed > 0.0
            ? brakeAlongPlan(*active_, shift, t, speed / options_.safe_stop_deceleration)
            : brakeToHover(estimate.p_world, estimate.v_world, t, options_.safe_stop_deceleration);
  } else {
    active_ = brakeToHover(estimate.p_world, estimate.v_world, t, options_.safe_stop_deceleration);
  }
  say(safe_stop_);
  return true;
}

bool Pipeline::update(double t, const core::QuadrotorState& estimate) {
  if (!safe_stop_.empty()) return false;
  if (checkOdometryJump(t, estimate)) return true;
  // Gate progress on the pipeline's own estimates: odometry against the tracked gate.
  if (!progress_.sequenceDone()) {
    const int gate = prior_.sequence[progress_.next()];
    const Eigen::Vector3d c = gatePrediction(gate)->position(t);
    if (const auto crossing = progress_.update(t, estimate.p_world, c)) {
      stats_.crossings.push_back(*crossing);
      replan_triggered_ = true;
      if (verbose_)
        say("t=" + formatFixed(crossing->t, 3) + " estimated passage of sequence " +
            std::to_string(crossing->sequence_index) + ", " +
            formatFixed(crossing->offset.norm(), 3) + " m from the tracked centre");
    }
  }
  bool changed = collect(t);
  if (done()) return changed;
  if ((replan_triggered_ || t >= next_replan_ - 1e-12) && executor_->idle()) {
    const bool triggered = replan_triggered_;
    replan_triggered_ = false;
    next_replan_ = t + 1.0 / options_.replan_rate;
    if (!arbiter_.frozen(t, active_ != nullptr, progress_.next()))
      submitReplan(t, estimate, triggered);
    if (!active_) changed |= collect(t);
  }
  return changed;
}

void Pipeline::submitReplan(double t, const core::QuadrotorState& estimate, bool triggered) {
  const double ts = t + options_.plan_ahead;
  planning::BoundaryState x0;
  if (active_ &&
      (planState(t).col(0) - estimate.p_world).norm() < options_.replan_from_state_distance) {
    x0 = planState(ts);  // continue the plan in flight (continuous MPC reference)
  } else {
    x0.col(0) = estimate.p_world + estimate.v_world * (ts - t);
    x0.col(1) = estimate.v_world;
    x0.col(2) = active_ ? Eigen::Vector3d(planState(ts).col(2)) : Eigen::Vector3d::Zero();
  }
  PlanCandidate candidate;
  candidate.triggered = triggered;
  candidate.estimate = estimatedTrack(t);
  planning::RacingProblem problem = planning::trackProblem(
      candidate.estimate, x0, ts, progress_.next(), options_.replanner.horizon, true);
  if (problem.gates.empty()) return;
  liftLowTargets(options_.replanner.racing.floor_lowest, &problem);
  setEarliestCrossings(t, &problem);
  setOpeningMargins(t, &problem);
  candidate.input.state = x0;
  candidate.input.time = ts;
  candidate.input.gates = problem.gates;
  candidate.input.obstacles = problem.obstacles;
  candidate.input.next_sequence_index = progress_.next();
  executor_->submit(std::move(candidate), t);
}

double identificationBound(const estimation::GateMotionStatus& status, double t,
                           double observation_gap, double planned, const PipelineOptions& options) {
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  if (!options.wait_for_identification || !status.moving || status.identified ||
      status.max_speed < options.identification_min_speed)
    return kNone;
  // NaN (never detected) compares false: the run starts now, as when out of view.
  const bool in_view = t - status.last_detection <= observation_gap;
  const double seen = in_view ? status.observed_since : t;
  const double earliest = seen + status.travel_time + options.identification_reaction;
  // A finite max_wait_ratio skips a wait that needs hard braking (the drone pitches up and
  // the camera can lose the gate); a gate already lost from view waits regardless: its stale
  // track is no place to cross.
  const bool lost_from_view = !in_view && !std::isnan(status.last_detection);
  if (!lost_from_view && std::isfinite(planned) && planned > t &&
      earliest - planned > options.max_wait_ratio * (planned - t))
    return kNone;
  return earliest;
}

void Pipeline::setOpeningMargins(double t, planning::RacingProblem* problem) const {
  if (!tracks_ ||
      options_.replanner.racing.gate_constraint != planning::GateConstraintMode::kOpening)
    return;
  const int num_sequence = static_cast<int>(prior_.sequence.size());
  for (std::size_t j = 0; j < problem->gates.size(); ++j) {
    const int seq = progress_.next() + static_cast<int>(j);
    if (seq >= num_sequence) break;  // the finish
    const double planned = arbiter_.plannedTime(seq);
    const double at = std::isfinite(planned) && planned > t ? planned : t;
    problem->gates[j].opening.extra_margin =
        options_.opening_sigmas * tracks_->gatePositionStd(prior_.sequence[seq], at);
  }
}

void Pipeline::setEarliestCrossings(double t, planning::RacingProblem* problem) const {
  if (!tracks_ || !options_.wait_for_identification) return;
  const int num_sequence = static_cast<int>(prior_.sequence.size());
  for (std::size_t j = 0; j < problem->gates.size(); ++j) {
    const int seq = progress_.next() + static_cast<int>(j);
    if (seq >= num_sequence) break;  // the finish
    problem->gates[j].earliest_crossing = identificationBound(
        tracks_->gateMotionStatus(prior_.sequence[seq]), t, tracks_->options().observation_gap,
        arbiter_.plannedTime(seq), options_);
  }
}

bool Pipeline::collect(double t) {
  std::optional<SolvedCandidate> solved = executor_->poll(t);
  if (!solved) return false;
  const PlanCandidate& c = solved->candidate;
  stats_.replan_ms.push_back(solved->compute_ms);
  ++stats_.replans;
  stats_.topologies_tried += static_cast<int>(c.outcome.candidates.size());
  const Decision decision = arbiter_.decide(c, active_.get());
  const std::string when =
      "t=" + formatFixed(t) + " gate " + std::to_string(c.input.next_sequence_index);
  switch (decision.verdict) {
    case Verdict::kRejected:
      ++stats_.replans_rejected;
      if (stats_.reject_reasons.size() < PipelineStats::kMaxReasons)
        stats_.reject_reasons.push_back(when + ": " + decision.reason);
      say("replan rejected: " + when + ": " + decision.reason);
      return false;
    case Verdict::kKeptSlower:
    case Verdict::kKeptDetour:
      ++stats_.replans_kept_previous;
      if (verbose_) say(when + " kept the plan in flight (" + decision.reason + ")");
      return false;
    case Verdict::kRescue:
      ++stats_.replans_rescued;
      say("replan rescued: " + when + ": " + decision.reason);
      break;
    case Verdict::kFly:
      break;
  }
  if (verbose_) {
    const bool rescued = decision.verdict == Verdict::kRescue;
    std::string times;
    for (double g : c.outcome.flyable()->summary.gate_times) times += " " + formatFixed(g);
    for (const planning::GateTarget& g : c.input.gates)
      if (std::isfinite(g.earliest_crossing))
        times += " (not before " + formatFixed(g.earliest_crossing) + ")";
    say(when + " plan (" + (rescued ? "rescue" : c.outcome.reason) + ", " +
        formatFixed(solved->compute_ms, 1) + " ms): v0 " +
        formatFixed(c.input.state.col(1).norm(), 1) + " m/s, gate times" + times);
  }
  active_ = c.trajectory;
  return true;
}

}  // namespace racer::runtime
