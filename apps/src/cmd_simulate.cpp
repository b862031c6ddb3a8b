// `racer simulate [TRACK.yaml] [--seed K] [--seeds K..L] [--out DIR] [--known-gates]
// [--measured-latency] [--drop-frames F] [--detection-latency S]`: the closed loop of
// racer::harness::ClosedLoop around the runtime pipeline, on simulated time. This file only
// parses, resolves files and prints.
//
// Files: with no TRACK, <config-dir>/tracks/default.yaml. The track may name its quadrotor and
// camera with the optional keys `quadrotor:` and `camera:` (relative to the track file);
// otherwise <config-dir>/quadrotors/racer.yaml and <config-dir>/cameras/d435_640x480.yaml.
// --quadrotor / --camera override both.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numeric>
#include <optional>

#include "racer/apps/command.h"
#include "racer/apps/run_outputs.h"
#include "racer/apps/simulate_setup.h"
#include "racer/harness/batch.h"
#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/io/yaml_field.h"

namespace racer::apps {
namespace {

struct SimulateArgs {
  std::string track_file;
  std::string config_dir;  // empty: defaultConfigDir()
  std::string quadrotor_file, camera_file;
  std::string planner_file;  // overrides of <config-dir>/planner.yaml
  int seed = 1;
  std::string seeds;  // "K..L"
  std::string out_dir;
  bool known_gates = false;
  bool measured_latency = false;
  double drop_frames = 0.0;
  // Unset optional values keep the defaults of the options files; a given value must lie in the
  // option's documented range (optionInRange in runSimulate; NaN and Inf are out of range).
  std::optional<double> detection_latency;
  std::optional<double> timeout;
  int threads = 2;
  bool verbose = false;
  std::optional<double> speed_limit;
  bool stop_at_horizon = false;
  int horizon = 0;                // 0: planner.yaml's
  bool learn_motion = false;      // accepted for compatibility: the same as --motion learnt
  std::string motion = "learnt";  // learnt | prior
  bool true_odometry = false;
  std::optional<double> odometry_drift;    // fraction of the distance flown
  std::optional<double> odometry_latency;  // s
  std::optional<double> obstacle_margin;   // m
  std::string faults = "none";             // none | mix
};

nlohmann::json stats(std::vector<double> v) {
  if (v.empty()) return nullptr;
  std::sort(v.begin(), v.end());
  const double mean = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  double var = 0.0;
  for (double x : v) var += (x - mean) * (x - mean);
  const std::size_t n = v.size();
  return {{"count", n},
          {"mean", mean},
          {"std", n > 1 ? std::sqrt(var / (n - 1)) : 0.0},
          {"median", n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2])},
          {"min", v.front()},
          {"max", v.back()}};
}

