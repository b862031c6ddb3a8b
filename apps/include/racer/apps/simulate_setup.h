#pragma once
// What `racer simulate` and `racer record` share: resolving the track, quadrotor and camera
// files (the track may name `quadrotor:` and `camera:` relative to itself), the closed-loop
// options from <config-dir>/planner.yaml, and the JSON of a closed-loop summary.

#include <nlohmann/json.hpp>
#include <string>

#include "racer/core/status.h"
#include "racer/harness/closed_loop.h"
#include "racer/io/planner_config.h"

namespace racer::apps {

struct SimulateFiles {
  std::string track_file;                   ///< empty: <config-dir>/tracks/default.yaml
  std::string config_dir;                   ///< empty: defaultConfigDir()
  std::string quadrotor_file, camera_file;  ///< empty: the track's keys, else config defaults
};

struct SimulateSetup {
  std::string track_file, quadrotor_file, camera_file, config_dir;  ///< as resolved
  core::Track track;
  core::QuadrotorParams quadrotor;
  core::PinholeCamera camera;
};

/// Loads the files (InputError naming the file and field on bad input).
SimulateSetup loadSimulateSetup(const SimulateFiles& files);
/// Planner settings for flying: <config_dir>/planner.yaml with planner_flight.yaml on top, then
/// `overrides_file` (a --planner file) when not empty.
PlannerConfig flightPlannerConfig(const std::string& config_dir,
                                  const std::string& overrides_file = "");
/// Default closed-loop options with the flight planner settings.
harness::ClosedLoopOptions closedLoopOptions(const std::string& config_dir,
                                             const std::string& planner_overrides = "");
/// Runtime pipeline options with the flight planner settings (replay, live).
runtime::PipelineOptions pipelineOptions(const std::string& config_dir);

nlohmann::json timingJson(const core::TimingStats& s);
nlohmann::json timingJson(const std::vector<double>& values);
/// [{id, horizon_s, count, median_m, p95_m}] of a run's (or a batch's pooled) prediction errors.
nlohmann::json predictionErrorJson(const std::vector<harness::PredictionErrors>& errors);
/// `racer simulate`'s summary object (the architecture document's Interfaces) of one run.
nlohmann::json closedLoopSummaryJson(const harness::RunSummary& s, int seed);
/// What a closed-loop run used: {motion: learnt|prior, odometry: drifting|truth, known_gates,
/// uses_truth, ablation: null or which truth it used}.
nlohmann::json closedLoopModeJson(const harness::ClosedLoopOptions& options);
/// The gate estimates of a run at time t: [{id, t, estimate}] per map gate.
nlohmann::json gateTracksJson(const core::Track& map, const std::vector<Eigen::Vector3d>& estimates,
                              double t);
/// Writes j (indented) to file; throws std::runtime_error when it cannot.
void writeJsonFile(const nlohmann::json& j, const std::string& file);

}  // namespace racer::apps
