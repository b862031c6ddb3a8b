// `racer plan PROBLEM.yaml`: plan through a track's gate sequence (docs/ARCHITECTURE.md,
// Interfaces).
#include <cmath>

#include "racer/apps/command.h"
#include "racer/apps/json_commands.h"
#include "racer/apps/plan_json.h"
#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/planning/replanner.h"
#include "racer/planning/track_problem.h"

namespace racer::apps {

nlohmann::json finiteOrNull(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}

nlohmann::json trajectoryJson(const core::PiecewisePolynomial& trajectory) {
  nlohmann::json pieces = nlohmann::json::array();
  for (const auto& piece : trajectory.pieces()) {
    nlohmann::json axes = nlohmann::json::array();
    for (int axis = 0; axis < 3; ++axis) {
      std::vector<double> c(piece.coeffs.cols());
      for (int k = 0; k < piece.coeffs.cols(); ++k) c[k] = piece.coeffs(axis, k);
      axes.push_back(c);
    }
    pieces.push_back({{"duration", piece.duration}, {"coeffs", axes}});
  }
  return {{"start_time", trajectory.startTime()}, {"pieces", pieces}};
}

namespace {

const char* gateConstraintName(planning::GateConstraintMode mode) {
  switch (mode) {
    case planning::GateConstraintMode::kHard:
      return "hard";
    case planning::GateConstraintMode::kSoft:
      return "soft";
    case planning::GateConstraintMode::kOpening:
      return "opening";
  }
  return "unknown";
}

}  // namespace

nlohmann::json planJson(const YamlField& root, const std::string& config_dir) {
  const core::Track track = loadTrack(root["track"].asFilePath());
  const std::string quadrotor_file = root["quadrotor"].asFilePath();
  const core::QuadrotorParams quadrotor = loadQuadrotor(quadrotor_file);
  // A quadrotor that cannot hover can fly no plan: bad input, not "no plan found".
  if (!(quadrotor.thrust_max > quadrotor.mass * quadrotor.gravity))
    YamlField::loadFile(quadrotor_file)["thrust_max"].fail(
        "must exceed mass * gravity = " + std::to_string(quadrotor.mass * quadrotor.gravity) +
        " N (cannot hover)");
  PlannerConfig config = loadPlannerConfig(config_dir + "/planner.yaml");
  if (auto planner = root.optional("planner")) applyPlannerConfig(*planner, &config);

  const YamlField start = root["start"];
  planning::BoundaryState state = planning::BoundaryState::Zero();
  state.col(0) = start.has("position") ? start["position"].asVector3() : track.start_position;
  state.col(1) = start.has("velocity")   ? start["velocity"].asVector3()
                 : start.has("position") ? Eigen::Vector3d::Zero()
                                         : track.start_velocity;
  if (start.has("acceleration")) state.col(2) = start["acceleration"].asVector3();
  const double start_time = start.doubleOr("time", 0.0);
  const int next_gate = start.intOr("next_gate", 0);
  const int sequence_length = static_cast<int>(track.sequence.size());
  if (next_gate < 0 || next_gate >= sequence_length)
    start["next_gate"].fail("must be in 0.." + std::to_string(sequence_length - 1));

  // Coincident consecutive targets cannot be crossed in order by one segment each.
  for (int k = next_gate; k + 1 < sequence_length; ++k) {
    const core::Gate& a = track.sequenceGate(k);
    const core::Gate& b = track.sequenceGate(k + 1);
    if (!a.isMoving() && !b.isMoving() && (a.center - b.center).norm() < 1e-6)
      root["track"].fail("gates '" + a.id + "' and '" + b.id +
                         "' follow each other at the same position (infeasible sequence)");
  }

  const bool global = config.horizon <= 0;
  const planning::RacingProblem problem = planning::trackProblem(
      track, state, start_time, next_gate, global ? sequence_length : config.horizon, global);
  nlohmann::json out;
  planning::RacingResult result;
  std::vector<planning::TopologyCandidate> candidates;
  if (global) {
    const planning::RacingOptimizer optimizer(quadrotor, config.global);
    result = optimizer.solve(problem);
    candidates.push_back({"direct", result.summary.usable, result.summary.total_time,
                          result.summary.compute_ms, result.summary.path_length,
                          result.summary.message});
  } else {
    planning::Replanner replanner(quadrotor, config.replanner);
    planning::ReplanInput input;
    input.state = state;
    input.time = start_time;
    input.gates = problem.gates;
    input.obstacles = problem.obstacles;
    input.next_sequence_index = next_gate;
    planning::ReplanOutcome outcome = replanner.replan(input);
    result = std::move(outcome.best);
    candidates = outcome.candidates;
    result.summary.compute_ms = outcome.compute_ms;
  }
  const planning::RacingSummary& s = result.summary;
  out["status"] = s.usable ? "ok" : planning::toString(s.termination);
  out["message"] = s.message;
  out["total_time"] = s.total_time;
  out["compute_ms"] = s.compute_ms;
  out["iterations"] = s.iterations;
  out["gate_times"] = s.gate_times;
  out["gate_errors"] = s.gate_errors;
  out["gate_constraint"] = config.horizon <= 0
                               ? gateConstraintName(config.global.gate_constraint)
                               : gateConstraintName(config.replanner.racing.gate_constraint);
  out["gate_offsets"] = s.gate_offsets;
  out["gate_body_rate_jumps"] = s.gate_body_rate_jumps;
  out["max_gate_body_rate_jump"] = s.max_gate_body_rate_jump;
  out["path_length"] = s.path_length;
  out["straight_line_length"] = s.straight_line_length;
  out["max_thrust"] = s.stats.max_thrust;
  out["min_thrust"] = finiteOrNull(s.stats.min_thrust);
  out["max_body_rate"] = s.stats.max_body_rate;
  out["max_speed"] = s.stats.max_speed;
  out["min_obstacle_clearance"] = finiteOrNull(s.stats.min_obstacle_clearance);
  nlohmann::json costs = {{"energy", s.energy}, {"time", s.time_cost}};
  for (const auto& [name, value] : s.penalty_costs) costs[name] = value;
  if (s.soft_gate_cost > 0.0) costs["soft_gate"] = s.soft_gate_cost;
  if (s.jerk_continuity_cost > 0.0) costs["jerk_continuity"] = s.jerk_continuity_cost;
  out["cost"] = costs;
  out["trajectory"] =
      result.trajectory.empty() ? nlohmann::json(nullptr) : trajectoryJson(result.trajectory);
  nlohmann::json topologies = nlohmann::json::array();
  for (const auto& c : candidates)
    topologies.push_back({{"name", c.name},
                          {"usable", c.usable},
                          {"total_time", c.total_time},
                          {"compute_ms", c.compute_ms},
                          {"length", c.length}});
  out["topologies"] = topologies;
  return out;
}

void registerPlanCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("plan", "plan through a track's gate sequence");
  auto file = std::make_shared<std::string>();
  auto config_dir = std::make_shared<std::string>(defaultConfigDir());
  sub->add_option("PROBLEM", *file, "planning problem YAML (track, quadrotor, planner, start)")
      ->required();
  sub->add_option("--config-dir", *config_dir, "directory holding planner.yaml");
  sub->callback([file, config_dir] {
    bool usable = false;
    runJsonCommand([file, config_dir, &usable] {
      nlohmann::json out = planJson(YamlField::loadFile(*file), *config_dir);
      usable = out["status"] == "ok";
      return out;
    });
    // Valid input without a usable plan: exit 1, the JSON status and message say why.
    if (commandExitCode() == 0 && !usable) setCommandExitCode(1);
  });
}

}  // namespace racer::apps
