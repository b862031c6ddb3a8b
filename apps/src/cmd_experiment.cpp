// `racer experiment gates|topologies|replan|gap [--out DIR]`: the paper's planner experiments
// (harness/planner_experiments.h). Each prints a table on stderr, writes DIR/<name>.csv and
// prints a JSON summary on stdout.
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>

#include "racer/apps/command.h"
#include "racer/apps/simulate_setup.h"
#include "racer/harness/planner_experiments.h"
#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"

namespace racer::apps {
namespace {

std::ofstream openCsv(const std::string& dir, const std::string& name) {
  std::filesystem::create_directories(dir);
  std::ofstream out(dir + "/" + name + ".csv");
  if (!out) throw InputError(dir + "/" + name + ".csv: cannot write");
  return out;
}

core::QuadrotorParams experimentQuadrotor(const std::string& config_dir) {
  return loadQuadrotor(config_dir + "/quadrotors/split_s_quadrotor.yaml");
}

nlohmann::json gatesExperiment(const std::string& config_dir, const std::string& out_dir) {
  const auto rows = harness::hardVersusSoftGates(experimentQuadrotor(config_dir));
  std::ofstream csv = openCsv(out_dir, "gates");
  csv << "mode,rho,lambda_gate,mean_gate_error_m,flight_time_s,usable,compute_ms\n";
  std::cerr << "mode   rho      lambda_gate  mean_err[m]  time[s]\n";
  nlohmann::json out = nlohmann::json::array();
  for (const harness::GatesRow& r : rows) {
    const bool hard = r.mode == planning::GateConstraintMode::kHard;
    const char* name = hard ? "hard" : "soft";
    csv << name << "," << r.rho << "," << r.lambda_gate << "," << r.mean_gate_error << ","
        << r.flight_time << "," << r.usable << "," << r.compute_ms << "\n";
    std::cerr << std::left << std::setw(7) << name << std::setw(9) << r.rho << std::setw(13)
              << r.lambda_gate << std::setw(13) << r.mean_gate_error << r.flight_time << "\n";
    out.push_back({{"mode", name},
                   {"rho", r.rho},
                   {"lambda_gate", r.lambda_gate},
                   {"mean_gate_error", r.mean_gate_error},
                   {"flight_time", r.flight_time},
                   {"usable", r.usable}});
  }
  return {{"experiment", "gates"}, {"rows", out}};
}

nlohmann::json topologiesExperiment(const std::string& config_dir, const std::string& out_dir) {
  const planning::ReplanOutcome outcome = harness::topologies(experimentQuadrotor(config_dir));
  std::ofstream csv = openCsv(out_dir, "topologies");
  csv << "topology,usable,execution_time_s,length_m,compute_ms\n";
  std::cerr << "topology  usable  time[s]  length[m] compute[ms]\n";
  nlohmann::json rows = nlohmann::json::array();
  for (const planning::TopologyCandidate& c : outcome.candidates) {
    csv << c.name << "," << c.usable << "," << c.total_time << "," << c.length << ","
        << c.compute_ms << "\n";
    std::cerr << std::left << std::setw(10) << c.name << std::setw(8) << c.usable << std::setw(9)
              << c.total_time << std::setw(10) << c.length << c.compute_ms << "\n";
    rows.push_back({{"name", c.name},
                    {"usable", c.usable},
                    {"total_time", c.total_time},
                    {"length", c.length}});
  }
  const double length = harness::chosenLength(outcome);
  std::cerr << "chosen: " << outcome.reason << " (" << outcome.best.summary.total_time << " s, "
            << length << " m)\n";
  return {{"experiment", "topologies"},
          {"candidates", rows},
          {"chosen", outcome.reason},
          {"chosen_length", length},
          {"accepted", outcome.accepted}};
}

// Replans along a flight (replan, gap): one CSV row per replan, one JSON entry per variant.
nlohmann::json replanSeriesJson(const harness::ReplanExperiment& e, const std::string& name,
                                const std::string& out_dir) {
  if (!e.ok) throw std::runtime_error(e.message);
  const bool gap = name == "gap";
  std::ofstream csv = openCsv(out_dir, name);
  csv << (gap ? "variant,t,accepted,compute_ms,iterations,extent_in_slot_m\n"
              : "variant,t,next_gate,accepted,compute_ms,iterations,reject_reason\n");
  nlohmann::json j = {{"experiment", name}, {"global_lap", e.global_lap}};
  if (gap) {
    j["span_m"] = e.span;
    j["slot_m"] = e.slot;
    j["global_extent_in_slot_m"] = e.global_extent_in_slot;
    std::cerr << "slot " << e.slot << " m, span " << e.span << " m; global plan " << e.global_lap
              << " s, extent in slot " << e.global_extent_in_slot << " m\n";
  } else {
    j["global_ms"] = e.global_ms;
  }
  for (const harness::ReplanSeries& s : e.series) {
    for (const harness::ReplanSample& r : s.samples) {
      if (gap)
        csv << s.variant << "," << r.t << "," << r.accepted << "," << r.compute_ms << ","
            << r.iterations << "," << r.extent_in_slot << "\n";
      else
        csv << s.variant << "," << r.t << "," << r.next_gate << "," << r.accepted << ","
            << r.compute_ms << "," << r.iterations << ",\"" << r.reject_reason << "\"\n";
    }
    const core::TimingStats ms = core::TimingStats::of(s.computeMs());
    std::cerr << std::left << std::setw(16) << s.variant << " replans " << ms.count << "  accepted "
              << s.accepted << (gap ? "  fit the slot " : "")
              << (gap ? std::to_string(s.fit_slot) : "") << "  median " << ms.median << " ms  p95 "
              << ms.p95 << " ms  max " << ms.max << " ms\n";
    const bool first = &s == &e.series.front();  // with_gap / se3_gap come first in "gap"
    const char* key =
        gap ? (first ? "with_gap" : "without_gap") : (first ? "without_gap" : "with_gap");
    j[key] = {{"replan_ms", timingJson(ms)}, {"accepted", s.accepted}};
    if (gap) j[key]["fit_slot"] = s.fit_slot;
  }
  return j;
}

nlohmann::json runExperiment(const std::string& name, const std::string& config_dir,
                             const std::string& out_dir) {
  if (name == "gates") return gatesExperiment(config_dir, out_dir);
  if (name == "topologies") return topologiesExperiment(config_dir, out_dir);
  const PlannerConfig config = loadPlannerConfig(config_dir + "/planner.yaml");
  const core::QuadrotorParams quadrotor = experimentQuadrotor(config_dir);
  if (name == "gap")
    return replanSeriesJson(harness::narrowGap(quadrotor, config.global, config.replanner), name,
                            out_dir);
  return replanSeriesJson(
      harness::replanAlongFlight(loadTrack(config_dir + "/tracks/split_s.yaml"), quadrotor,
                                 config.global, config.replanner, config.horizon),
      name, out_dir);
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
    runJsonCommand([&] { return runExperiment(*name, *config_dir, *out); });
  });
}

}  // namespace racer::apps
