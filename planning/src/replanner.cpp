#include "racer/planning/replanner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "result_validation.h"

namespace racer::planning {
namespace {

constexpr double kMinGuessDuration = 0.05;  // s
// s: shortest segment taken from a reference. Just before a gate the reference's remaining
// time is what the state can still do; stretching it to kMinGuessDuration would ask for a
// stop in front of the gate (1e9-scale penalties that L-BFGS never recovers from).
constexpr double kMinReferenceDuration = 1e-3;
constexpr double kMinClearanceHeight = 0.3;  // m: "under" candidates must stay above ground

double elapsedMs(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since)
      .count();
}

}  // namespace

bool ReplannerOptions::isValid(std::string* why) const {
  if (horizon < 1 || horizon > 1000) {
    if (why) *why = "horizon must be in 1..1000";
    return false;
  }
  if (!(topology_offset >= 0.0)) {
    if (why) *why = "topology_offset must be >= 0";
    return false;
  }
  if (threads < 1 || threads > kMaxPlannerThreads) {
    if (why) *why = "threads must be in 1.." + std::to_string(kMaxPlannerThreads);
    return false;
  }
  if (!(topology_min_gain >= 0.0 && topology_min_gain < 1.0)) {
    if (why) *why = "topology_min_gain must be in [0, 1)";
    return false;
  }
  if (rescue_escalations < 0 || rescue_escalations > 10) {
    if (why) *why = "rescue_escalations must be in 0..10";
    return false;
  }
  return racing.isValid(why);
}

RacingSolution guessFromReference(const core::PiecewisePolynomial& reference,
                                  const RacingProblem& problem,
                                  const std::vector<double>& reference_times,
                                  int pieces_per_segment, bool keep_crossing_offsets) {
  const int N = static_cast<int>(problem.gates.size());
  const int M = pieces_per_segment;
  RacingSolution s;
  double t_problem = problem.start_time;
  // The reference met the targets where they were predicted when it was planned; the targets
  // (and the start) have moved since. Waypoints are shifted by the blend of the moves at the
  // two ends of their segment, so the guess bends smoothly onto the new targets instead of
  // kinking at them (a kinked guess starts L-BFGS deep in the body-rate penalty, from where
  // it escapes into slow detours).
  Eigen::Vector3d shift_begin = problem.start.col(0) - reference.position(reference_times[0]);
  for (int n = 0; n < N; ++n) {
    const double r0 = reference_times[n], r1 = reference_times[n + 1];
    const double duration = std::max(kMinReferenceDuration, r1 - r0);
    t_problem += duration;
    const GateTarget& gate = problem.gates[n];
    const Eigen::Vector3d centre = gate.center->position(t_problem);
    Eigen::Vector2d offset = Eigen::Vector2d::Zero();
    if (keep_crossing_offsets && gate.opening.shape != OpeningShape::kPoint)
      offset = gate.opening.axes().transpose() *
               (reference.position(r1) - gate.center->position(r1));  // same clock
    const Eigen::Vector3d target = centre + gate.opening.axes() * offset;
    const Eigen::Vector3d shift_end = target - reference.position(r1);
    Eigen::Matrix3Xd q(3, M - 1);
    for (int i = 1; i < M; ++i) {
      const double f = static_cast<double>(i) / M;
      q.col(i - 1) =
          reference.position(r0 + (r1 - r0) * f) + (1.0 - f) * shift_begin + f * shift_end;
    }
    s.durations.push_back(duration);
    s.waypoints.push_back(q);
    s.velocities.push_back(reference.velocity(r1));
    s.accelerations.push_back(reference.acceleration(r1));
    s.gate_points.push_back(target);
    s.gate_offsets.push_back(offset);
    shift_begin = shift_end;
  }
  return s;
}

