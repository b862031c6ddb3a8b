#include "racer/planning/crossing_time_search.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "racer/planning/racing_optimizer.h"

namespace racer::planning {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Static-target check: each target is sampled this often over this span from the start time.
constexpr int kMotionSamples = 41;
constexpr double kMotionSpan = 10.0;  // s

bool fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}

double elapsedMs(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since)
      .count();
}

/// The point-mass surrogate (header comment): limits and weights.
struct Surrogate {
  double thrust_acc = 0.0;  // F, m/s^2
  double gravity = 9.81;
  double speed_max = 0.0;  // m/s, 0 = none
  double min_duration = 0.05;
  double smoothness_weight = 0.0, limit_weight = 0.0;

  Surrogate(const core::QuadrotorParams& quadrotor, const RacingOptions& options)
      : thrust_acc(quadrotor.gravity +
                   options.crossing_search.acceleration_fraction *
                       (quadrotor.thrust_max / quadrotor.mass - quadrotor.gravity)),
        gravity(quadrotor.gravity),
        speed_max(options.speed_max),
        min_duration(options.min_segment_time),
        smoothness_weight(options.crossing_search.smoothness_weight),
        limit_weight(options.crossing_search.limit_weight) {}

  /// Time of a segment plus the speed-limit penalty of its chord velocity.
  double segment(const Eigen::Vector3d& chord_velocity, double duration) const {
    double cost = duration;
    if (speed_max > 0.0) {
      const double excess = std::max(0.0, chord_velocity.norm() / speed_max - 1.0);
      cost += duration * limit_weight * excess * excess;
    }
    return cost;
  }
  /// Node between a segment (u_in, T_in) and the next (u_out, T_out); the start node has
  /// u_in = v_0 and T_in = 0, so a = 2 (u_1 - v_0) / T_1 (constant acceleration from v_0).
  double node(const Eigen::Vector3d& u_in, double t_in, const Eigen::Vector3d& u_out, double t_out,
              Eigen::Vector3d* acceleration = nullptr) const {
    const double span = t_in + t_out;
    const Eigen::Vector3d a = 2.0 * (u_out - u_in) / span;
    if (acceleration) *acceleration = a;
    const Eigen::Vector3d thrust(a.x(), a.y(), a.z() + gravity);
    const double excess = std::max(0.0, thrust.norm() / thrust_acc - 1.0);
    return 0.5 * span *
           (smoothness_weight * a.squaredNorm() / (thrust_acc * thrust_acc) +
            limit_weight * excess * excess);
  }
};

bool anyTargetMoves(const RacingProblem& problem, double min_motion) {
  for (const GateTarget& gate : problem.gates) {
    const Eigen::Vector3d first = gate.center->position(problem.start_time);
    for (int k = 1; k < kMotionSamples; ++k) {
      const double t = problem.start_time + kMotionSpan * k / (kMotionSamples - 1);
      if ((gate.center->position(t) - first).norm() >= min_motion) return true;
    }
  }
  return false;
}

/// Candidates of one gate and the DP stage that ends there: state (i, j) = previous gate at
/// its candidate i (the start for gate 0), this gate at candidate j.
struct Stage {
  std::vector<double> times;
  std::vector<Eigen::Vector3d> positions;
  int window_size = 0;                 // the first window_size candidates are the uniform window
  std::vector<double> value;           // prev x this, cost-to-come
  std::vector<int> back;               // best candidate of the gate before the previous one
  std::vector<Eigen::Vector3d> chord;  // u of the segment (i -> j)
  std::vector<double> duration;        // T of the segment (i -> j)
};

