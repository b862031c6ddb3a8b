#pragma once
// Planner settings from YAML (config/planner.yaml and the `planner:` map of problem files).

#include <string>

#include "racer/io/yaml_field.h"
#include "racer/planning/replanner.h"

namespace racer::io {

/// Defaults equal config/planner.yaml (tests/apps/planner_config_test.cpp checks it field by
/// field): the struct defaults of the planning options are the one source.
struct PlannerConfig {
  int horizon = 2;                       ///< gates ahead; <= 0 means all
  planning::ReplannerOptions replanner;  ///< local settings (replanner.racing)
  /// Settings for horizon: all.
  planning::RacingOptions global = planning::RacingOptions::globalDefaults();
};

/// Applies every key present in `node` (a map) on top of `config`; unknown keys are errors.
/// Top-level racing keys apply to both the local and the global settings; `global:` applies to
/// config->global only, after them.
void applyPlannerConfig(const YamlField& node, PlannerConfig* config);
/// Defaults from the file (config/planner.yaml).
PlannerConfig loadPlannerConfig(const std::string& file);
/// Directory of the bundled config files (compile-time default, env RACER_CONFIG_DIR wins).
std::string defaultConfigDir();

}  // namespace racer::io

// The CLI (racer::apps) uses these names as its own.
namespace racer::apps {
using io::applyPlannerConfig;
using io::defaultConfigDir;
using io::loadPlannerConfig;
using io::PlannerConfig;
}  // namespace racer::apps
