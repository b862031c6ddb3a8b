// `racer experiment gates|topologies|replan [--out DIR]`: the paper's planner experiments
// (§V-A.2 hard vs soft gates, §V-A.3 topologies, replan latency over a flight). Each prints a
// table on stderr, writes DIR/<name>.csv and prints a JSON summary on stdout.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <numeric>

#include "racer/apps/command.h"
#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/planning/replanner.h"
#include "racer/planning/track_problem.h"

namespace racer::apps {
namespace {

using planning::BoundaryState;
using planning::GateTarget;
using planning::RacingOptions;
using planning::RacingProblem;

std::shared_ptr<core::TimeFunction> staticAt(const Eigen::Vector3d& p) {
  return std::make_shared<core::StaticMotion>(p);
}

/// Percentile of a sample (nearest rank on the sorted copy).
double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  return v[k];
}

nlohmann::json stats(const std::vector<double>& v) {
  return {{"count", v.size()},
          {"median", percentile(v, 0.5)},
          {"p95", percentile(v, 0.95)},
          {"max", v.empty() ? 0.0 : *std::max_element(v.begin(), v.end())}};
}

std::ofstream openCsv(const std::string& dir, const std::string& name) {
  std::filesystem::create_directories(dir);
  std::ofstream out(dir + "/" + name + ".csv");
  if (!out) throw InputError(dir + "/" + name + ".csv: cannot write");
  return out;
}

/// Settings the gates and topologies experiments were measured with (README tables): finer
/// constraint sampling, 97 % of the limits, converged to 1e-10.
RacingOptions paperExperimentOptions() {
  RacingOptions o;
  o.samples_per_piece = 16;
  o.limit_margin = 0.97;
  o.max_iterations = 400;
  o.function_tolerance = 1e-10;
  return o;
}

core::QuadrotorParams loadDefaultQuadrotor(const std::string& config_dir) {
  return loadQuadrotor(config_dir + "/quadrotors/split_s_quadrotor.yaml");
}

// (a) Hard vs soft gates (paper §V-A.2): 5 gates, the third moving 2 m/s back and forth.
nlohmann::json gatesExperiment(const std::string& config_dir, const std::string& out_dir) {
  const core::QuadrotorParams quadrotor = loadDefaultQuadrotor(config_dir);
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
  std::ofstream csv = openCsv(out_dir, "gates");
  csv << "mode,rho,lambda_gate,mean_gate_error_m,flight_time_s,usable,compute_ms\n";
  std::cerr << "mode   rho      lambda_gate  mean_err[m]  time[s]\n";
  nlohmann::json rows = nlohmann::json::array();
  auto run = [&](planning::GateConstraintMode mode, double rho, double lambda) {
    RacingOptions o = paperExperimentOptions();
    o.pieces_per_segment = 4;
    o.time_weight = rho;
    o.gate_constraint = mode;
    o.soft_gate_weight = lambda;
    o.max_iterations = 500;
    o.initial_speed_factors = {0.6, 0.8, 1.0, 1.3, 1.7};  // crossing phase of the moving gate
    const auto r = planning::RacingOptimizer(quadrotor, o).solve(problem);
    const auto& e = r.summary.gate_errors;
    const double mean = e.empty() ? 0.0 : std::accumulate(e.begin(), e.end(), 0.0) / e.size();
    const char* name = mode == planning::GateConstraintMode::kHard ? "hard" : "soft";
    csv << name << "," << rho << "," << lambda << "," << mean << "," << r.summary.total_time << ","
        << r.summary.usable << "," << r.summary.compute_ms << "\n";
    std::cerr << std::left << std::setw(7) << name << std::setw(9) << rho << std::setw(13)
              << (mode == planning::GateConstraintMode::kHard ? 0.0 : lambda) << std::setw(13)
              << mean << r.summary.total_time << "\n";
    rows.push_back({{"mode", name},
                    {"rho", rho},
                    {"lambda_gate", lambda},
                    {"mean_gate_error", mean},
                    {"flight_time", r.summary.total_time},
                    {"usable", r.summary.usable}});
  };
  for (double rho : {1e3, 1e4, 1e5}) {
    run(planning::GateConstraintMode::kHard, rho, 0.0);
    for (double lambda : {1e2, 1e3, 1e4}) run(planning::GateConstraintMode::kSoft, rho, lambda);
  }
  return {{"experiment", "gates"}, {"rows", rows}};
}

// (b) Topologies (paper §V-A.3): start, two gates, an ellipsoid moving between them.
nlohmann::json topologiesExperiment(const std::string& config_dir, const std::string& out_dir) {
  const core::QuadrotorParams quadrotor = loadDefaultQuadrotor(config_dir);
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
  const planning::ReplanOutcome outcome = replanner.replan(input);
  std::ofstream csv = openCsv(out_dir, "topologies");
  csv << "topology,usable,execution_time_s,length_m,compute_ms\n";
  std::cerr << "topology  usable  time[s]  length[m] compute[ms]\n";
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& c : outcome.candidates) {
    csv << c.name << "," << c.usable << "," << c.total_time << "," << c.length << ","
        << c.compute_ms << "\n";
    std::cerr << std::left << std::setw(10) << c.name << std::setw(8) << c.usable << std::setw(9)
              << c.total_time << std::setw(10) << c.length << c.compute_ms << "\n";
    rows.push_back({{"name", c.name},
                    {"usable", c.usable},
                    {"total_time", c.total_time},
                    {"length", c.length}});
  }
  double length = 0.0;
  for (const auto& c : outcome.candidates)
    if (c.name == outcome.reason) length = c.length;
  std::cerr << "chosen: " << outcome.reason << " (" << outcome.best.summary.total_time << " s, "
            << length << " m)\n";
  return {{"experiment", "topologies"},
          {"candidates", rows},
          {"chosen", outcome.reason},
          {"chosen_length", length},
          {"accepted", outcome.accepted}};
}

