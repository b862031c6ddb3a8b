#include "racer/io/planner_config.h"

#include <cstdlib>
#include <functional>
#include <limits>
#include <map>

namespace racer::io {
namespace {

using Setter = std::function<void(const YamlField&, planning::RacingOptions*)>;

const std::map<std::string, Setter>& racingSetters() {
  using O = planning::RacingOptions;
  static const std::map<std::string, Setter> setters = {
      {"pieces_per_segment", [](const YamlField& f, O* o) { o->pieces_per_segment = f.asInt(); }},
      {"samples_per_piece", [](const YamlField& f, O* o) { o->samples_per_piece = f.asInt(); }},
      {"time_weight", [](const YamlField& f, O* o) { o->time_weight = f.asDouble(); }},
      {"gate_constraint",
       [](const YamlField& f, O* o) {
         const std::string v = f.asString();
         if (v == "hard")
           o->gate_constraint = planning::GateConstraintMode::kHard;
         else if (v == "soft")
           o->gate_constraint = planning::GateConstraintMode::kSoft;
         else if (v == "opening")
           o->gate_constraint = planning::GateConstraintMode::kOpening;
         else
           f.fail("expected hard, soft or opening, got '" + v + "'");
       }},
      {"gate_margin", [](const YamlField& f, O* o) { o->gate_margin = f.asDouble(); }},
      {"max_detour_factor", [](const YamlField& f, O* o) { o->max_detour_factor = f.asDouble(); }},
      {"jerk_continuity_weight",
       [](const YamlField& f, O* o) { o->jerk_continuity_weight = f.asDouble(); }},
      {"earliest_crossing_weight",
       [](const YamlField& f, O* o) { o->earliest_crossing_weight = f.asDouble(); }},
      {"penalty_escalations", [](const YamlField& f, O* o) { o->penalty_escalations = f.asInt(); }},
      {"penalty_escalation_factor",
       [](const YamlField& f, O* o) { o->penalty_escalation_factor = f.asDouble(); }},
      {"evaluation_threads", [](const YamlField& f, O* o) { o->evaluation_threads = f.asInt(); }},
      {"min_segment_time", [](const YamlField& f, O* o) { o->min_segment_time = f.asDouble(); }},
      {"gate_tolerance", [](const YamlField& f, O* o) { o->gate_tolerance = f.asDouble(); }},
      {"soft_gate_weight", [](const YamlField& f, O* o) { o->soft_gate_weight = f.asDouble(); }},
      {"thrust_weight", [](const YamlField& f, O* o) { o->thrust_weight = f.asDouble(); }},
      {"body_rate_weight", [](const YamlField& f, O* o) { o->body_rate_weight = f.asDouble(); }},
      {"gap_weight", [](const YamlField& f, O* o) { o->gap_weight = f.asDouble(); }},
      {"obstacle_weight", [](const YamlField& f, O* o) { o->obstacle_weight = f.asDouble(); }},
      {"gap_sample_range", [](const YamlField& f, O* o) { o->gap_sample_range = f.asInt(); }},
      {"obstacle_margin", [](const YamlField& f, O* o) { o->obstacle_margin = f.asDouble(); }},
      {"obstacle_clearance",
       [](const YamlField& f, O* o) { o->obstacle_clearance = f.asDouble(); }},
      {"speed_max", [](const YamlField& f, O* o) { o->speed_max = f.asDouble(); }},
      {"floor_height",
       [](const YamlField& f, O* o) {
         const bool off = f.node().IsScalar() && f.node().Scalar() == "off";
         o->floor_height = off ? std::numeric_limits<double>::quiet_NaN() : f.asDouble();
       }},
      {"floor_weight", [](const YamlField& f, O* o) { o->floor_weight = f.asDouble(); }},
      {"floor_tolerance", [](const YamlField& f, O* o) { o->floor_tolerance = f.asDouble(); }},
      {"floor_lowest",
       [](const YamlField& f, O* o) {
         const bool off = f.node().IsScalar() && f.node().Scalar() == "off";
         o->floor_lowest = off ? -std::numeric_limits<double>::infinity() : f.asDouble();
       }},
      {"limit_margin", [](const YamlField& f, O* o) { o->limit_margin = f.asDouble(); }},
      {"initial_speed", [](const YamlField& f, O* o) { o->initial_speed = f.asDouble(); }},
      {"max_iterations", [](const YamlField& f, O* o) { o->max_iterations = f.asInt(); }},
      {"initial_speed_factors",
       [](const YamlField& f, O* o) {
         const Eigen::VectorXd v = f.asVector();
         o->initial_speed_factors.assign(v.data(), v.data() + v.size());
       }},
      {"function_tolerance",
       [](const YamlField& f, O* o) { o->function_tolerance = f.asDouble(); }},
      {"gradient_tolerance",
       [](const YamlField& f, O* o) { o->gradient_tolerance = f.asDouble(); }},
      {"validation_samples_per_piece",
       [](const YamlField& f, O* o) { o->validation_samples_per_piece = f.asInt(); }},
      {"limit_tolerance", [](const YamlField& f, O* o) { o->limit_tolerance = f.asDouble(); }},
      {"free_tail", [](const YamlField& f, O* o) { o->free_tail = f.asBool(); }},
      {"yaw_free_body_rate", [](const YamlField& f, O* o) { o->yaw_free_body_rate = f.asBool(); }},
      {"crossing_time_search",
       [](const YamlField& f, O* o) { o->crossing_search.enabled = f.asBool(); }},
      {"crossing_candidates",
       [](const YamlField& f, O* o) { o->crossing_search.candidates_per_gate = f.asInt(); }},
      {"crossing_window",
       [](const YamlField& f, O* o) { o->crossing_search.window = f.asDouble(); }},
      {"crossing_seeds", [](const YamlField& f, O* o) { o->crossing_search.seeds = f.asInt(); }},
  };
  return setters;
}

void applyRacing(const YamlField& node, const std::string& key, planning::RacingOptions* o) {
  const auto& setters = racingSetters();
  auto it = setters.find(key);
  if (it == setters.end()) node[key].fail("unknown planner option");
  it->second(node[key], o);
}

void validate(const YamlField& node, const planning::RacingOptions& o) {
  std::string why;
  if (!o.isValid(&why)) {
    const std::string field = why.substr(0, why.find(' '));
    YamlField(node.node(), node.file(), node.path().empty() ? field : node.path() + "." + field)
        .fail(why);
  }
}

}  // namespace

void applyPlannerConfig(const YamlField& node, PlannerConfig* config) {
  if (!node.node().IsMap()) node.fail("expected a map of planner options");
  bool global_given = false;
  for (const auto& entry : node.node()) {
    const std::string key = entry.first.as<std::string>();
    if (key == "horizon") {
      const YamlField f = node[key];
      if (f.node().IsScalar() && f.node().Scalar() == "all") {
        config->horizon = 0;
      } else {
        config->horizon = f.asInt();
        if (config->horizon < 1) f.fail("must be >= 1 or 'all'");
      }
    } else if (key == "topologies") {
      config->replanner.topologies = node[key].asBool();
    } else if (key == "topology_offset") {
      config->replanner.topology_offset = node[key].asDouble();
    } else if (key == "topology_min_gain") {
      config->replanner.topology_min_gain = node[key].asDouble();
      if (!(config->replanner.topology_min_gain >= 0.0)) node[key].fail("must be >= 0");
    } else if (key == "rescue_escalations") {
      config->replanner.rescue_escalations = node[key].asInt();
      if (config->replanner.rescue_escalations < 0 || config->replanner.rescue_escalations > 10)
        node[key].fail("must be in 0..10");
    } else if (key == "threads") {
      // One candidate per thread at most; 2^31 threads hung the pool's start (campaign case).
      config->replanner.threads = node[key].asInt();
      if (config->replanner.threads < 1 || config->replanner.threads > planning::kMaxPlannerThreads)
        node[key].fail("must be in 1.." + std::to_string(planning::kMaxPlannerThreads));
    } else if (key == "global") {
      global_given = true;
    } else {
      applyRacing(node, key, &config->replanner.racing);
      applyRacing(node, key, &config->global);
    }
  }
  if (global_given) {
    const YamlField g = node["global"];
    if (!g.node().IsMap()) g.fail("expected a map of planner options");
    for (const auto& entry : g.node())
      applyRacing(g, entry.first.as<std::string>(), &config->global);
    validate(g, config->global);
  }
  validate(node, config->replanner.racing);
  config->replanner.horizon = config->horizon > 0 ? config->horizon : 1;
}

PlannerConfig loadPlannerConfig(const std::string& file) {
  PlannerConfig config;
  applyPlannerConfig(YamlField::loadFile(file), &config);
  return config;
}

std::string defaultConfigDir() {
  if (const char* env = std::getenv("RACER_CONFIG_DIR")) return env;
  return RACER_SOURCE_CONFIG_DIR;
}

}  // namespace racer::io