std::vector<std::pair<std::string, RacingSolution>> topologyGuesses(const RacingProblem& problem,
                                                                    const RacingSolution& base,
                                                                    const RacingOptions& options,
                                                                    double offset) {
  std::vector<std::pair<std::string, RacingSolution>> out;
  const int N = static_cast<int>(problem.gates.size());
  const int M = options.pieces_per_segment;
  if (M < 2) return out;  // no interior waypoint to move
  double t0 = problem.start_time;
  Eigen::Vector3d from = problem.start.col(0);
  for (int n = 0; n < N; ++n) {
    const double t1 = t0 + base.durations[n];
    const Eigen::Vector3d to = problem.gates[n].center->position(t1);
    const Eigen::Vector3d line = to - from;
    const double length = line.norm();
    if (length < 1e-6) {
      t0 = t1;
      from = to;
      continue;
    }
    const Eigen::Vector3d forward = line / length;
    Eigen::Vector3d left = Eigen::Vector3d::UnitZ().cross(forward);
    left = left.norm() > 1e-6 ? Eigen::Vector3d(left.normalized()) : Eigen::Vector3d::UnitY();
    const Eigen::Vector3d up = forward.cross(left);
    for (const auto& obstacle : problem.obstacles) {
      const double t_mid = 0.5 * (t0 + t1);
      const Eigen::Vector3d y = obstacle.motion->position(t_mid);
      const double along = (y - from).dot(forward) / length;
      if (along <= 0.05 || along >= 0.95) continue;  // not between the two targets
      const Eigen::Vector3d off_line = (y - from) - forward * (along * length);
      // Extent of the (margin-inflated) ellipsoid towards each side: 1 / sqrt(d^T H d).
      const auto extent = [&](const Eigen::Vector3d& d) {
        return 1.0 / std::sqrt(d.dot(obstacle.shape * d)) + options.obstacle_margin + offset;
      };
      const double reach = std::max({extent(left), extent(up), extent(forward)});
      if (off_line.norm() > 2.0 * reach) continue;  // the straight line is far from it anyway
      const std::pair<const char*, Eigen::Vector3d> sides[] = {
          {"left", left}, {"right", -left}, {"over", up}, {"under", -up}};
      for (const auto& [name, dir] : sides) {
        const Eigen::Vector3d pass = y + dir * extent(dir);
        if (pass.z() < kMinClearanceHeight) continue;
        RacingSolution guess = base;
        // Piecewise-linear path from -> pass -> to, sampled at the waypoint fractions.
        const double l1 = (pass - from).norm(), l2 = (to - pass).norm();
        for (int i = 1; i < M; ++i) {
          const double s = (l1 + l2) * i / M;
          guess.waypoints[n].col(i - 1) =
              s < l1 ? Eigen::Vector3d(from + (pass - from) * (s / l1))
                     : Eigen::Vector3d(pass + (to - pass) * ((s - l1) / std::max(l2, 1e-9)));
        }
        guess.durations[n] *= (l1 + l2) / length;
        out.emplace_back(name, std::move(guess));
      }
    }
    t0 = t1;
    from = to;
  }
  return out;
}

Replanner::Replanner(const core::QuadrotorParams& quadrotor, const ReplannerOptions& options)
    : quadrotor_(quadrotor), options_(options) {}

void Replanner::rescue(const RacingProblem& problem,
                       const std::vector<std::pair<std::string, RacingSolution>>& guesses,
                       const std::vector<RacingResult>& results, ReplanOutcome* outcome) const {
  RacingOptions stiffer = options_.racing;
  stiffer.penalty_escalations = options_.rescue_escalations;
  stiffer.evaluation_threads = 1;
  const RacingOptimizer optimizer(quadrotor_, stiffer);
  for (std::size_t c = 0; c < results.size(); ++c) {
    if (!penaltiesViolated(problem, quadrotor_, options_.racing, results[c].summary)) continue;
    // From where the candidate ended (L-BFGS resumes there), then the escalations.
    RacingResult r = optimizer.solve(problem, &results[c].solution);
    if (!r.summary.usable) return;  // one try: a rescue is for a plan in flight in trouble now
    r.summary.message = "rescue of " + guesses[c].first + ": " + r.summary.message;
    outcome->rescue = std::move(r);
    return;
  }
}

void Replanner::setReference(core::PiecewisePolynomial reference, std::vector<double> gate_times) {
  reference_ = std::move(reference);
  reference_gate_times_ = std::move(gate_times);
}

RacingSolution Replanner::warmStart(const RacingProblem& problem, const ReplanInput& input) const {
  // Candidates: the last accepted plan where it covers the targets, the global reference, and
  // straight lines. The one with the lowest cost at the current state wins: a plan that the
  // drone did not follow (a rejected replan kept the previous one in force, or the state was
  // reset) starts from elsewhere, and on a short first segment that mismatch costs more than
  // the guess is worth.
  const RacingOptions& racing = options_.racing;
  const bool keep_offsets = racing.gate_constraint == GateConstraintMode::kOpening;
  const int n_gates = static_cast<int>(problem.gates.size());
  std::vector<RacingSolution> candidates{initialGuess(problem, racing)};
  const int first = input.next_sequence_index;
  const int shift = first - last_first_index_;
  if (!trajectory_.empty() && last_first_index_ >= 0 && shift >= 0 &&
      shift + n_gates <= static_cast<int>(last_gate_times_.size()) &&
      last_gate_times_[shift] > input.time) {
    std::vector<double> times{input.time};
    for (int n = 0; n < n_gates; ++n) times.push_back(last_gate_times_[shift + n]);
    candidates.push_back(
        guessFromReference(trajectory_, problem, times, racing.pieces_per_segment, keep_offsets));
  }
  if (!reference_.empty() && first >= 0 &&
      first + n_gates <= static_cast<int>(reference_gate_times_.size())) {
    // Same time to the next gate as the reference, from wherever the drone is now.
    const double t_next = reference_gate_times_[first];
    const double t_prev = first > 0 ? reference_gate_times_[first - 1] : reference_.startTime();
    const double to_next = std::max(kMinGuessDuration, candidates[0].durations[0]);
    std::vector<double> times{std::max(t_prev, t_next - to_next)};
    for (int n = 0; n < n_gates; ++n) times.push_back(reference_gate_times_[first + n]);
    candidates.push_back(
        guessFromReference(reference_, problem, times, racing.pieces_per_segment, keep_offsets));
    // And on the reference's own clock, which fits when the drone flies on schedule.
    if (input.time > t_prev && input.time < t_next && input.time != times[0]) {
      times[0] = input.time;
      candidates.push_back(
          guessFromReference(reference_, problem, times, racing.pieces_per_segment, keep_offsets));
    }
  }
  if (candidates.size() == 1) return candidates[0];
  RacingCost cost(problem, quadrotor_, racing);
  int best = static_cast<int>(candidates.size()) - 1;  // ties: the most informed guess
  double best_cost = std::numeric_limits<double>::infinity();
  for (int c = static_cast<int>(candidates.size()) - 1; c >= 0; --c) {
    const std::vector<double> x = cost.pack(candidates[c]);
    double value = 0.0;
    if (cost.evaluate(x.data(), &value, nullptr) && value < best_cost) {
      best_cost = value;
      best = c;
    }
  }
  return candidates[best];
}

