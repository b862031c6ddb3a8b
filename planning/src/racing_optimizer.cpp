#include "racer/planning/racing_optimizer.h"

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>
#include <thread>

#include "result_validation.h"

namespace racer::planning {
namespace {

bool fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}

}  // namespace

const char* toString(RacingTermination t) {
  switch (t) {
    case RacingTermination::kConverged:
      return "converged";
    case RacingTermination::kMaxIterations:
      return "max_iterations";
    case RacingTermination::kFailed:
      return "failed";
    case RacingTermination::kInvalidProblem:
      return "invalid_problem";
    case RacingTermination::kInfeasible:
      return "infeasible";
  }
  return "unknown";
}

bool RacingOptions::isValid(std::string* why) const {
  if (pieces_per_segment < 1 || pieces_per_segment > kMaxPiecesPerSegment)
    return fail(why, "pieces_per_segment must be in 1.." + std::to_string(kMaxPiecesPerSegment));
  if (samples_per_piece < 1 || samples_per_piece > 1000)
    return fail(why, "samples_per_piece must be in 1..1000");
  if (!(time_weight >= 0.0) || !std::isfinite(time_weight))
    return fail(why, "time_weight must be >= 0");
  for (double w : {soft_gate_weight, thrust_weight, body_rate_weight, gap_weight, obstacle_weight,
                   floor_weight})
    if (!(w >= 0.0) || !std::isfinite(w)) return fail(why, "penalty weights must be >= 0");
  if (gap_sample_range < 0) return fail(why, "gap_sample_range must be >= 0");
  if (!(obstacle_margin >= 0.0)) return fail(why, "obstacle_margin must be >= 0");
  if (!(obstacle_clearance >= 0.0 && std::isfinite(obstacle_clearance)))
    return fail(why, "obstacle_clearance must be >= 0 and finite");
  if (!(speed_max >= 0.0)) return fail(why, "speed_max must be >= 0");
  if (!(floor_tolerance >= 0.0)) return fail(why, "floor_tolerance must be >= 0");
  if (std::isnan(floor_lowest) || floor_lowest == std::numeric_limits<double>::infinity())
    return fail(why, "floor_lowest must be finite or -inf (off)");
  if (!(limit_margin > 0.0 && limit_margin <= 1.0))
    return fail(why, "limit_margin must be in (0, 1]");
  if (!(initial_speed > 0.0)) return fail(why, "initial_speed must be > 0");
  if (initial_speed_factors.empty()) return fail(why, "initial_speed_factors must not be empty");
  for (double f : initial_speed_factors)
    if (!(f > 0.0)) return fail(why, "initial_speed_factors must be > 0");
  if (!(min_segment_time > 0.0)) return fail(why, "min_segment_time must be > 0");
  if (max_iterations < 1) return fail(why, "max_iterations must be >= 1");
  if (!(function_tolerance >= 0.0) || !(gradient_tolerance >= 0.0))
    return fail(why, "tolerances must be >= 0");
  // Upper bounds keep a replan's work bounded (validation is samples x pieces evaluations).
  if (validation_samples_per_piece < 1 || validation_samples_per_piece > 10000)
    return fail(why, "validation_samples_per_piece must be in 1..10000");
  if (max_iterations > 100000) return fail(why, "max_iterations must be <= 100000");
  if (!(limit_tolerance >= 0.0)) return fail(why, "limit_tolerance must be >= 0");
  if (!(jerk_continuity_weight >= 0.0) || !std::isfinite(jerk_continuity_weight))
    return fail(why, "jerk_continuity_weight must be >= 0");
  if (!(earliest_crossing_weight >= 0.0) || !std::isfinite(earliest_crossing_weight))
    return fail(why, "earliest_crossing_weight must be >= 0");
  if (penalty_escalations < 0 || penalty_escalations > 10)
    return fail(why, "penalty_escalations must be in 0..10");
  if (!(penalty_escalation_factor > 1.0) || !std::isfinite(penalty_escalation_factor))
    return fail(why, "penalty_escalation_factor must be > 1");
  if (evaluation_threads < 1 || evaluation_threads > kMaxPlannerThreads)
    return fail(why, "evaluation_threads must be in 1.." + std::to_string(kMaxPlannerThreads));
  if (!(gate_margin >= 0.0) || !std::isfinite(gate_margin))
    return fail(why, "gate_margin must be >= 0");
  if (!(max_detour_factor == 0.0 || max_detour_factor >= 1.0) || !std::isfinite(max_detour_factor))
    return fail(why, "max_detour_factor must be 0 (off) or >= 1");
  return crossing_search.isValid(why);
}