/// Lowest time of the next window: from each reachable candidate of the previous stage, the
/// time to cover the distance to the next target (minus how far it moves, sampled) at most at
/// the thrust acceleration F + g along the chord, starting from an upper estimate of the speed.
double windowStart(const Stage& prev, int prev_count, const core::TimeFunction& next,
                   double acc_bound, double min_duration) {
  double earliest = kInf;
  const int n_prev = static_cast<int>(prev.times.size());
  for (int j = 0; j < n_prev; ++j) {
    double best = kInf;
    int best_i = -1;
    for (int i = 0; i < prev_count; ++i) {
      const double v = prev.value[i * n_prev + j];
      if (v < best) best = v, best_i = i;
    }
    if (best_i < 0) continue;
    const double t = prev.times[j];
    const Eigen::Vector3d p = prev.positions[j];
    const double speed = prev.chord[best_i * n_prev + j].norm() +
                         0.5 * acc_bound * prev.duration[best_i * n_prev + j];
    double duration = min_duration;
    for (int it = 0; it < 2; ++it) {
      const double d = (next.position(t + duration) - p).norm();
      duration = std::max(min_duration,
                          (-speed + std::sqrt(speed * speed + 2.0 * acc_bound * d)) / acc_bound);
    }
    earliest = std::min(earliest, t + duration);
  }
  return earliest;
}

}  // namespace

bool CrossingTimeSearchOptions::isValid(std::string* why) const {
  if (candidates_per_gate < 2 || candidates_per_gate > 200)
    return fail(why, "crossing_candidates must be in 2..200");
  if (!(window > 0.0) || !std::isfinite(window)) return fail(why, "crossing_window must be > 0");
  if (max_window_extensions < 0) return fail(why, "max_window_extensions must be >= 0");
  if (seeds < 1 || seeds > 16) return fail(why, "crossing_seeds must be in 1..16");
  if (!(seed_separation >= 0.0)) return fail(why, "seed_separation must be >= 0");
  if (!(acceleration_fraction > 0.0 && acceleration_fraction <= 1.0))
    return fail(why, "acceleration_fraction must be in (0, 1]");
  for (double w : {smoothness_weight, limit_weight})
    if (!(w >= 0.0) || !std::isfinite(w)) return fail(why, "crossing weights must be >= 0");
  if (!(min_motion >= 0.0)) return fail(why, "min_motion must be >= 0");
  if (!(replan_hysteresis >= 0.0)) return fail(why, "replan_hysteresis must be >= 0");
  return true;
}

const char* toString(CrossingSearchStatus status) {
  switch (status) {
    case CrossingSearchStatus::kSearched:
      return "searched";
    case CrossingSearchStatus::kStaticTargets:
      return "static_targets";
    case CrossingSearchStatus::kInvalidInput:
      return "invalid_input";
  }
  return "unknown";
}

double crossingTimeCost(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                        const RacingOptions& options, const std::vector<double>& times,
                        CrossingTimePlan* plan) {
  const int N = static_cast<int>(problem.gates.size());
  if (static_cast<int>(times.size()) != N || N == 0) return kInf;
  const Surrogate model(quadrotor, options);
  std::vector<Eigen::Vector3d> points(N), chords(N), accelerations(N);
  std::vector<double> durations(N);
  double t_prev = problem.start_time;
  Eigen::Vector3d p_prev = problem.start.col(0);
  double cost = 0.0;
  for (int n = 0; n < N; ++n) {
    durations[n] = times[n] - t_prev;
    if (!(durations[n] >= model.min_duration) || times[n] < problem.gates[n].earliest_crossing)
      return kInf;
    points[n] = problem.gates[n].center->position(times[n]);
    chords[n] = (points[n] - p_prev) / durations[n];
    cost += model.segment(chords[n], durations[n]);
    // Node before segment n: the start (n = 0) or gate n - 1.
    const Eigen::Vector3d u_in = n == 0 ? Eigen::Vector3d(problem.start.col(1)) : chords[n - 1];
    const double t_in = n == 0 ? 0.0 : durations[n - 1];
    Eigen::Vector3d a;
    cost += model.node(u_in, t_in, chords[n], durations[n], &a);
    if (n > 0) accelerations[n - 1] = a;
    if (n == N - 1) accelerations[n] = a;  // free tail: keep the last node's acceleration
    t_prev = times[n];
    p_prev = points[n];
  }
  if (plan) {
    plan->times = times;
    plan->positions = points;
    plan->accelerations = accelerations;
    plan->velocities.resize(N);
    for (int n = 0; n + 1 < N; ++n)  // second-order finite difference on an uneven grid
      plan->velocities[n] = (durations[n + 1] * chords[n] + durations[n] * chords[n + 1]) /
                            (durations[n] + durations[n + 1]);
    plan->velocities[N - 1] = chords[N - 1] + 0.5 * durations[N - 1] * accelerations[N - 1];
    plan->cost = cost;
  }
  return cost;
}

