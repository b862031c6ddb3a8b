#include "racer/harness/planner_experiments.h"

#include <cmath>
#include <numeric>

#include "racer/planning/flatness.h"
#include "racer/planning/penalties.h"
#include "racer/planning/track_problem.h"

namespace racer::harness {
namespace {

using planning::GateTarget;
using planning::RacingOptions;
using planning::RacingProblem;

core::TimeFunctionPtr staticAt(const Eigen::Vector3d& p) {
  return std::make_shared<core::StaticMotion>(p);
}

// One replan from the global plan's state at t.
planning::ReplanInput inputAlong(const core::PiecewisePolynomial& global, double t, int next) {
  planning::ReplanInput input;
  input.state << global.position(t), global.velocity(t), global.acceleration(t);
  input.time = t;
  input.next_sequence_index = next;
  return input;
}

ReplanSample sampleOf(const planning::ReplanInput& input, const planning::ReplanOutcome& outcome) {
  ReplanSample s;
  s.t = input.time;
  s.next_gate = input.next_sequence_index;
  s.accepted = outcome.accepted;
  s.compute_ms = outcome.compute_ms;
  s.iterations = outcome.best.summary.iterations;
  if (!outcome.accepted) s.reject_reason = outcome.reason;
  return s;
}

}  // namespace

RacingOptions paperExperimentOptions() {
  RacingOptions o;
  o.samples_per_piece = 16;
  o.limit_margin = 0.97;
  o.max_iterations = 400;
  o.function_tolerance = 1e-10;
  return o;
}

std::vector<double> ReplanSeries::computeMs() const {
  std::vector<double> ms;
  for (const ReplanSample& s : samples) ms.push_back(s.compute_ms);
  return ms;
}

std::vector<GatesRow> hardVersusSoftGates(const core::QuadrotorParams& quadrotor) {
  RacingProblem problem;
  problem.start.col(0) = Eigen::Vector3d(0, 0, 1.5);
  const Eigen::Vector3d centres[5] = {
      {6, 2, 1.5}, {12, -2, 2.0}, {18, 0, 1.5}, {24, 2, 2.5}, {30, -1, 1.5}};
  for (int n = 0; n < 5; ++n) {
    GateTarget g;
    g.center = n == 2 ? std::make_shared<core::BackAndForthMotion>(
                            centres[n], Eigen::Vector3d::UnitY(), 1.0, 2.0, 0.0)
                      : staticAt(centres[n]);
    g.normal = Eigen::Vector3d::UnitX();
    problem.gates.push_back(g);
  }
  std::vector<GatesRow> rows;
  auto run = [&](planning::GateConstraintMode mode, double rho, double lambda) {
    RacingOptions o = paperExperimentOptions();
    o.pieces_per_segment = 4;
    o.time_weight = rho;
    o.gate_constraint = mode;
    o.soft_gate_weight = lambda;
    o.max_iterations = 500;
    o.initial_speed_factors = {0.6, 0.8, 1.0, 1.3, 1.7};  // crossing phase of the moving gate
    const planning::RacingResult r = planning::RacingOptimizer(quadrotor, o).solve(problem);
    const std::vector<double>& e = r.summary.gate_errors;
    GatesRow row;
    row.mode = mode;
    row.rho = rho;
    row.lambda_gate = lambda;
    row.mean_gate_error = e.empty() ? 0.0 : std::accumulate(e.begin(), e.end(), 0.0) / e.size();
    row.flight_time = r.summary.total_time;
    row.compute_ms = r.summary.compute_ms;
    row.usable = r.summary.usable;
    rows.push_back(row);
  };
  for (double rho : {1e3, 1e4, 1e5}) {
    run(planning::GateConstraintMode::kHard, rho, 0.0);
    for (double lambda : {1e2, 1e3, 1e4}) run(planning::GateConstraintMode::kSoft, rho, lambda);
  }
  return rows;
}

planning::ReplanOutcome topologies(const core::QuadrotorParams& quadrotor) {
  planning::ReplanInput input;
  input.state.col(0) = Eigen::Vector3d(0, 0, 2);
  input.gates.push_back({staticAt({5, 0, 2}), Eigen::Vector3d::UnitX(), std::nullopt, {}});
  input.gates.push_back({staticAt({15, 0, 2}), Eigen::Vector3d::UnitX(), std::nullopt, {}});
  planning::ObstaclePrediction obstacle;
  obstacle.motion = std::make_shared<core::SinusoidMotion>(Eigen::Vector3d(10, 0, 2),
                                                           Eigen::Vector3d::UnitY(), 1.0, 4.0, 0.0);
  obstacle.shape = Eigen::Vector3d(1 / 1.0, 1 / 2.25, 1 / 1.0).asDiagonal();  // 1 x 1.5 x 1 m
  obstacle.min_semi_axis = 1.0;
  input.obstacles = {obstacle};
  planning::ReplannerOptions options;
  options.racing = paperExperimentOptions();
  options.racing.max_iterations = 500;
  planning::Replanner replanner(quadrotor, options);
  return replanner.replan(input);
}

double chosenLength(const planning::ReplanOutcome& outcome) {
  for (const planning::TopologyCandidate& c : outcome.candidates)
    if (c.name == outcome.reason) return c.length;
  return 0.0;
}

ReplanExperiment replanAlongFlight(const core::Track& track, const core::QuadrotorParams& quadrotor,
                                   const RacingOptions& global_options,
                                   const planning::ReplannerOptions& replanner_options,
                                   int horizon) {
  constexpr double kReplanEvery = 0.1;  // s
  constexpr double kBankRad = 0.52;     // 30 degrees
  ReplanExperiment out;
  planning::BoundaryState start = planning::BoundaryState::Zero();
  start.col(0) = track.start_position;
  const auto problem =
      planning::trackProblem(track, start, 0.0, 0, static_cast<int>(track.sequence.size()));
  const planning::RacingResult global =
      planning::RacingOptimizer(quadrotor, global_options).solve(problem);
  out.global_lap = global.summary.total_time;
  out.global_ms = global.summary.compute_ms;
  if (!global.summary.usable || track.gates.size() < 2) {
    out.message = "global plan failed: " + global.summary.message;
    return out;
  }
  const std::vector<double>& gate_times = global.summary.gate_times;
  for (const bool gap : {false, true}) {
    core::Track variant = track;
    if (gap)  // G2 crossed banked (a tilted narrow gap)
      variant.gates[1].attitude =
          core::GateAttitude{Eigen::Vector3d(0.0, std::sin(kBankRad), std::cos(kBankRad)), 0.15};
    planning::Replanner replanner(quadrotor, replanner_options);
    replanner.setReference(global.trajectory, gate_times);
    ReplanSeries series;
    series.variant = gap ? "gap" : "no_gap";
    for (double t = 0.0; t < global.summary.total_time - 0.3; t += kReplanEvery) {
      int next = 0;
      while (next < static_cast<int>(gate_times.size()) && gate_times[next] <= t + 1e-3) ++next;
      if (next >= static_cast<int>(variant.sequence.size())) break;
      planning::ReplanInput input = inputAlong(global.trajectory, t, next);
      const auto local = planning::trackProblem(variant, input.state, t, next, horizon);
      input.gates = local.gates;
      input.obstacles = local.obstacles;
      const planning::ReplanOutcome outcome = replanner.replan(input);
      series.samples.push_back(sampleOf(input, outcome));
      series.accepted += outcome.accepted;
    }
    out.series.push_back(std::move(series));
  }
  out.ok = true;
  return out;
}

ReplanExperiment narrowGap(const core::QuadrotorParams& quadrotor, RacingOptions global_options,
                           planning::ReplannerOptions replanner_options) {
  constexpr double kRollDeg = 75.0;       // wanted roll at the slot
  constexpr double kRollSlackDeg = 10.0;  // allowed deviation of z_b from z_des
  constexpr double kSlotFraction = 0.45;  // slot width / span: needs roll >= acos(0.45) = 63 deg
  constexpr double kReplanEvery = 0.05;   // s
  // G_g is cubic in the violation of a small tolerance (here 0.03): a violation of 0.01 costs
  // 1e-6 * lambda_g, so lambda_g must be far above rho for the slot to shape the plan.
  constexpr double kGapWeight = 1e12;
  ReplanExperiment out;
  out.span = 2.0 * quadrotor.arm_length;  // motor to motor, m
  out.slot = kSlotFraction * out.span;
  const double roll = kRollDeg * M_PI / 180.0;
  const Eigen::Vector3d slot_across = Eigen::Vector3d::UnitY();  // narrow direction
  const core::GateAttitude attitude{Eigen::Vector3d(0.0, std::sin(roll), std::cos(roll)),
                                    2.0 * (1.0 - std::cos(kRollSlackDeg * M_PI / 180.0))};
  const Eigen::Vector3d centres[4] = {{5, 0, 2}, {11, 0, 2.5}, {17, 0, 2}, {23, 1, 2}};
  auto targets = [&](bool with_gap) {
    std::vector<GateTarget> gates;
    for (int n = 0; n < 4; ++n) {
      GateTarget g{staticAt(centres[n]), Eigen::Vector3d::UnitX(), std::nullopt, {}};
      if (n == 1 && with_gap) g.attitude = attitude;
      gates.push_back(g);
    }
    return gates;
  };
  global_options.gap_weight = kGapWeight;
  replanner_options.racing.gap_weight = kGapWeight;
  RacingProblem problem;
  problem.start.col(0) = Eigen::Vector3d(0, 0, 2);
  problem.gates = targets(true);
  const planning::RacingResult global =
      planning::RacingOptimizer(quadrotor, global_options).solve(problem);
  out.global_lap = global.summary.total_time;
  out.global_ms = global.summary.compute_ms;
  if (!global.summary.usable) {
    out.message = "gap global plan failed: " + global.summary.message;
    return out;
  }
  // Lateral extent of the drone in the slot: span * sqrt(1 - (z_b . across)^2).
  planning::FlatnessMap map(quadrotor);  // forward() keeps the point for reverse mode
  auto extentAt = [&](const core::PiecewisePolynomial& traj, double t) {
    double thrust;
    Eigen::Vector4d quat;
    map.forward(traj.velocity(t), traj.acceleration(t), traj.jerk(t), 0.0, 0.0, &thrust, &quat,
                nullptr);
    const double c = planning::bodyZAxis(quat).dot(slot_across);
    return out.span * std::sqrt(std::max(0.0, 1.0 - c * c));
  };
  const std::vector<double>& gate_times = global.summary.gate_times;
  out.global_extent_in_slot = extentAt(global.trajectory, gate_times[1]);
  for (const bool with_gap : {true, false}) {
    planning::Replanner replanner(quadrotor, replanner_options);
    replanner.setReference(global.trajectory, gate_times);
    ReplanSeries series;
    series.variant = with_gap ? "se3_gap" : "no_constraint";
    const std::vector<GateTarget> gates = targets(with_gap);
    for (double t = 0.0; t < gate_times[1] - 0.1; t += kReplanEvery) {
      planning::ReplanInput input = inputAlong(global.trajectory, t, t < gate_times[0] ? 0 : 1);
      input.gates.assign(gates.begin() + input.next_sequence_index, gates.end());
      const planning::ReplanOutcome outcome = replanner.replan(input);
      ReplanSample sample = sampleOf(input, outcome);
      if (outcome.accepted) {
        sample.extent_in_slot = extentAt(outcome.best.trajectory,
                                         outcome.best.summary.gate_times[1 - sample.next_gate]);
        series.fit_slot += sample.extent_in_slot <= out.slot;
      }
      series.accepted += outcome.accepted;
      series.samples.push_back(std::move(sample));
    }
    out.series.push_back(std::move(series));
  }
  out.ok = true;
  return out;
}

}  // namespace racer::harness