RacingOptions RacingOptions::globalDefaults() {
  // One trajectory through every gate from rest: finer sampling, the validated limits nearly
  // reached (limit_margin 0.97), rho = 1e6 for a time-optimal lap, converged to 1e-10.
  RacingOptions o;
  o.pieces_per_segment = 3;
  o.samples_per_piece = 12;
  o.limit_margin = 0.97;
  o.time_weight = 1.0e6;
  o.initial_speed = 10.0;
  o.max_iterations = 1000;
  o.function_tolerance = 1.0e-10;
  o.crossing_search.seeds = 3;  // a global plan affords a few solves from searched seeds
  o.evaluation_threads = 2;     // one solve of ~1000 iterations: both cores share each one
  return o;
}

double straightLineLength(const RacingProblem& problem) {
  double length = 0.0;
  Eigen::Vector3d from = problem.start.col(0);
  for (const GateTarget& g : problem.gates) {
    if (!g.center) continue;
    const Eigen::Vector3d to = g.center->position(problem.start_time);
    length += (to - from).norm();
    from = to;
  }
  return length;
}

double straightLineTimeBound(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                             const RacingOptions& options) {
  const double length = straightLineLength(problem);
  const double a_thrust = quadrotor.thrust_max / quadrotor.mass;
  const double a_horizontal =
      std::sqrt(std::max(0.0, a_thrust * a_thrust - quadrotor.gravity * quadrotor.gravity));
  const double bang_bang = a_horizontal > 0.0 ? 2.0 * std::sqrt(length / a_horizontal) : 0.0;
  return std::max(length / options.initial_speed, bang_bang);
}

// --------------------------------------------------------------------------- initial guess

RacingSolution initialGuess(const RacingProblem& problem, const RacingOptions& options) {
  const int N = static_cast<int>(problem.gates.size());
  const int M = options.pieces_per_segment;
  RacingSolution s;
  Eigen::Vector3d from = problem.start.col(0);
  double t = problem.start_time;
  std::vector<Eigen::Vector3d> points;
  for (int n = 0; n < N; ++n) {
    // Fixed-point on the arrival time so that moving gates are aimed at where they will be.
    double duration = options.min_segment_time;
    Eigen::Vector3d to = problem.gates[n].center->position(t + duration);
    for (int it = 0; it < 3; ++it) {
      duration = std::max(options.min_segment_time, (to - from).norm() / options.initial_speed);
      to = problem.gates[n].center->position(t + duration);
    }
    Eigen::Matrix3Xd q(3, M - 1);
    for (int i = 1; i < M; ++i) q.col(i - 1) = from + (to - from) * static_cast<double>(i) / M;
    s.durations.push_back(duration);
    s.waypoints.push_back(q);
    points.push_back(to);
    from = to;
    t += duration;
  }
  for (int n = 0; n < N; ++n) {
    const Eigen::Vector3d prev = n == 0 ? Eigen::Vector3d(problem.start.col(0)) : points[n - 1];
    Eigen::Vector3d dir = problem.gates[n].normal;
    const Eigen::Vector3d travel = points[n] - prev;
    if (dir.dot(travel) < 0.0) dir = -dir;
    if (!(dir.norm() > 0.5)) dir = travel.normalized();
    s.velocities.push_back(options.initial_speed * dir.normalized());
    s.accelerations.push_back(Eigen::Vector3d::Zero());
    s.gate_points.push_back(points[n]);
    s.gate_offsets.push_back(Eigen::Vector2d::Zero());
  }
  return s;
}