CrossingTimeResult searchCrossingTimes(const RacingProblem& problem,
                                       const core::QuadrotorParams& quadrotor,
                                       const RacingOptions& options,
                                       const std::vector<double>* reference_times) {
  const auto t_begin = std::chrono::steady_clock::now();
  CrossingTimeResult result;
  CrossingTimeSummary& summary = result.summary;
  const CrossingTimeSearchOptions& o = options.crossing_search;
  std::string why;
  const int N = static_cast<int>(problem.gates.size());
  auto finish = [&]() -> CrossingTimeResult& {
    summary.compute_ms = elapsedMs(t_begin);
    return result;
  };
  if (!o.isValid(&why) || !quadrotor.isValid(&why)) {
    summary.message = why;
    return finish();
  }
  if (N == 0 || !problem.start.allFinite() || !std::isfinite(problem.start_time)) {
    summary.message = N == 0 ? "no gates" : "start state is not finite";
    return finish();
  }
  for (const GateTarget& gate : problem.gates)
    if (!gate.center) {
      summary.message = "gate without a position function";
      return finish();
    }
  if (reference_times && static_cast<int>(reference_times->size()) != N) {
    summary.message = "reference_times must have one time per gate";
    return finish();
  }
  if (!anyTargetMoves(problem, o.min_motion)) {
    summary.status = CrossingSearchStatus::kStaticTargets;
    summary.message = "no target moves";
    return finish();
  }
  const Surrogate model(quadrotor, options);
  // Reachability bound: at most F + g of acceleration along the chord (thrust plus gravity).
  const double acc_bound = model.thrust_acc + model.gravity;
  const int K = o.candidates_per_gate;

  // The start as stage "-1": one candidate, chord velocity v_0 and zero duration.
  Stage start;
  start.times = {problem.start_time};
  start.positions = {problem.start.col(0)};
  start.value = {0.0};
  start.chord = {problem.start.col(1)};
  start.duration = {0.0};
  std::vector<Stage> stages(N);
  for (int n = 0; n < N; ++n) {
    const Stage& prev = n == 0 ? start : stages[n - 1];
    const int n_prev = static_cast<int>(prev.times.size());
    const int prev_count = n == 0 ? 1 : static_cast<int>(n == 1 ? 1 : stages[n - 2].times.size());
    const core::TimeFunction& motion = *problem.gates[n].center;
    // Never before the gate's earliest crossing (a motion not yet identified).
    const double earliest = problem.gates[n].earliest_crossing;
    double lo =
        std::max(windowStart(prev, prev_count, motion, acc_bound, model.min_duration), earliest);
    if (!std::isfinite(lo)) {
      summary.message = "gate " + std::to_string(n) + " cannot be reached";
      return finish();
    }
    Stage& stage = stages[n];
    for (int extension = 0;; ++extension) {
      stage.times.clear();
      for (int k = 0; k < K; ++k) stage.times.push_back(lo + o.window * k / (K - 1));
      stage.window_size = K;
      if (reference_times) stage.times.push_back((*reference_times)[n]);
      const int n_this = static_cast<int>(stage.times.size());
      stage.positions.resize(n_this);
      for (int j = 0; j < n_this; ++j) stage.positions[j] = motion.position(stage.times[j]);
      stage.value.assign(n_prev * n_this, kInf);
      stage.back.assign(n_prev * n_this, -1);
      stage.chord.assign(n_prev * n_this, Eigen::Vector3d::Zero());
      stage.duration.assign(n_prev * n_this, 0.0);
      for (int j = 0; j < n_prev; ++j) {
        for (int k = 0; k < n_this; ++k) {
          const double duration = stage.times[k] - prev.times[j];
          if (!(duration >= model.min_duration) || stage.times[k] < earliest) continue;
          const Eigen::Vector3d u = (stage.positions[k] - prev.positions[j]) / duration;
          const int jk = j * n_this + k;
          stage.chord[jk] = u;
          stage.duration[jk] = duration;
          const double segment = model.segment(u, duration);
          double best = kInf;
          int best_i = -1;
          for (int i = 0; i < prev_count; ++i) {
            const int ij = i * n_prev + j;
            const double v = prev.value[ij];
            if (!(v < kInf)) continue;
            const double total = v + model.node(prev.chord[ij], prev.duration[ij], u, duration);
            ++summary.evaluations;
            if (total < best) best = total, best_i = i;
          }
          stage.value[jk] = best_i >= 0 ? best + segment : kInf;
          stage.back[jk] = best_i;
        }
      }
      // Where the best cost-to-come ends: in the last uniform candidate, the window was too
      // early (everything before it is too fast for the surrogate): shift it on.
      double best = kInf;
      int best_k = -1;
      for (int jk = 0; jk < n_prev * n_this; ++jk)
        if (stage.value[jk] < best) best = stage.value[jk], best_k = jk % n_this;
      if (best_k != K - 1 || extension >= o.max_window_extensions) break;
      lo += 0.75 * o.window;
      ++summary.window_extensions;
    }
    summary.candidates += static_cast<int>(stage.times.size());
  }

  // Final states, best first; backtrack and keep schedules that differ by > seed_separation.
  const Stage& last = stages[N - 1];
  const int n_last = static_cast<int>(last.times.size());
  const int n_before = N == 1 ? 1 : static_cast<int>(stages[N - 2].times.size());
  std::vector<int> order;
  for (int s = 0; s < n_before * n_last; ++s)
    if (last.value[s] < kInf) order.push_back(s);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return last.value[a] < last.value[b]; });
  for (int s : order) {
    if (static_cast<int>(result.plans.size()) >= o.seeds) break;
    std::vector<double> times(N);
    int j = s / n_last, k = s % n_last;
    for (int n = N - 1; n >= 0; --n) {
      times[n] = stages[n].times[k];
      const int n_this = static_cast<int>(stages[n].times.size());
      const int i = stages[n].back[j * n_this + k];
      k = j;
      j = i;
    }
    bool distinct = true;
    for (const CrossingTimePlan& kept : result.plans) {
      double gap = 0.0;
      for (int n = 0; n < N; ++n) gap = std::max(gap, std::abs(kept.times[n] - times[n]));
      distinct = distinct && gap > o.seed_separation;
    }
    if (!distinct) continue;
    CrossingTimePlan plan;
    crossingTimeCost(problem, quadrotor, options, times, &plan);
    result.plans.push_back(std::move(plan));
  }
  if (result.plans.empty()) {
    summary.message = "no schedule found";
    return finish();
  }
  summary.status = CrossingSearchStatus::kSearched;
  summary.best_cost = result.plans.front().cost;
  if (reference_times)
    summary.reference_cost = crossingTimeCost(problem, quadrotor, options, *reference_times);
  std::ostringstream message;
  message << "searched " << summary.candidates << " crossing times, surrogate " << summary.best_cost
          << " s";
  summary.message = message.str();
  return finish();
}