nlohmann::json runSimulate(const SimulateArgs& in) {
  const SimulateSetup setup =
      loadSimulateSetup({in.track_file, in.config_dir, in.quadrotor_file, in.camera_file});
  const SimulateArgs& args = in;
  const std::string& track_file = setup.track_file;
  const core::Track& track = setup.track;
  const core::QuadrotorParams& quadrotor = setup.quadrotor;
  const core::PinholeCamera& camera = setup.camera;

  harness::ClosedLoopOptions options = closedLoopOptions(setup.config_dir, args.planner_file);
  if (!(args.drop_frames >= 0.0 && args.drop_frames < 1.0))
    throw InputError("--drop-frames: must be in [0, 1) (got " + formatNumber(args.drop_frames) +
                     ")");
  if (args.threads < 1) throw InputError("--threads: must be >= 1");
  if (args.horizon < 0) throw InputError("--horizon: must be >= 1");
  harness::SimOptions& sim = options.sim;
  if (args.faults != "none" && args.faults != "mix")
    throw InputError("--faults: expected none or mix, got '" + args.faults + "'");
  sim.fault_mix = args.faults == "mix";
  if (sim.fault_mix && (args.drop_frames != 0.0 || args.detection_latency))
    throw InputError(
        "--faults: mix draws the dropped frames and latency itself (drop "
        "--drop-frames / --detection-latency)");
  sim.known_gates = args.known_gates;
  sim.measured_latency = args.measured_latency;
  sim.drop_frames = args.drop_frames;
  // Documented ranges of the optional numbers (finite; the simulated-time limit keeps a hovering
  // run bounded).
  if (args.detection_latency)
    sim.detection_latency = optionInRange("--detection-latency", *args.detection_latency, 0.0, 1.0);
  if (args.timeout) sim.timeout = optionInRange("--timeout", *args.timeout, 1e-3, 3600.0);
  runtime::PipelineOptions& pipeline = options.pipeline;
  // --speed-limit sets the speed bound of local and global plans (0: none). The known-gates
  // ablation keeps the flight settings' bound too: without it the default track's replans
  // fly 15 m/s into turns they cannot make (config/planner_split_s.yaml lifts it for Split-S).
  if (args.speed_limit)
    pipeline.replanner.racing.speed_max = pipeline.global.speed_max =
        optionInRange("--speed-limit", *args.speed_limit, 0.0, 100.0);
  if (args.horizon > 0) pipeline.replanner.horizon = args.horizon;
  if (args.stop_at_horizon) pipeline.replanner.racing.free_tail = false;
  if (args.motion != "learnt" && args.motion != "prior")
    throw InputError("--motion: expected learnt or prior, got '" + args.motion + "'");
  if (args.learn_motion && args.motion == "prior")
    throw InputError("--learn-motion: contradicts --motion prior");
  pipeline.tracking.prior_motion = args.motion == "prior";
  sim.odometry.enabled = !args.true_odometry;
  if (args.odometry_drift)
    sim.odometry.drift_per_distance =
        optionInRange("--odometry-drift", *args.odometry_drift, 0.0, 1.0);
  if (args.odometry_latency) {
    sim.odometry.latency = optionInRange("--odometry-latency", *args.odometry_latency, 0.0, 1.0);
    sim.odometry.history = std::max(sim.odometry.history, sim.odometry.latency);
  }
  if (args.obstacle_margin)
    pipeline.replanner.racing.obstacle_margin =
        optionInRange("--obstacle-margin", *args.obstacle_margin, 0.0, 10.0);

  int first = args.seed, last = args.seed;
  const bool batch = !args.seeds.empty();
  if (batch) {
    const auto dots = args.seeds.find("..");
    try {
      if (dots == std::string::npos) throw std::invalid_argument("no ..");
      first = std::stoi(args.seeds.substr(0, dots));
      last = std::stoi(args.seeds.substr(dots + 2));
    } catch (const std::exception&) {
      throw InputError("--seeds: expected K..L (e.g. 1..20), got '" + args.seeds + "'");
    }
    if (last < first || first < 0) throw InputError("--seeds: expected 0 <= K <= L");
  }
  if (first < 0) throw InputError("--seed: must be >= 0");

  {  // the batch runs the same options (one thread each)
    std::string why;
    if (!options.isValid(&why)) throw InputError("options: " + why);
  }
  if (!batch) {
    options.sim.seed = static_cast<std::uint32_t>(first);
    options.sim.threads = args.threads;
    const harness::ClosedLoop loop(track, quadrotor, camera, options);
    const harness::RunSummary s =
        loop.run([](const std::string& line) { std::cerr << line << std::endl; }, args.verbose);
    nlohmann::json j = closedLoopSummaryJson(s, first);
    j["track"] = track_file;
    j["mode"] = closedLoopModeJson(options);
    if (!args.out_dir.empty())
      writeRunOutputs(s, j, track, quadrotor, options.pipeline.replanner.racing.speed_max,
                      args.out_dir);
    return j;
  }

  // Monte-Carlo batch: per-seed JSON (and files) as each run ends, so nothing is lost.
  harness::BatchOptions batch_options;
  batch_options.first_seed = static_cast<std::uint32_t>(first);
  batch_options.last_seed = static_cast<std::uint32_t>(last);
  batch_options.threads = args.threads;
  std::string why;
  if (!batch_options.isValid(&why))
    throw InputError(why.rfind("last_seed", 0) == 0 ? "--seeds: expected K <= L" : "--" + why);
  std::vector<nlohmann::json> runs(batch_options.count());
  const harness::RunObserver observe = [&](std::uint32_t seed, const harness::RunSummary& s,
                                           const harness::BatchProgress& p) {
    nlohmann::json j = closedLoopSummaryJson(s, static_cast<int>(seed));
    if (!args.out_dir.empty())
      writeRunOutputs(s, j, track, quadrotor, options.pipeline.replanner.racing.speed_max,
                      args.out_dir + "/seed_" + std::to_string(seed));
    std::cerr << "[" << p.done << "/" << p.total << ", " << p.completed << " completed, "
              << core::formatFixed(p.seconds_left, 0) << " s left] seed " << seed << ": "
              << (s.completed ? "completed" : "FAILED (" + s.failure + ")") << ", lap "
              << core::formatFixed(s.lap_time) << " s, " << s.gates_passed << "/" << s.gates_total
              << " gates, replan median " << core::formatFixed(s.replan_ms.median) << " ms, wall "
              << core::formatFixed(s.wall_s, 1) << " s" << std::endl;
    runs[seed - batch_options.first_seed] = std::move(j);
  };
  const harness::BatchSummary b =
      harness::runBatch(track, quadrotor, camera, options, batch_options, observe);

  nlohmann::json j;
  j["track"] = track_file;
  j["seeds"] = {first, last};
  j["runs"] = b.runs;
  j["completed"] = b.completed;
  j["completion_rate"] = double(b.completed) / b.runs;
  j["failures_by_cause"] = b.failures_by_cause;
  j["prediction_error"] = predictionErrorJson(b.prediction_errors);
  j["mode"] = closedLoopModeJson(options);
  j["collisions"] = b.collisions;
  j["safe_stops"] = b.safe_stops;
  j["lap_time"] = stats(b.lap_times);
  j["replan_ms_median"] = stats(b.replan_medians);
  j["wall_s"] = stats(b.wall_s);
  j["per_seed"] = runs;
  if (!args.out_dir.empty()) {
    std::filesystem::create_directories(args.out_dir);
    writeJsonFile(j, args.out_dir + "/summary.json");
  }
  return j;
}

}  // namespace

void registerSimulateCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("simulate", "closed-loop race on simulated time with perception");
  auto args = std::make_shared<SimulateArgs>();
  sub->add_option("TRACK", args->track_file,
                  "track YAML (default: <config-dir>/tracks/default.yaml)");
  sub->add_option("--seed", args->seed, "seed of the prior map, depth noise, dropped frames, wind");
  sub->add_option("--seeds", args->seeds, "Monte-Carlo batch over seeds K..L (2 runs in parallel)");
  sub->add_option("--out", args->out_dir, "write summary.json, log.csv and plot.png here");
  sub->add_flag("--known-gates", args->known_gates,
                "perception off: the planner uses the true gate and obstacle motions");
  sub->add_flag("--measured-latency", args->measured_latency,
                "apply the measured detection / planning compute time on the simulated clock");
  sub->add_option("--drop-frames", args->drop_frames, "fraction of depth frames lost, [0, 1)");
  sub->add_option("--faults", args->faults,
                  "none (default) or mix: each seed draws a fault profile (frames dropped up to "
                  "40 %, detection latency up to 150 ms, false gate detections, an odometry "
                  "jump in 1 of 4 runs, up to 20 % of replans failing); the JSON gives it");
  sub->add_option("--detection-latency", args->detection_latency,
                  "fixed detection latency on the simulated clock, s, [0, 1] (default 0.03)");
  sub->add_option("--timeout", args->timeout,
                  "simulated-time limit of one run, s, [0.001, 3600] (default 60)");
  sub->add_option("--threads", args->threads, "threads (batch: parallel runs), default 2");
  sub->add_option("--speed-limit", args->speed_limit,
                  "speed bound of the plans, m/s, [0, 100] (default: planner_flight.yaml's, 9; 0: "
                  "none)");
  sub->add_option("--horizon", args->horizon,
                  "gates ahead of each local replan (default: planner.yaml's, 2)");
  sub->add_flag("--stop-at-horizon", args->stop_at_horizon,
                "local plans end at rest at their last gate instead of with a free velocity");
  sub->add_option("--obstacle-margin", args->obstacle_margin,
                  "obstacle margin of the local plans, m, [0, 10] (default: planner.yaml's)");
  sub->add_option("--motion", args->motion,
                  "how moving gates and obstacles are predicted: learnt (default; from "
                  "detections, the map gives only speed/excursion bounds) or prior (ablation: "
                  "the track file's true pattern plus a tracked offset)");
  sub->add_flag("--learn-motion", args->learn_motion, "the same as --motion learnt (the default)");
  sub->add_flag("--true-odometry", args->true_odometry,
                "ablation: perception and control get the true state instead of drifting "
                "odometry");
  sub->add_option(
      "--odometry-drift", args->odometry_drift,
      "odometry position drift, fraction of the distance flown, [0, 1] (default 0.005)");
  sub->add_option("--odometry-latency", args->odometry_latency,
                  "odometry latency, s, [0, 1] (default 0.010; propagated to now with the IMU "
                  "model)");
  sub->add_flag("--verbose", args->verbose, "one progress line per accepted plan");
  sub->add_option("--config-dir", args->config_dir, "config directory (default: the source's)");
  sub->add_option("--quadrotor", args->quadrotor_file, "quadrotor YAML (overrides the track's)");
  sub->add_option("--planner", args->planner_file,
                  "planner overrides YAML (keys of planner.yaml, on top of it)");
  sub->add_option("--camera", args->camera_file, "camera YAML (overrides the track's)");
  sub->callback([args] { runJsonCommand([args] { return runSimulate(*args); }); });
}

}  // namespace racer::apps