// ------------------------------------------------------------------------ RacingOptimizer

namespace {

constexpr int kMaxGuessSlowdowns = 12;
constexpr double kGuessSlowdown = 1.3;
constexpr int kMaxRestarts = 8;
constexpr int kMaxEscalatedSamples = 64;  // constraint points per piece in a penalty escalation
constexpr double kCoincident = 1e-6;      // m

class CeresObjective final : public ceres::FirstOrderFunction {
 public:
  explicit CeresObjective(RacingCost* cost) : cost_(cost) {}
  bool Evaluate(const double* x, double* value, double* gradient) const override {
    ++evaluations;
    return cost_->evaluate(x, value, gradient);
  }
  int NumParameters() const override { return cost_->numParameters(); }
  mutable int evaluations = 0;

 private:
  RacingCost* cost_;
};

/// Why the problem cannot be solved (termination and message set), or true when it can.
bool checkProblem(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                  RacingSummary* summary) {
  std::string why;
  if (!quadrotor.isValid(&why)) {
    summary->termination = RacingTermination::kInvalidProblem;
    summary->message = "quadrotor: " + why;
    return false;
  }
  if (problem.gates.empty() || !problem.start.allFinite() || !std::isfinite(problem.start_time)) {
    summary->termination = RacingTermination::kInvalidProblem;
    summary->message = problem.gates.empty() ? "no gates ahead" : "start state is not finite";
    return false;
  }
  for (const auto& g : problem.gates) {
    if (!g.center) {
      summary->termination = RacingTermination::kInvalidProblem;
      summary->message = "gate without a position function";
      return false;
    }
    if (std::isnan(g.earliest_crossing) ||
        g.earliest_crossing == std::numeric_limits<double>::infinity()) {
      summary->termination = RacingTermination::kInvalidProblem;
      summary->message = "gate earliest_crossing must be a time or -inf";
      return false;
    }
  }
  // Consecutive targets at one place (both static) would need a zero-length segment.
  for (std::size_t n = 0; n < problem.gates.size(); ++n) {
    const core::TimeFunction& a = *problem.gates[n].center;
    const bool a_static = dynamic_cast<const core::StaticMotion*>(&a) != nullptr;
    const Eigen::Vector3d from = n == 0 ? Eigen::Vector3d(problem.start.col(0))
                                        : problem.gates[n - 1].center->position(problem.start_time);
    const bool prev_static = n == 0 || dynamic_cast<const core::StaticMotion*>(
                                           problem.gates[n - 1].center.get()) != nullptr;
    if (a_static && prev_static && (a.position(problem.start_time) - from).norm() < kCoincident) {
      summary->termination = RacingTermination::kInfeasible;
      summary->message = "target " + std::to_string(n) + " coincides with " +
                         (n == 0 ? std::string("the start") : "target " + std::to_string(n - 1));
      return false;
    }
  }
  // A quadrotor that cannot hover cannot fly any trajectory within its limits.
  if (quadrotor.thrust_max <= quadrotor.mass * quadrotor.gravity) {
    summary->termination = RacingTermination::kInfeasible;
    std::ostringstream out;
    out << "thrust_max " << quadrotor.thrust_max << " N cannot hover " << quadrotor.mass
        << " kg (needs " << quadrotor.mass * quadrotor.gravity << " N)";
    summary->message = out.str();
    return false;
  }
  return true;
}

/// The warm start if it fits the problem (else initialGuess()), slowed down until the
/// penalties no longer dominate: cubic penalties of a far infeasible start give gradients that
/// no line search can use.
RacingSolution startingGuess(const RacingProblem& problem, const RacingOptions& options,
                             const RacingSolution* warm_start, RacingCost* cost) {
  RacingSolution guess = warm_start ? *warm_start : initialGuess(problem, options);
  const bool guess_ok = static_cast<int>(guess.durations.size()) == cost->numSegments() &&
                        static_cast<int>(guess.waypoints.size()) == cost->numSegments() &&
                        guess.waypoints[0].cols() == options.pieces_per_segment - 1;
  if (!guess_ok) guess = initialGuess(problem, options);
  if (options.gate_constraint == GateConstraintMode::kSoft &&
      guess.gate_points.size() != problem.gates.size())
    guess.gate_points = initialGuess(problem, options).gate_points;
  if (guess.gate_offsets.size() != problem.gates.size())
    guess.gate_offsets.assign(problem.gates.size(), Eigen::Vector2d::Zero());
  // From a warm start, a slowdown step is kept only while it lowers the cost: from a fast
  // start state a longer plan has to loop to use its time, which costs more jerk than the
  // penalties it saves, and L-BFGS settles in that loop (Split-S replans: 20 of 40 rejected).
  // Cold starts from straight lines keep every step: there the slow guess is the better start
  // even when its cost is higher.
  RacingSolution previous;
  double previous_cost = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= kMaxGuessSlowdowns; ++k) {
    std::vector<double> probe = cost->pack(guess);
    double probe_cost = 0.0;
    RacingSummary breakdown;
    const bool ok = cost->evaluate(probe.data(), &probe_cost, nullptr);
    if (warm_start && k > 0 && std::isfinite(previous_cost) && !(ok && probe_cost < previous_cost))
      return previous;
    cost->fillBreakdown(&breakdown);
    double penalties = 0.0;
    for (const auto& term : breakdown.penalty_costs) penalties += term.second;
    if (ok && penalties <= breakdown.energy + breakdown.time_cost) break;
    if (k == kMaxGuessSlowdowns) break;
    previous = guess;
    previous_cost = ok ? probe_cost : std::numeric_limits<double>::infinity();
    for (auto& d : guess.durations) d *= kGuessSlowdown;
    for (auto& v : guess.velocities) v /= kGuessSlowdown;
    for (auto& a : guess.accelerations) a /= kGuessSlowdown * kGuessSlowdown;
  }
  return guess;
}

