// One source of planner defaults: the shipped config/planner.yaml and the option structs'
// defaults agree field by field (local replans: ReplannerOptions{}, global plan:
// RacingOptions::globalDefaults()).
#include "racer/io/planner_config.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace racer::apps {
namespace {

const std::string kConfig = RACER_CONFIG_DIR;

/// Equal, with NaN == NaN (floor_height: off).
bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

#define EXPECT_FIELD(a, b, field) \
  EXPECT_TRUE(same((a).field, (b).field)) << #field << ": " << (a).field << " vs " << (b).field

/// Every field of RacingOptions (add new fields here).
void expectSameRacing(const planning::RacingOptions& a, const planning::RacingOptions& b) {
  EXPECT_FIELD(a, b, pieces_per_segment);
  EXPECT_FIELD(a, b, samples_per_piece);
  EXPECT_FIELD(a, b, time_weight);
  EXPECT_EQ(a.gate_constraint, b.gate_constraint);
  EXPECT_FIELD(a, b, soft_gate_weight);
  EXPECT_FIELD(a, b, gate_margin);
  EXPECT_FIELD(a, b, thrust_weight);
  EXPECT_FIELD(a, b, body_rate_weight);
  EXPECT_FIELD(a, b, gap_weight);
  EXPECT_FIELD(a, b, obstacle_weight);
  EXPECT_FIELD(a, b, gap_sample_range);
  EXPECT_FIELD(a, b, obstacle_margin);
  EXPECT_FIELD(a, b, obstacle_clearance);
  EXPECT_FIELD(a, b, speed_max);
  EXPECT_FIELD(a, b, floor_height);
  EXPECT_FIELD(a, b, floor_weight);
  EXPECT_FIELD(a, b, floor_tolerance);
  EXPECT_FIELD(a, b, limit_margin);
  EXPECT_FIELD(a, b, initial_speed);
  EXPECT_EQ(a.initial_speed_factors, b.initial_speed_factors);
  EXPECT_FIELD(a, b, min_segment_time);
  EXPECT_FIELD(a, b, max_iterations);
  EXPECT_FIELD(a, b, function_tolerance);
  EXPECT_FIELD(a, b, gradient_tolerance);
  EXPECT_FIELD(a, b, validation_samples_per_piece);
  EXPECT_FIELD(a, b, limit_tolerance);
  EXPECT_FIELD(a, b, gate_tolerance);
  EXPECT_FIELD(a, b, free_tail);
  EXPECT_FIELD(a, b, yaw_free_body_rate);
  EXPECT_FIELD(a, b, max_detour_factor);
  EXPECT_FIELD(a, b, jerk_continuity_weight);
  EXPECT_FIELD(a, b, earliest_crossing_weight);
  EXPECT_FIELD(a, b, penalty_escalations);
  EXPECT_FIELD(a, b, penalty_escalation_factor);
  EXPECT_FIELD(a, b, evaluation_threads);
  EXPECT_FIELD(a, b, crossing_search.enabled);
  EXPECT_FIELD(a, b, crossing_search.candidates_per_gate);
  EXPECT_FIELD(a, b, crossing_search.window);
  EXPECT_FIELD(a, b, crossing_search.seeds);
}

TEST(PlannerConfig, ShippedFileEqualsTheStructDefaults) {
  const PlannerConfig loaded = loadPlannerConfig(kConfig + "/planner.yaml");
  const PlannerConfig defaults;
  const planning::ReplannerOptions replanner;
  EXPECT_EQ(loaded.horizon, defaults.horizon);
  EXPECT_FIELD(loaded.replanner, replanner, horizon);
  EXPECT_FIELD(loaded.replanner, replanner, topologies);
  EXPECT_FIELD(loaded.replanner, replanner, topology_offset);
  EXPECT_FIELD(loaded.replanner, replanner, topology_min_gain);
  EXPECT_FIELD(loaded.replanner, replanner, threads);
  EXPECT_FIELD(loaded.replanner, replanner, rescue_escalations);
  {
    SCOPED_TRACE("local replans");
    expectSameRacing(loaded.replanner.racing, replanner.racing);
  }
  {
    SCOPED_TRACE("global plan");
    expectSameRacing(loaded.global, planning::RacingOptions::globalDefaults());
    expectSameRacing(defaults.global, planning::RacingOptions::globalDefaults());
  }
}

TEST(PlannerConfig, ComparisonSeesADifference) {
  // The field-by-field check above can fail: an override of one key is seen.
  PlannerConfig config = loadPlannerConfig(kConfig + "/planner.yaml");
  applyPlannerConfig(
      YamlField(YAML::Load("{gate_constraint: opening, gate_margin: 0.25}"), "override.yaml", ""),
      &config);
  EXPECT_EQ(config.replanner.racing.gate_constraint, planning::GateConstraintMode::kOpening);
  EXPECT_EQ(config.global.gate_constraint, planning::GateConstraintMode::kOpening);
  EXPECT_DOUBLE_EQ(config.replanner.racing.gate_margin, 0.25);
  EXPECT_NE(config.replanner.racing.gate_margin, planning::RacingOptions{}.gate_margin);
}

// `override` applied on top of config must throw, naming the override file and `field`.
void expectRejectedByName(const char* override, const char* field, PlannerConfig* config) {
  try {
    applyPlannerConfig(YamlField(YAML::Load(override), "override.yaml", ""), config);
    ADD_FAILURE() << override << " was accepted";
  } catch (const std::exception& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("override.yaml"), std::string::npos) << what;
    EXPECT_NE(what.find(field), std::string::npos) << what;
  }
}

TEST(PlannerConfig, RescueEscalationsAreReadAndRangeChecked) {
  PlannerConfig config = loadPlannerConfig(kConfig + "/planner.yaml");
  applyPlannerConfig(YamlField(YAML::Load("{rescue_escalations: 2}"), "override.yaml", ""),
                     &config);
  EXPECT_EQ(config.replanner.rescue_escalations, 2);
  for (const char* bad : {"{rescue_escalations: -1}", "{rescue_escalations: 11}"})
    expectRejectedByName(bad, "rescue_escalations", &config);
}

// Campaign finding: `threads: 2147483647` started a pool of 2^31 threads and hung.
TEST(PlannerConfig, ThreadCountsAreRangeChecked) {
  PlannerConfig config = loadPlannerConfig(kConfig + "/planner.yaml");
  applyPlannerConfig(YamlField(YAML::Load("{threads: 3}"), "override.yaml", ""), &config);
  EXPECT_EQ(config.replanner.threads, 3);
  for (const char* bad : {"{threads: 0}", "{threads: 65}", "{threads: 2147483647}"})
    expectRejectedByName(bad, "threads", &config);
  planning::ReplannerOptions options;
  options.threads = planning::kMaxPlannerThreads + 1;
  std::string why;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("threads"), std::string::npos) << why;
}

}  // namespace
}  // namespace racer::apps