ReplanOutcome Replanner::replan(const ReplanInput& input) {
  const auto t_begin = std::chrono::steady_clock::now();
  ReplanOutcome outcome;
  std::string why;
  if (!options_.isValid(&why)) {
    outcome.reason = "options: " + why;
    return outcome;
  }
  RacingProblem problem;
  problem.start = input.state;
  problem.start_time = input.time;
  const int n_gates = std::min<int>(options_.horizon, static_cast<int>(input.gates.size()));
  problem.gates.assign(input.gates.begin(), input.gates.begin() + n_gates);
  problem.obstacles = input.obstacles;
  if (problem.gates.empty()) {
    outcome.reason = "no gates ahead";
    outcome.compute_ms = elapsedMs(t_begin);
    return outcome;
  }
  const RacingOptions& racing = options_.racing;
  const int first = input.next_sequence_index;
  RacingSolution base = warmStart(problem, input);

  // Moving gates: a better crossing phase than the warm start's (crossing_time_search.h).
  retimeWithCrossingTimeSearch(problem, quadrotor_, racing, &base, nullptr, &crossing_fraction_);

  std::vector<std::pair<std::string, RacingSolution>> guesses{{"direct", base}};
  if (options_.topologies && !problem.obstacles.empty()) {
    auto around = topologyGuesses(problem, base, racing, options_.topology_offset);
    guesses.insert(guesses.end(), around.begin(), around.end());
  }

  // Candidates in parallel (each solve builds its own cost, so one optimiser serves all).
  const RacingOptimizer optimizer(quadrotor_, racing);
  std::vector<RacingResult> results(guesses.size());
  const int threads = std::min<int>(options_.threads, static_cast<int>(guesses.size()));
  auto solve = [&](int c) { results[c] = optimizer.solve(problem, &guesses[c].second); };
  if (threads <= 1) {
    for (std::size_t c = 0; c < guesses.size(); ++c) solve(static_cast<int>(c));
  } else {
    pool_.get(options_.threads).run(static_cast<int>(guesses.size()), solve);
  }

  int best = -1;
  for (std::size_t c = 0; c < results.size(); ++c) {
    const RacingSummary& s = results[c].summary;
    outcome.candidates.push_back(
        {guesses[c].first, s.usable, s.total_time, s.compute_ms, s.path_length, s.message});
    if (!s.usable) continue;
    if (best < 0 || s.total_time < results[best].summary.total_time) best = static_cast<int>(c);
  }
  // guesses[0] is the direct path: keep it unless a topology is clearly faster.
  if (best > 0 && results[0].summary.usable &&
      results[best].summary.total_time >
          (1.0 - options_.topology_min_gain) * results[0].summary.total_time)
    best = 0;
  outcome.compute_ms = elapsedMs(t_begin);
  if (best < 0) {
    // Keep flying the last good trajectory; say why the new one was refused.
    if (options_.rescue_escalations > 0) rescue(problem, guesses, results, &outcome);
    outcome.compute_ms = elapsedMs(t_begin);
    outcome.best = std::move(results[0]);
    outcome.reason = "rejected: " + outcome.best.summary.message;
    return outcome;
  }
  outcome.best = std::move(results[best]);
  outcome.accepted = true;
  outcome.reason = guesses[best].first;
  trajectory_ = outcome.best.trajectory;
  last_gate_times_ = outcome.best.summary.gate_times;
  last_first_index_ = first;
  return outcome;
}

}  // namespace racer::planning