/// L-BFGS from x (in place). It can stall on a tiny line-search step where the penalties
/// switch on; restarting drops the stale curvature pairs. Restarts share the iteration budget.
ceres::GradientProblemSolver::Summary runLbfgs(const RacingOptions& options, RacingCost* cost,
                                               std::vector<double>* x, RacingSummary* summary) {
  auto* objective = new CeresObjective(cost);
  ceres::GradientProblem gradient_problem(objective);  // takes ownership
  ceres::GradientProblemSolver::Options solver_options;
  solver_options.line_search_direction_type = ceres::LBFGS;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  solver_options.parameter_tolerance = 1e-10;
  solver_options.logging_type = ceres::SILENT;
  ceres::GradientProblemSolver::Summary ceres_summary;
  int iterations_left = options.max_iterations;
  for (int restart = 0; restart <= kMaxRestarts && iterations_left > 0; ++restart) {
    solver_options.max_num_iterations = iterations_left;
    const double cost_before = ceres_summary.final_cost;
    ceres::Solve(solver_options, gradient_problem, x->data(), &ceres_summary);
    const int used = std::max(1, static_cast<int>(ceres_summary.iterations.size()) - 1);
    iterations_left -= used;
    summary->iterations += used;
    const bool stalled = ceres_summary.termination_type == ceres::CONVERGENCE &&
                         ceres_summary.message.find("Parameter tolerance") != std::string::npos;
    if (!stalled || (restart > 0 && ceres_summary.final_cost >= cost_before)) break;
    // A restart that gained less than the function tolerance will not gain more.
    const double gain = ceres_summary.initial_cost - ceres_summary.final_cost;
    if (!(gain > options.function_tolerance * std::abs(ceres_summary.initial_cost))) break;
  }
  summary->evaluations = objective->evaluations;
  return ceres_summary;
}

