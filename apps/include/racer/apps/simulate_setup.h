#pragma once
// What `racer simulate` and `racer record` share: resolving the track, quadrotor and camera
// files (the track may name `quadrotor:` and `camera:` relative to itself), the closed-loop
// options from <config-dir>/planner.yaml, and the JSON of a closed-loop summary.

#include <nlohmann/json.hpp>
#include <string>

#include "racer/apps/pipeline.h"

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
/// Default closed-loop options with the planner settings of <config_dir>/planner.yaml.
ClosedLoopOptions closedLoopOptions(const std::string& config_dir);

nlohmann::json timingJson(const TimingStats& s);
/// `racer simulate`'s summary object (DESIGN.md Interfaces) of one run.
nlohmann::json closedLoopSummaryJson(const ClosedLoopSummary& s, int seed);
/// Writes j (indented) to file; throws std::runtime_error when it cannot.
void writeJsonFile(const nlohmann::json& j, const std::string& file);

}  // namespace racer::apps