RacingSolution seedFromCrossingTimes(const RacingProblem& problem, const CrossingTimePlan& plan,
                                     int pieces_per_segment) {
  const int N = static_cast<int>(plan.times.size());
  const int M = pieces_per_segment;
  RacingSolution s;
  Eigen::Vector3d p0 = problem.start.col(0), v0 = problem.start.col(1), a0 = problem.start.col(2);
  double t0 = problem.start_time;
  for (int n = 0; n < N; ++n) {
    const double T = plan.times[n] - t0;
    const Eigen::Vector3d &p1 = plan.positions[n], &v1 = plan.velocities[n],
                          &a1 = plan.accelerations[n];
    Eigen::Matrix3Xd q(3, std::max(0, M - 1));
    for (int i = 1; i < M; ++i) {
      // Quintic Hermite basis on s in [0, 1] (position, velocity, acceleration at both ends).
      const double x = static_cast<double>(i) / M, x2 = x * x, x3 = x2 * x, x4 = x3 * x,
                   x5 = x4 * x;
      const double h_p0 = 1 - 10 * x3 + 15 * x4 - 6 * x5, h_p1 = 10 * x3 - 15 * x4 + 6 * x5;
      const double h_v0 = x - 6 * x3 + 8 * x4 - 3 * x5, h_v1 = -4 * x3 + 7 * x4 - 3 * x5;
      const double h_a0 = 0.5 * (x2 - 3 * x3 + 3 * x4 - x5), h_a1 = 0.5 * (x3 - 2 * x4 + x5);
      q.col(i - 1) =
          h_p0 * p0 + h_p1 * p1 + T * (h_v0 * v0 + h_v1 * v1) + T * T * (h_a0 * a0 + h_a1 * a1);
    }
    s.durations.push_back(T);
    s.waypoints.push_back(q);
    s.velocities.push_back(v1);
    s.accelerations.push_back(a1);
    s.gate_points.push_back(p1);
    s.gate_offsets.push_back(Eigen::Vector2d::Zero());
    p0 = p1;
    v0 = v1;
    a0 = a1;
    t0 = plan.times[n];
  }
  return s;
}