/// Fills *result from the solver's end point x, where `cost` was evaluated last: termination,
/// cost breakdown, solution and trajectory, then the validation (result_validation.h).
void collectResult(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                   const RacingOptions& options, const RacingCost& cost,
                   const std::vector<double>& x,
                   const ceres::GradientProblemSolver::Summary& solver,
                   const std::string& solver_message, RacingResult* result) {
  RacingSummary& summary = result->summary;
  if (solver.termination_type == ceres::CONVERGENCE)
    summary.termination = RacingTermination::kConverged;
  else if (solver.termination_type == ceres::NO_CONVERGENCE)
    summary.termination = RacingTermination::kMaxIterations;
  else
    summary.termination = RacingTermination::kFailed;
  cost.fillBreakdown(&summary);
  result->solution = cost.unpack(x.data());
  result->trajectory = cost.trajectory();
  validateResult(problem, quadrotor, options, solver_message, result);
}

}  // namespace

std::optional<double> loweredFloor(const RacingProblem& problem, const RacingOptions& options) {
  if (!std::isfinite(options.floor_height)) return std::nullopt;
  double lowest_gate = std::numeric_limits<double>::infinity();
  for (const GateTarget& gate : problem.gates)
    if (gate.center)
      lowest_gate = std::min(lowest_gate, gate.center->position(problem.start_time).z());
  // floor_lowest bounds what gate targets do to the floor; a start lower still (a take-off) has
  // to be allowed.
  const double highest_floor =
      std::min(problem.start(2, 0),
               std::max(lowest_gate, options.floor_lowest + options.floor_tolerance)) -
      options.floor_tolerance;
  if (std::isfinite(highest_floor) && options.floor_height > highest_floor) return highest_floor;
  return std::nullopt;
}

RacingOptimizer::RacingOptimizer(const core::QuadrotorParams& quadrotor,
                                 const RacingOptions& options)
    : quadrotor_(quadrotor), options_(options) {}

RacingResult RacingOptimizer::solveMultiStart(const RacingProblem& problem) const {
  // Multi-start over the initial time allocation: moving gates make the cost multimodal in
  // the crossing times; keep the best usable result (else the lowest cost).
  RacingResult best;
  bool have = false;
  int iterations = 0, evaluations = 0;
  for (double factor : options_.initial_speed_factors) {
    RacingOptions single = options_;
    single.initial_speed = options_.initial_speed * factor;
    single.initial_speed_factors = {1.0};
    RacingResult r = RacingOptimizer(quadrotor_, single).solve(problem);
    const bool better =
        !have || (r.summary.usable && !best.summary.usable) ||
        (r.summary.usable == best.summary.usable && r.summary.cost < best.summary.cost);
    iterations += r.summary.iterations;
    evaluations += r.summary.evaluations;
    if (better) {
      best = std::move(r);
      have = true;
    }
  }
  best.summary.iterations = iterations;
  best.summary.evaluations = evaluations;
  return best;
}