// (c) Replan latency along a whole Split-S flight (global plan sampled at 10 Hz), with and
// without an SE(3) narrow-gap constraint on one gate.
nlohmann::json replanExperiment(const std::string& config_dir, const std::string& out_dir) {
  core::Track track = loadTrack(config_dir + "/tracks/split_s.yaml");
  const core::QuadrotorParams quadrotor = loadDefaultQuadrotor(config_dir);
  PlannerConfig config = loadPlannerConfig(config_dir + "/planner.yaml");
  BoundaryState start = BoundaryState::Zero();
  start.col(0) = track.start_position;
  const auto global_problem =
      planning::trackProblem(track, start, 0.0, 0, static_cast<int>(track.sequence.size()));
  const auto global = planning::RacingOptimizer(quadrotor, config.global).solve(global_problem);
  if (!global.summary.usable)
    throw std::runtime_error("global plan failed: " + global.summary.message);
  std::ofstream csv = openCsv(out_dir, "replan");
  csv << "variant,t,next_gate,accepted,compute_ms,iterations,reject_reason\n";
  nlohmann::json result = {{"experiment", "replan"},
                           {"global_lap", global.summary.total_time},
                           {"global_ms", global.summary.compute_ms}};
  for (const bool gap : {false, true}) {
    core::Track variant = track;
    if (gap) {  // G2 crossed banked 30 degrees (a tilted narrow gap)
      variant.gates[1].attitude =
          core::GateAttitude{Eigen::Vector3d(0.0, std::sin(0.52), std::cos(0.52)), 0.15};
    }
    planning::Replanner replanner(quadrotor, config.replanner);
    replanner.setReference(global.trajectory, global.summary.gate_times);
    std::vector<double> ms;
    int accepted = 0;
    for (double t = 0.0; t < global.summary.total_time - 0.3; t += 0.1) {
      int next = 0;
      while (next < static_cast<int>(global.summary.gate_times.size()) &&
             global.summary.gate_times[next] <= t + 1e-3)
        ++next;
      if (next >= static_cast<int>(variant.sequence.size())) break;
      planning::ReplanInput input;
      input.state << global.trajectory.position(t), global.trajectory.velocity(t),
          global.trajectory.acceleration(t);
      input.time = t;
      input.next_sequence_index = next;
      const auto problem = planning::trackProblem(variant, input.state, t, next, config.horizon);
      input.gates = problem.gates;
      input.obstacles = problem.obstacles;
      const auto outcome = replanner.replan(input);
      ms.push_back(outcome.compute_ms);
      accepted += outcome.accepted;
      csv << (gap ? "gap" : "no_gap") << "," << t << "," << next << "," << outcome.accepted << ","
          << outcome.compute_ms << "," << outcome.best.summary.iterations << ",\""
          << (outcome.accepted ? std::string() : outcome.reason) << "\"\n";
    }
    const nlohmann::json s = stats(ms);
    std::cerr << (gap ? "with SE(3) gap   " : "without gap      ") << "replans " << ms.size()
              << "  accepted " << accepted << "  median " << s["median"] << " ms  p95 " << s["p95"]
              << " ms  max " << s["max"] << " ms\n";
    result[gap ? "with_gap" : "without_gap"] = {{"replan_ms", s}, {"accepted", accepted}};
  }
  return result;
}