namespace {

constexpr double kFractionStep = 0.8;
constexpr int kMaxFractionSteps = 12;  // 0.6 * 0.8^11 = 0.05
// Replans try at most this many fractions from their hint (a replan whose seed passes at none
// keeps its warm start: the descent to the bottom costs ~30 us CPU per step).
constexpr int kReplanFractionSteps = 3;

/// The optimiser's own test of an initial guess (RacingOptimizer::solve slows a guess down
/// while it fails it): the penalties do not outweigh energy + time.
bool penaltiesAcceptable(RacingCost* cost, const RacingSolution& seed) {
  std::vector<double> x = cost->pack(seed);
  double value = 0.0;
  if (!cost->evaluate(x.data(), &value, nullptr)) return false;
  RacingSummary breakdown;
  cost->fillBreakdown(&breakdown);
  double penalties = 0.0;
  for (const auto& term : breakdown.penalty_costs) penalties += term.second;
  return penalties <= breakdown.energy + breakdown.time_cost;
}

struct SearchedSeed {
  CrossingTimePlan plan;
  RacingSolution seed;
  CrossingTimeSummary summary;
  double acceleration_fraction = 0.0;
};

/// Searches with acceleration_fraction, then with it lowered by kFractionStep, until a seed
/// passes penaltiesAcceptable (slowing a seed down uniformly, as the optimiser would, moves
/// every crossing to another phase of its gate; searching again at a lower acceleration keeps
/// the crossings where the gates are). Then up to `count` seeds, from successively lower
/// fractions, that differ by more than seed_separation. Empty when the search is skipped.
std::vector<SearchedSeed> searchSeeds(const RacingProblem& problem,
                                      const core::QuadrotorParams& quadrotor,
                                      const RacingOptions& options, int count,
                                      const std::vector<double>* reference_times,
                                      CrossingTimeSummary* last_summary, double start_fraction,
                                      int max_steps) {
  std::vector<SearchedSeed> out;
  RacingCost cost(problem, quadrotor, options);  // one for every seed test
  RacingOptions o = options;
  o.crossing_search.seeds = 1;
  if (start_fraction > 0.0 && start_fraction < o.crossing_search.acceleration_fraction)
    o.crossing_search.acceleration_fraction = start_fraction;
  for (int step = 0; step < max_steps && static_cast<int>(out.size()) < count; ++step) {
    const CrossingTimeResult search = searchCrossingTimes(problem, quadrotor, o, reference_times);
    if (last_summary) *last_summary = search.summary;
    if (search.plans.empty()) break;
    SearchedSeed s;
    s.plan = search.plans.front();
    s.summary = search.summary;
    s.acceleration_fraction = o.crossing_search.acceleration_fraction;
    o.crossing_search.acceleration_fraction *= kFractionStep;
    s.seed = seedFromCrossingTimes(problem, s.plan, options.pieces_per_segment);
    if (out.empty() && !penaltiesAcceptable(&cost, s.seed)) continue;
    bool distinct = true;
    for (const SearchedSeed& kept : out) {
      double gap = 0.0;
      for (std::size_t n = 0; n < kept.plan.times.size(); ++n)
        gap = std::max(gap, std::abs(kept.plan.times[n] - s.plan.times[n]));
      distinct = distinct && gap > options.crossing_search.seed_separation;
    }
    if (distinct) out.push_back(std::move(s));
  }
  return out;
}

}  // namespace