RacingResult RacingOptimizer::solve(const RacingProblem& problem,
                                    const RacingSolution* warm_start) const {
  const auto t_begin = std::chrono::steady_clock::now();
  RacingResult result;
  RacingSummary& summary = result.summary;
  auto finish = [&]() -> RacingResult& {
    summary.compute_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_begin)
            .count();
    return result;
  };
  std::string why;
  if (!options_.isValid(&why)) {
    summary.termination = RacingTermination::kInvalidProblem;
    summary.message = "options: " + why;
    return finish();
  }
  if (const std::optional<double> floor = loweredFloor(problem, options_)) {
    RacingOptions lowered = options_;
    lowered.floor_height = *floor;
    return RacingOptimizer(quadrotor_, lowered).solve(problem, warm_start);
  }
  if (!checkProblem(problem, quadrotor_, &summary)) return finish();
  // Moving targets: solve from the crossing-time search's seeds (crossing_time_search.h).
  if (!warm_start && solveFromCrossingTimeSearch(*this, problem, &result)) return finish();
  if (!warm_start && options_.initial_speed_factors.size() > 1) {
    result = solveMultiStart(problem);
    return finish();
  }

  RacingCost cost(problem, quadrotor_, options_, evaluationPool());
  RacingSolution guess = startingGuess(problem, options_, warm_start, &cost);
  std::vector<double> x = cost.pack(guess);
  double initial_cost = 0.0;
  if (!cost.evaluate(x.data(), &initial_cost, nullptr)) {
    // Fall back to the plain initial guess once.
    guess = initialGuess(problem, options_);
    x = cost.pack(guess);
    if (!cost.evaluate(x.data(), &initial_cost, nullptr)) {
      summary.termination = RacingTermination::kFailed;
      summary.message = "the initial guess gives a non-finite cost";
      return finish();
    }
  }
  const ceres::GradientProblemSolver::Summary ceres_summary =
      runLbfgs(options_, &cost, &x, &summary);

  double final_cost = 0.0;
  const bool finite = cost.evaluate(x.data(), &final_cost, nullptr);
  summary.cost = final_cost;
  if (!finite) {
    summary.termination = RacingTermination::kFailed;
    summary.message = "solver ended at a non-finite cost";
    return finish();
  }
  collectResult(problem, quadrotor_, options_, cost, x, ceres_summary, ceres_summary.message,
                &result);
  escalatePenalties(problem, &cost, &x, &result);
  return finish();
}

core::WorkerPool* RacingOptimizer::evaluationPool() const {
  // Evaluations follow each other a few microseconds apart (the line search between them):
  // the worker polls for the next one instead of being woken for each.
  constexpr std::chrono::microseconds kEvaluationSpin(200);
  // More threads than cores only spin against each other (the result is the same either way).
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = std::min(options_.evaluation_threads, cores);
  return threads > 1 ? &pool_.get(threads, kEvaluationSpin) : nullptr;
}

void RacingOptimizer::escalatePenalties(const RacingProblem& problem, RacingCost* cost,
                                        std::vector<double>* x, RacingResult* result) const {
  RacingSummary& summary = result->summary;
  RacingOptions stiffer = options_;
  const double factor = options_.penalty_escalation_factor;
  for (int round = 1; round <= options_.penalty_escalations; ++round) {
    if (summary.usable || summary.termination == RacingTermination::kFailed ||
        !penaltiesViolated(problem, quadrotor_, options_, summary))
      return;
    for (double* w : {&stiffer.thrust_weight, &stiffer.body_rate_weight, &stiffer.gap_weight,
                      &stiffer.obstacle_weight, &stiffer.floor_weight})
      *w *= factor;
    stiffer.samples_per_piece = std::min(kMaxEscalatedSamples, 2 * stiffer.samples_per_piece);
    RacingCost stiff_cost(problem, quadrotor_, stiffer, evaluationPool());
    std::vector<double> y = *x;
    RacingSummary counts;
    const ceres::GradientProblemSolver::Summary ceres_summary =
        runLbfgs(stiffer, &stiff_cost, &y, &counts);
    summary.iterations += counts.iterations;
    summary.evaluations += counts.evaluations;
    // The result is judged and reported with the caller's weights.
    double value = 0.0;
    if (!cost->evaluate(y.data(), &value, nullptr)) return;
    if (ceres_summary.termination_type != ceres::CONVERGENCE &&
        ceres_summary.termination_type != ceres::NO_CONVERGENCE)
      return;  // the solver failed: keep the result it started from
    RacingResult trial;
    trial.summary.iterations = summary.iterations;
    trial.summary.evaluations = summary.evaluations;
    trial.summary.cost = value;
    std::ostringstream note;
    note << ceres_summary.message << "; penalty weights x" << std::pow(factor, round) << ", "
         << stiffer.samples_per_piece << " points per piece";
    collectResult(problem, quadrotor_, options_, *cost, y, ceres_summary, note.str(), &trial);
    *x = std::move(y);
    *result = std::move(trial);
  }
}

}  // namespace racer::planning
