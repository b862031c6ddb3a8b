// `racer sitl [TRACK.yaml] [--seed K] [--out DIR]`: software in the loop on the wall clock. The
// quadrotor simulator runs as a MAVLink vehicle on its own threads (link/sitl.h: SimVehicle on
// IPv4 loopback UDP, the depth renderer delivering frames through an in-process FrameChannel),
// and the flight side is `racer fly`'s code path unchanged (link::FlightSession, runFlight,
// `--mavlink udpout://127.0.0.1:PORT --arm`) with the same prior map, planner and controller
// settings as `racer simulate --seed K`. Prints `racer simulate`'s summary (scored on the truth)
// plus "link", "depth_frames" and "flight" statistics. ODOMETRY carries the true state through
// the odometry error model of `racer simulate` (same seed), or the truth with --true-odometry.
#include <filesystem>
#include <iostream>
#include <thread>

#include "racer/apps/command.h"
#include "racer/apps/fly_outputs.h"
#include "racer/apps/simulate_setup.h"
#include "racer/io/loaders.h"
#include "racer/io/yaml_field.h"
#include "racer/link/sitl.h"
#include "racer/link/transport.h"

namespace racer::apps {
namespace {

/// s the flight side gets to end by itself after the simulator's lap ended.
constexpr double kFlightGrace = 0.5;

struct SitlArgs {
  std::string track_file, config_dir, quadrotor_file, camera_file, planner_file, out_dir;
  int seed = 1;
  int port = 0;  // vehicle UDP port on 127.0.0.1 (0: ephemeral)
  double timeout = -1.0;
  int threads = 2;
  std::string motion = "learnt";  // as racer simulate
  bool true_odometry = false;
  bool verbose = false;
};

// The flight's reference and gate estimates into the true-state log (nearest flight row).
void mergeFlightLog(const link::FlightResult& flight, double offset, harness::RunSummary* s) {
  std::size_t k = 0;
  const std::vector<link::FlightLogRow>& rows = flight.log;
  if (rows.empty()) return;
  for (harness::LogRow& row : s->log) {
    while (k + 1 < rows.size() &&
           std::abs(rows[k + 1].t + offset - row.t) <= std::abs(rows[k].t + offset - row.t))
      ++k;
    row.p_ref_world = rows[k].p_ref_world;
    row.next_gate_estimate = rows[k].next_gate_estimate;
  }
}

nlohmann::json runSitl(const SitlArgs& args) {
  const SimulateSetup setup =
      loadSimulateSetup({args.track_file, args.config_dir, args.quadrotor_file, args.camera_file});
  harness::ClosedLoopOptions cl = closedLoopOptions(setup.config_dir, args.planner_file);
  if (args.seed < 0) throw InputError("--seed: must be >= 0");
  if (args.threads < 1) throw InputError("--threads: must be >= 1");
  if (args.port < 0 || args.port > 65535) throw InputError("--port: must be 0..65535");
  cl.sim.seed = static_cast<std::uint32_t>(args.seed);
  cl.sim.threads = args.threads;
  if (args.timeout > 0.0) cl.sim.timeout = args.timeout;
  // The modes of racer simulate: learnt motion and drifting odometry unless ablated.
  if (args.motion != "learnt" && args.motion != "prior")
    throw InputError("--motion: expected learnt or prior, got '" + args.motion + "'");
  cl.pipeline.tracking.prior_motion = args.motion == "prior";
  cl.sim.odometry.enabled = !args.true_odometry;
  std::string why;
  if (!cl.isValid(&why)) throw InputError("options: " + why);

  // The vehicle: the simulator behind a loopback UDP port, frames through a channel.
  link::UdpOptions vehicle_udp;
  vehicle_udp.bind_address = "127.0.0.1";
  vehicle_udp.bind_port = args.port;
  std::unique_ptr<link::UdpTransport> vehicle_transport;
  try {
    vehicle_transport = std::make_unique<link::UdpTransport>(vehicle_udp);
  } catch (const std::runtime_error& e) {
    throw InputError(std::string("--port: ") + e.what());
  }
  link::FrameChannel channel(setup.camera);
  link::SitlOptions sitl;
  sitl.sim = cl.sim;
  sitl.scoring = cl.scoring;
  link::SitlVehicle vehicle(setup.track, setup.quadrotor, setup.camera, sitl, *vehicle_transport,
                            channel);

  // The flight side: racer fly's path with --mavlink udpout://127.0.0.1:PORT --arm.
  const std::string url = "udpout://127.0.0.1:" + std::to_string(vehicle_transport->localPort());
  link::LinkEndpoint endpoint;
  if (!link::parseLinkEndpoint(url, &endpoint, &why)) throw std::runtime_error(url + ": " + why);
  std::unique_ptr<link::Transport> transport = link::openTransport(endpoint);
  link::FlightOptions options = flightOptions(setup.config_dir);
  options.pipeline = cl.pipeline;  // as racer simulate (with --planner overrides)
  options.pipeline.threads = cl.sim.threads;
  options.controller = cl.controller;
  options.arm = true;
  options.timeout = cl.sim.timeout;
  // The lap is judged on the truth (1 m around the finish); the flight side judges its own end on
  // drifting odometry and then lands. Ending it within half that radius lets the truth reach
  // the finish first unless the drift exceeds 0.5 m (it is ~0.005 of the distance flown).
  options.finish_radius = 0.5 * cl.scoring.finish_radius;
  const core::Track prior =
      harness::priorMap(setup.track, cl.sim.seed, options.pipeline.tracking.prior_motion);
  link::FlightSession session(*transport, setup.quadrotor, setup.camera, prior, options,
                              link::flightExecutor());
  session.setLog([](const std::string& line) { std::cerr << line << std::endl; }, args.verbose);
  std::cerr << "sitl " << setup.track_file << " seed " << args.seed << ": vehicle on "
            << vehicle_transport->describe() << ", flight side " << url << std::endl;

  vehicle.start();
  link::FlightRunOptions run_options;
  run_options.device_stamps_steady = true;
  const link::FlightRun run = link::runFlight(session, &channel, run_options, [&](double now) {
    return vehicle.lapEnded() && now > vehicle.lapEndedAt() + kFlightGrace;
  });
  // The flight may end first (its own finish on the estimate): let the vehicle score the end.
  for (int i = 0; i < 100 && !vehicle.lapEnded(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  vehicle.stop();
  const link::SitlResult v = vehicle.result();
  if (!v.summary.completed)
    std::cerr << "sitl: FAILED: "
              << (v.summary.failure.empty() ? run.result.reason : v.summary.failure) << std::endl;

  harness::RunSummary s = v.summary;
  if (!v.raced && s.failure.empty()) s.failure = "the vehicle never raced: " + run.result.reason;
  // Flight race time -> world time (the flight started racing when the ack arrived).
  const double offset =
      v.raced && run.result.race_start > 0.0 ? run.result.race_start - v.race_start : 0.0;
  addFlightToSummary(run.result, offset, &s);
  mergeFlightLog(run.result, offset, &s);
  for (const core::Gate& g : prior.gates) s.prior_gate_centers.push_back(g.center);
  s.frames_dropped = static_cast<int>(v.frames_late + v.frames_replaced + run.frames.dropped);

  nlohmann::json j = closedLoopSummaryJson(s, args.seed);
  j["track"] = setup.track_file;
  j["mode"] = closedLoopModeJson(cl);
  j["mode"]["sitl"] = true;
  nlohmann::json flight = flightJson(run, url);
  nlohmann::json& l = flight["link"];
  // Both ends' parsers: CRC errors and sequence gaps seen by the vehicle too.
  l["vehicle_crc_errors"] = v.vehicle.parser.crc_errors;
  l["vehicle_sequence_gaps"] = v.vehicle.parser.sequence_gaps;
  l["vehicle_setpoints_received"] = v.vehicle.setpoints_received;
  l["vehicle_odometry_sent"] = v.vehicle.odometry_sent;
  l["odometry_rate_hz"] = s.sim_time > 0.0 ? v.vehicle.odometry_sent / v.summary.wall_s : 0.0;
  j["link"] = l;
  flight["frames"]["rendered"] = v.frames_rendered;
  flight["frames"]["late"] = v.frames_late;
  flight["frames"]["replaced_in_channel"] = v.frames_replaced;
  j["depth_frames"] = flight["frames"];
  j["flight"] = {{"phase", flight["phase"]},
                 {"reason", flight["reason"]},
                 {"race_time", flight["race_time"]},
                 {"odometry_jumps", flight["odometry_jumps"]},
                 {"race_start_offset_ms", offset * 1e3}};
  if (!args.out_dir.empty())
    writeRunOutputs(s, j, setup.track, setup.quadrotor, options.pipeline.replanner.racing.speed_max,
                    args.out_dir);
  // A flight side that ended by itself in a failsafe, or a vehicle that never raced: no result.
  const bool stopped_by_us = run.result.reason == "stopped";
  if (!v.raced || (run.result.phase == link::FlightPhase::kFailsafe && !stopped_by_us))
    setCommandExitCode(1);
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
  sub->add_option("--port", args->port, "vehicle UDP port on 127.0.0.1 (default: ephemeral)");
  sub->add_option("--timeout", args->timeout, "s of race time (default 60)");
  sub->add_option("--threads", args->threads, "renderer rows and replanner candidates (default 2)");
  sub->add_option("--motion", args->motion,
                  "learnt (default) or prior: how moving gates are predicted (as racer simulate)");
  sub->add_flag("--true-odometry", args->true_odometry,
                "ablation: ODOMETRY carries the true state instead of drifting odometry");
  sub->add_flag("--verbose", args->verbose, "one progress line per accepted plan");
  sub->add_option("--config-dir", args->config_dir, "config directory (default: the source's)");
  sub->add_option("--quadrotor", args->quadrotor_file, "quadrotor YAML (overrides the track's)");
  sub->add_option("--camera", args->camera_file, "camera YAML (overrides the track's)");
  sub->add_option("--planner", args->planner_file, "planner overrides YAML (as racer simulate)");
  sub->callback([args] { runJsonCommand([args] { return runSitl(*args); }); });
}

}  // namespace racer::apps