bool solveFromCrossingTimeSearch(const RacingOptimizer& optimizer, const RacingProblem& problem,
                                 RacingResult* result) {
  const auto t_begin = std::chrono::steady_clock::now();
  const RacingOptions& options = optimizer.options();
  if (!options.crossing_search.enabled) return false;
  const std::vector<SearchedSeed> seeds =
      searchSeeds(problem, optimizer.quadrotor(), options, options.crossing_search.seeds, nullptr,
                  nullptr, 0.0, kMaxFractionSteps);
  if (seeds.empty()) return false;
  const double search_ms = elapsedMs(t_begin);
  RacingResult best;
  int iterations = 0, evaluations = 0, chosen = -1;
  // Candidates: each searched seed, then the plain initial guess (the solve without the
  // search), so the result is never costlier than without it.
  for (std::size_t k = 0; k <= seeds.size(); ++k) {
    RacingResult r;
    if (k < seeds.size()) {
      r = optimizer.solve(problem, &seeds[k].seed);
    } else {
      RacingOptions plain = options;
      plain.crossing_search.enabled = false;
      r = RacingOptimizer(optimizer.quadrotor(), plain).solve(problem);
    }
    iterations += r.summary.iterations;
    evaluations += r.summary.evaluations;
    const bool better =
        chosen < 0 || (r.summary.usable && !best.summary.usable) ||
        (r.summary.usable == best.summary.usable && r.summary.cost < best.summary.cost);
    if (better) {
      best = std::move(r);
      chosen = static_cast<int>(k);
    }
  }
  std::ostringstream message;
  message << "crossing-time search (" << search_ms << " ms, " << seeds.size() << " seeds): ";
  if (chosen < static_cast<int>(seeds.size()))
    message << "seed " << chosen + 1 << " (acceleration fraction "
            << seeds[chosen].acceleration_fraction << ", surrogate lap " << seeds[chosen].plan.cost
            << " s)";
  else
    message << "the plain initial guess";
  message << "; " << best.summary.message;
  best.summary.message = message.str();
  best.summary.iterations = iterations;
  best.summary.evaluations = evaluations;
  *result = std::move(best);
  return true;
}

bool retimeWithCrossingTimeSearch(const RacingProblem& problem,
                                  const core::QuadrotorParams& quadrotor,
                                  const RacingOptions& options, RacingSolution* base,
                                  CrossingTimeSummary* summary, double* fraction_hint) {
  if (!options.crossing_search.enabled || !base || base->durations.size() != problem.gates.size())
    return false;
  std::vector<double> times;
  double t = problem.start_time;
  for (double d : base->durations) times.push_back(t += d);
  // Start one step above the fraction that passed last time (the seed test rarely changes
  // between replans 100 ms apart), instead of descending from the top every time.
  const double start = fraction_hint && *fraction_hint > 0.0 ? *fraction_hint / kFractionStep : 0.0;
  const std::vector<SearchedSeed> seeds =
      searchSeeds(problem, quadrotor, options, 1, &times, summary, start,
                  start > 0.0 ? kReplanFractionSteps : kMaxFractionSteps);
  if (seeds.empty()) return false;
  const SearchedSeed& s = seeds.front();
  if (fraction_hint) *fraction_hint = s.acceleration_fraction;
  if (summary) *summary = s.summary;
  if (!(s.plan.cost < s.summary.reference_cost - options.crossing_search.replan_hysteresis))
    return false;
  *base = s.seed;
  return true;
}

}  // namespace racer::planning
