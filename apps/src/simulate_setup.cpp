#include "racer/apps/simulate_setup.h"

#include <cmath>
#include <fstream>

#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/io/yaml_field.h"

namespace racer::apps {

SimulateSetup loadSimulateSetup(const SimulateFiles& files) {
  SimulateSetup s;
  s.config_dir = files.config_dir.empty() ? defaultConfigDir() : files.config_dir;
  s.track_file =
      files.track_file.empty() ? s.config_dir + "/tracks/default.yaml" : files.track_file;
  const YamlField root = YamlField::loadFile(s.track_file);
  s.track = parseTrack(root);
  s.quadrotor_file = files.quadrotor_file, s.camera_file = files.camera_file;
  if (s.quadrotor_file.empty())
    s.quadrotor_file = root.has("quadrotor") ? root["quadrotor"].asFilePath()
                                             : s.config_dir + "/quadrotors/racer.yaml";
  if (s.camera_file.empty())
    s.camera_file = root.has("camera") ? root["camera"].asFilePath()
                                       : s.config_dir + "/cameras/d435_640x480.yaml";
  s.quadrotor = loadQuadrotor(s.quadrotor_file);
  s.camera = loadCamera(s.camera_file);
  return s;
}

PlannerConfig flightPlannerConfig(const std::string& config_dir,
                                  const std::string& overrides_file) {
  PlannerConfig planner = loadPlannerConfig(config_dir + "/planner.yaml");
  applyPlannerConfig(YamlField::loadFile(config_dir + "/planner_flight.yaml"), &planner);
  if (!overrides_file.empty()) applyPlannerConfig(YamlField::loadFile(overrides_file), &planner);
  return planner;
}

runtime::PipelineOptions pipelineOptions(const std::string& config_dir) {
  runtime::PipelineOptions options;
  const PlannerConfig planner = flightPlannerConfig(config_dir);
  options.replanner = planner.replanner;
  options.global = planner.global;
  return options;
}

harness::ClosedLoopOptions closedLoopOptions(const std::string& config_dir,
                                             const std::string& planner_overrides) {
  harness::ClosedLoopOptions options;
  const PlannerConfig planner = flightPlannerConfig(config_dir, planner_overrides);
  options.pipeline.replanner = planner.replanner;
  options.pipeline.global = planner.global;
  return options;
}

nlohmann::json timingJson(const std::vector<double>& values) {
  return timingJson(core::TimingStats::of(values));
}

nlohmann::json timingJson(const core::TimingStats& s) {
  return {{"count", s.count}, {"median", s.median}, {"p95", s.p95}, {"max", s.max}};
}

namespace {
nlohmann::json finiteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nullptr; }
}  // namespace

nlohmann::json predictionErrorJson(const std::vector<harness::PredictionErrors>& errors) {
  nlohmann::json out = nlohmann::json::array();
  for (const harness::PredictionErrors& e : errors) {
    const core::TimingStats stats = core::TimingStats::of(e.errors);
    out.push_back({{"id", e.id},
                   {"horizon_s", e.horizon},
                   {"count", stats.count},
                   {"median_m", stats.median},
                   {"p95_m", stats.p95}});
  }
  return out;
}

