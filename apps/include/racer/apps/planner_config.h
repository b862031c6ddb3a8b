#pragma once
// Planner settings from YAML (config/planner.yaml and the `planner:` map of problem files).

#include <string>

#include "racer/apps/yaml_field.h"
#include "racer/planning/replanner.h"

namespace racer::apps {

struct PlannerConfig {
  int horizon = 2;                       ///< gates ahead; <= 0 means all
  planning::ReplannerOptions replanner;  ///< local settings (replanner.racing)
  planning::RacingOptions global;        ///< settings for horizon: all
};

/// Applies every key present in `node` (a map) on top of `config`; unknown keys are errors.
/// `global:` applies to config->global (which starts from the local settings).
void applyPlannerConfig(const YamlField& node, PlannerConfig* config);
/// Defaults from the file (config/planner.yaml).
PlannerConfig loadPlannerConfig(const std::string& file);
/// Directory of the bundled config files (compile-time default, env RACER_CONFIG_DIR wins).
std::string defaultConfigDir();

}  // namespace racer::apps