// (d) A real narrow gap (paper §IV-B.2, §V-B): a vertical slot narrower than half the drone's
// span between two gates, so it can only be crossed rolled by more than 60 degrees. A global
// plan with the SE(3) constraint, then replans (N = 2, M = 4) from states along it every
// 50 ms up to the slot, with and without the constraint, in one run.
nlohmann::json gapExperiment(const std::string& config_dir, const std::string& out_dir) {
  constexpr double kRollDeg = 75.0;       // wanted roll at the slot
  constexpr double kRollSlackDeg = 10.0;  // allowed deviation of z_b from z_des
  constexpr double kSlotFraction = 0.45;  // slot width / span: needs roll >= acos(0.45) = 63 deg
  constexpr double kReplanEvery = 0.05;   // s
  constexpr double kGapWeight = 1e12;     // lambda_g, see below
  const core::QuadrotorParams quadrotor = loadDefaultQuadrotor(config_dir);
  const double span = 2.0 * quadrotor.arm_length;  // motor to motor, m
  const double slot = kSlotFraction * span;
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
  PlannerConfig config = loadPlannerConfig(config_dir + "/planner.yaml");
  // G_g is cubic in the violation of a small tolerance (here 0.03): a violation of 0.01 costs
  // 1e-6 * lambda_g, so lambda_g must be far above rho for the slot to shape the plan.
  config.global.gap_weight = kGapWeight;
  config.replanner.racing.gap_weight = kGapWeight;
  RacingProblem global_problem;
  global_problem.start.col(0) = Eigen::Vector3d(0, 0, 2);
  global_problem.gates = targets(true);
  const auto global = planning::RacingOptimizer(quadrotor, config.global).solve(global_problem);
  if (!global.summary.usable)
    throw std::runtime_error("gap global plan failed: " + global.summary.message);
  // Lateral extent of the drone in the slot: span * sqrt(1 - (z_b . across)^2).
  planning::FlatnessMap map(quadrotor);
  auto extentAt = [&](const core::PiecewisePolynomial& traj, double t) {
    double thrust;
    Eigen::Vector4d quat;
    map.forward(traj.velocity(t), traj.acceleration(t), traj.jerk(t), 0.0, 0.0, &thrust, &quat,
                nullptr);
    const double c = planning::bodyZAxis(quat).dot(slot_across);
    return span * std::sqrt(std::max(0.0, 1.0 - c * c));
  };
  std::ofstream csv = openCsv(out_dir, "gap");
  csv << "variant,t,accepted,compute_ms,iterations,extent_in_slot_m\n";
  nlohmann::json result = {
      {"experiment", "gap"},
      {"span_m", span},
      {"slot_m", slot},
      {"global_lap", global.summary.total_time},
      {"global_extent_in_slot_m", extentAt(global.trajectory, global.summary.gate_times[1])}};
  const double t_slot = global.summary.gate_times[1];
  std::cerr << "slot " << slot << " m, span " << span << " m; global plan "
            << global.summary.total_time << " s, extent in slot "
            << result["global_extent_in_slot_m"] << " m\n";
  for (const bool with_gap : {true, false}) {
    planning::Replanner replanner(quadrotor, config.replanner);
    replanner.setReference(global.trajectory, global.summary.gate_times);
    std::vector<double> ms;
    int accepted = 0, fits = 0;
    const std::vector<GateTarget> gates = targets(with_gap);
    for (double t = 0.0; t < t_slot - 0.1; t += kReplanEvery) {
      const int next = t < global.summary.gate_times[0] ? 0 : 1;
      planning::ReplanInput input;
      input.state << global.trajectory.position(t), global.trajectory.velocity(t),
          global.trajectory.acceleration(t);
      input.time = t;
      input.next_sequence_index = next;
      input.gates.assign(gates.begin() + next, gates.end());
      const auto outcome = replanner.replan(input);
      ms.push_back(outcome.compute_ms);
      accepted += outcome.accepted;
      double extent = std::nan("");
      if (outcome.accepted) {
        extent = extentAt(outcome.best.trajectory, outcome.best.summary.gate_times[1 - next]);
        fits += extent <= slot;
      }
      csv << (with_gap ? "se3_gap" : "no_constraint") << "," << t << "," << outcome.accepted << ","
          << outcome.compute_ms << "," << outcome.best.summary.iterations << "," << extent << "\n";
    }
    const nlohmann::json s = stats(ms);
    std::cerr << (with_gap ? "SE(3) gap on     " : "constraint off   ") << "replans " << ms.size()
              << "  accepted " << accepted << "  fit the slot " << fits << "  median "
              << s["median"] << " ms  p95 " << s["p95"] << " ms\n";
    result[with_gap ? "with_gap" : "without_gap"] = {
        {"replan_ms", s}, {"accepted", accepted}, {"fit_slot", fits}};
  }
  return result;
}

}  // namespace

void registerExperimentCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("experiment", "the paper's planner experiments");
  auto name = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>("out/experiments");
  auto config_dir = std::make_shared<std::string>(defaultConfigDir());
  sub->add_option("NAME", *name, "gates | topologies | replan | gap")
      ->required()
      ->check(CLI::IsMember({"gates", "topologies", "replan", "gap"}));
  sub->add_option("--out", *out, "directory for the CSV");
  sub->add_option("--config-dir", *config_dir, "directory of the bundled config files");
  sub->callback([name, out, config_dir] {
    runJsonCommand([&] {
      if (*name == "gates") return gatesExperiment(*config_dir, *out);
      if (*name == "topologies") return topologiesExperiment(*config_dir, *out);
      if (*name == "gap") return gapExperiment(*config_dir, *out);
      return replanExperiment(*config_dir, *out);
    });
  });
}

}  // namespace racer::apps