nlohmann::json closedLoopSummaryJson(const harness::RunSummary& s, int seed) {
  nlohmann::json j;
  j["seed"] = seed;
  j["completed"] = s.completed;
  if (!s.failure.empty()) j["failure"] = s.failure;
  j["safe_stop"] = s.safe_stop;
  if (s.faults.any())
    j["faults"] = {
        {"drop_frames", s.faults.drop_frames},
        {"extra_detection_latency_s", s.faults.extra_detection_latency},
        {"false_gate_rate", s.faults.false_gate_rate},
        {"planner_failure_rate", s.faults.planner_failure_rate},
        {"odometry_jump_s",
         s.faults.jump_time >= 0.0 ? nlohmann::json(s.faults.jump_time) : nlohmann::json(nullptr)},
        {"odometry_jump_m", s.faults.jump_offset.norm()}};
  j["lap_time"] = s.lap_time;
  j["gates_passed"] = s.gates_passed;
  j["gates_total"] = s.gates_total;
  nlohmann::json errors = nlohmann::json::array(), crossings = nlohmann::json::array();
  for (const harness::GateCrossing& c : s.crossings) {
    errors.push_back(c.error);
    crossings.push_back({{"sequence_index", c.sequence_index},
                         {"gate", c.gate_id},
                         {"t", c.t},
                         {"error", c.error},
                         {"inside", c.inside}});
  }
  j["gate_errors"] = errors;
  j["crossings"] = crossings;
  j["collisions"] = static_cast<int>(s.collisions.size());
  j["min_obstacle_clearance"] = finiteOrNull(s.min_obstacle_clearance);
  j["max_speed"] = s.max_speed;
  j["replan_ms"] = timingJson(s.replan_ms);
  j["detect_ms"] = timingJson(s.detect_ms);
  j["mpc_ms"] = timingJson(s.mpc_ms);
  j["render_ms"] = timingJson(s.render_ms);
  j["replans"] = s.replans;
  j["replans_rejected"] = s.replans_rejected;
  j["replans_kept_previous"] = s.replans_kept_previous;
  j["replans_rescued"] = s.replans_rescued;
  j["track_resets"] = s.track_resets;
  j["topologies_per_replan"] = s.replans ? double(s.topologies_tried) / s.replans : 0.0;
  nlohmann::json reasons = nlohmann::json::array();
  for (std::size_t i = 0; i < s.reject_reasons.size() && i < 20; ++i)
    reasons.push_back(s.reject_reasons[i]);
  j["reject_reasons"] = reasons;
  j["frames"] = s.frames;
  j["frames_dropped"] = s.frames_dropped;
  j["global_reference"] = {
      {"usable", s.global_usable}, {"lap_time", s.global_lap}, {"compute_ms", s.global_plan_ms}};
  j["prediction_error"] = predictionErrorJson(s.prediction_errors);
  j["odometry"] = {
      {"drift_m", s.odometry_drift.norm()},
      {"drift_percent_of_distance",
       s.distance_flown > 0.0 ? 100.0 * s.odometry_drift.norm() / s.distance_flown : 0.0},
      {"yaw_drift_deg", s.odometry_yaw_drift * 180.0 / M_PI},
      {"distance_flown_m", s.distance_flown}};
  j["sim_time"] = s.sim_time;
  j["wall_s"] = s.wall_s;
  return j;
}

nlohmann::json closedLoopModeJson(const harness::ClosedLoopOptions& options) {
  const bool truth_odometry = !options.sim.odometry.enabled || options.sim.known_gates;
  const bool prior_motion = options.pipeline.tracking.prior_motion;
  const bool known = options.sim.known_gates;
  std::string ablations;
  auto add = [&](const char* what) {
    ablations += (ablations.empty() ? "" : ", ") + std::string(what);
  };
  if (known) add("known gates");
  if (prior_motion && !known) add("motion from the prior pattern");
  if (truth_odometry) add("true odometry");
  return {{"motion", known          ? "known"
                     : prior_motion ? "prior"
                                    : "learnt"},
          {"odometry", truth_odometry ? "truth" : "drifting"},
          {"known_gates", known},
          {"uses_truth", known || prior_motion || truth_odometry},
          {"ablation", ablations.empty() ? nlohmann::json(nullptr) : nlohmann::json(ablations)}};
}

nlohmann::json gateTracksJson(const core::Track& map, const std::vector<Eigen::Vector3d>& estimates,
                              double t) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t g = 0; g < estimates.size() && g < map.gates.size(); ++g) {
    const Eigen::Vector3d& p = estimates[g];
    out.push_back({{"id", map.gates[g].id}, {"t", t}, {"estimate", {p.x(), p.y(), p.z()}}});
  }
  return out;
}

void writeJsonFile(const nlohmann::json& j, const std::string& file) {
  std::ofstream out(file);
  if (!out) throw std::runtime_error(file + ": cannot write");
  out << j.dump(2) << std::endl;
}

}  // namespace racer::apps
