// `racer sitl [TRACK.yaml] [--seed K] [--out DIR]`: software in the loop on the wall clock
// (link/sitl_session.h): the simulator as a MAVLink vehicle on loopback UDP and `racer fly`'s
// flight side against it, with the settings of `racer simulate --seed K`. Prints simulate's
// summary (scored on the truth) plus "link", "depth_frames" and "flight" statistics.
#include <iostream>
#include <optional>

#include "racer/apps/command.h"
#include "racer/apps/run_outputs.h"
#include "racer/apps/simulate_setup.h"
#include "racer/link/sitl_session.h"

namespace racer::apps {
namespace {

struct SitlArgs {
  std::string track_file, config_dir, quadrotor_file, camera_file, planner_file, out_dir;
  int seed = 1;
  std::optional<double> timeout;  // s; unset: the simulator's default
  int threads = 2;
  std::string motion = "learnt";  // as racer simulate
  bool true_odometry = false;
  link::SitlRunOptions run;  // port, verbose
};

nlohmann::json runSitl(const SitlArgs& args) {
  const SimulateSetup setup =
      loadSimulateSetup({args.track_file, args.config_dir, args.quadrotor_file, args.camera_file});
  link::SitlRunOptions options = args.run;
  harness::ClosedLoopOptions& cl = options.closed_loop;
  cl = closedLoopOptions(setup.config_dir, args.planner_file);
  if (args.seed < 0) throw InputError("--seed: must be >= 0");
  if (args.threads < 1) throw InputError("--threads: must be >= 1");
  if (options.port < 0 || options.port > 65535) throw InputError("--port: must be 0..65535");
  if (args.motion != "learnt" && args.motion != "prior")
    throw InputError("--motion: expected learnt or prior, got '" + args.motion + "'");
  cl.sim.seed = static_cast<std::uint32_t>(args.seed);
  cl.sim.threads = args.threads;
  if (args.timeout) cl.sim.timeout = optionInRange("--timeout", *args.timeout, 1e-3, 3600.0);
  // The modes of racer simulate: learnt motion and drifting odometry unless ablated.
  cl.pipeline.tracking.prior_motion = args.motion == "prior";
  cl.sim.odometry.enabled = !args.true_odometry;
  std::string why;
  if (!cl.isValid(&why)) throw InputError("options: " + why);

  link::SitlReport report;
  try {
    report = link::runSitl(setup.track, setup.quadrotor, setup.camera, options,
                           [](const std::string& line) { std::cerr << line << std::endl; });
  } catch (const link::SitlPortError& e) {
    throw InputError(std::string("--port: ") + e.what());
  }
  nlohmann::json j = closedLoopSummaryJson(report.summary, args.seed);
  j["track"] = setup.track_file;
  j["mode"] = closedLoopModeJson(cl);
  j["mode"]["sitl"] = true;
  j.update(report.statistics);
  if (!args.out_dir.empty())
    writeRunOutputs(report.summary, j, setup.track, setup.quadrotor,
                    cl.pipeline.replanner.racing.speed_max, args.out_dir);
  if (!report.ok) setCommandExitCode(1);
  return j;
}

}  // namespace

void registerSitlCommand(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "sitl", "software in the loop: the simulator as a MAVLink vehicle, racer fly against it");
  auto args = std::make_shared<SitlArgs>();
  sub->add_option("TRACK", args->track_file,
                  "track YAML (default: <config-dir>/tracks/default.yaml)");
  sub->add_option("--seed", args->seed, "seed of the prior map, depth noise and wind");
  sub->add_option("--out", args->out_dir, "write summary.json, log.csv, plot.png, view.html here");
  sub->add_option("--port", args->run.port, "vehicle UDP port on 127.0.0.1 (default: ephemeral)");
  sub->add_option("--timeout", args->timeout, "s of race time, [0.001, 3600] (default 60)");
  sub->add_option("--threads", args->threads, "renderer rows and replanner candidates (default 2)");
  sub->add_option("--motion", args->motion,
                  "learnt (default) or prior: how moving gates are predicted (as racer simulate)");
  sub->add_flag("--true-odometry", args->true_odometry,
                "ablation: ODOMETRY carries the true state instead of drifting odometry");
  sub->add_flag("--verbose", args->run.verbose, "one progress line per accepted plan");
  sub->add_option("--config-dir", args->config_dir, "config directory (default: the source's)");
  sub->add_option("--quadrotor", args->quadrotor_file, "quadrotor YAML (overrides the track's)");
  sub->add_option("--camera", args->camera_file, "camera YAML (overrides the track's)");
  sub->add_option("--planner", args->planner_file, "planner overrides YAML (as racer simulate)");
  sub->callback([args] { runJsonCommand([args] { return runSitl(*args); }); });
}

}  // namespace racer::apps
