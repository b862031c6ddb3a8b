// `racer fly --device DEV --mavlink udp://ADDR:PORT|udpout://ADDR:PORT|serial:/dev/ttyX:BAUD
// [--track T] [--arm] [--camera C] [--out DIR]`: the runtime pipeline flying a MAVLink vehicle
// (link/flight_link.h): depth from the device as `racer live`, odometry from the autopilot,
// SET_ATTITUDE_TARGET body rates + normalised thrust at --control-rate (default 100 Hz), our
// HEARTBEAT at 1 Hz. Arming and PX4 OFFBOARD only with --arm (otherwise the pilot does both).
// Without --track the vehicle holds its start position for --duration s. Exit 0 when the run
// finished, 1 after a failsafe / timeout (one line on stderr, the JSON says which), 2 on bad
// input.
#include <atomic>
#include <csignal>
#include <iostream>

#include "racer/apps/command.h"
#include "racer/apps/fly_outputs.h"
#include "racer/apps/simulate_setup.h"
#include "racer/datasets/live.h"
#include "racer/io/loaders.h"
#include "racer/io/replay_input.h"
#include "racer/io/yaml_field.h"
#include "racer/link/transport.h"

namespace racer::apps {
namespace {

std::atomic<bool> g_interrupted{false};
extern "C" void onInterrupt(int) { g_interrupted = true; }

struct FlyArgs {
  std::string device, mavlink;
  ReplayInputOptions input_options;  // camera, track
  std::string quadrotor_file, config_dir, out_dir;
  bool arm = false;
  double control_rate = 100.0;
  double hover_throttle = -1.0;
  double duration = 10.0;  // s: without a track, how long to hold; with one, the race timeout
  double start_timeout = 5.0;
  double frame_latency = 0.0;
  double heartbeat_timeout = link::kHeartbeatTimeout;
  bool verbose = false;
};

nlohmann::json runFly(const FlyArgs& args) {
  const std::string config_dir = args.config_dir.empty() ? defaultConfigDir() : args.config_dir;
  link::LinkEndpoint endpoint;
  std::string why;
  if (!link::parseLinkEndpoint(args.mavlink, &endpoint, &why))
    throw InputError("--mavlink: " + why);
  datasets::DeviceSpec spec;
  try {
    spec = datasets::parseDeviceSpec(args.device);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("--device: ") + e.what());
  }
  std::unique_ptr<datasets::LiveDevice> device;
  std::optional<core::Track> track;
  std::string quadrotor_file = args.quadrotor_file;
  try {
    if (spec.kind == datasets::DeviceSpec::Kind::kReplay) {
      // Recorded frames at their rate; the dataset's poses are not used (odometry: the link).
      ReplayInput in = openReplayInput(spec.address, args.input_options);
      track = in.track;
      if (quadrotor_file.empty()) quadrotor_file = in.quadrotor_file;
      device = datasets::openReplay(std::move(in.frames), args.device);
    } else {
      if (args.input_options.camera_file.empty())
        throw InputError("--camera: required for " + args.device +
                         " (intrinsics, depth_scale, T_body_camera)");
      const core::PinholeCamera camera = loadCamera(args.input_options.camera_file);
      if (!args.input_options.track_file.empty()) track = loadTrack(args.input_options.track_file);
      device = spec.kind == datasets::DeviceSpec::Kind::kOpenNI2
                   ? datasets::openOpenNI2(spec.address, camera)
                   : datasets::openV4l2(spec.address, camera);
    }
  } catch (const datasets::DeviceError& e) {
    throw InputError(e.what());
  }
  if (quadrotor_file.empty()) quadrotor_file = config_dir + "/quadrotors/racer.yaml";
  const core::QuadrotorParams quadrotor = loadQuadrotor(quadrotor_file);

  link::FlightOptions options = flightOptions(config_dir);
  options.arm = args.arm;
  options.control_rate = args.control_rate;
  options.link.hover_throttle = args.hover_throttle;
  options.timeout = args.duration;
  options.start_timeout = args.start_timeout;
  options.link.heartbeat_timeout = args.heartbeat_timeout;
  if (!options.isValid(&why)) {
    // Name the option the user gave for the fields they set.
    if (why.rfind("control_rate", 0) == 0) throw InputError("--control-rate: must be >= 50 Hz");
    if (why.rfind("timeout", 0) == 0) throw InputError("--duration: must be > 0 s");
    if (why.rfind("start_timeout", 0) == 0) throw InputError("--start-timeout: must be > 0 s");
    if (why.rfind("link.hover_throttle", 0) == 0) throw InputError("--hover-throttle: " + why);
    if (why.rfind("link.heartbeat_timeout", 0) == 0)
      throw InputError("--heartbeat-timeout: must be > 0 s");
    throw InputError("options: " + why);
  }
  if (!(args.frame_latency >= 0.0 && args.frame_latency < 1.0))
    throw InputError("--frame-latency: must be in [0, 1) s");
  std::unique_ptr<link::Transport> transport;
  try {
    transport = link::openTransport(endpoint);
  } catch (const std::runtime_error& e) {
    throw InputError(std::string("--mavlink: ") + e.what());
  }

  link::FlightSession session(*transport, quadrotor, device->camera(), track, options,
                              link::flightExecutor());
  session.setLog([](const std::string& line) { std::cerr << line << std::endl; }, args.verbose);
  std::cerr << "fly " << args.device << " over " << transport->describe()
            << (track ? ", track " + std::to_string(track->gates.size()) + " gates"
                      : ", no track: hold")
            << (args.arm ? ", --arm" : ", the pilot arms") << std::endl;
  link::FlightRunOptions run_options;
  run_options.frame_latency = args.frame_latency;
  g_interrupted = false;
  const auto previous = std::signal(SIGINT, onInterrupt);
  const link::FlightRun run = link::runFlight(session, device.get(), run_options,
                                              [](double) { return g_interrupted.load(); });
  std::signal(SIGINT, previous);

  nlohmann::json j = flightJson(run, transport->describe());
  j["device"] = args.device;
  j["armed_by_us"] = args.arm;
  if (!args.out_dir.empty()) {
    const harness::RunSummary s = flightRunSummary(run.result);
    writeRunOutputs(s, j, track.value_or(core::Track{}), quadrotor,
                    options.pipeline.replanner.racing.speed_max, args.out_dir);
    writeFlightDetections(run.result, args.out_dir);
  }
  if (!run.result.ok()) {
    std::cerr << "fly: " << run.result.reason << std::endl;
    setCommandExitCode(1);
  }
  return j;
}

}  // namespace

void registerFlyCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("fly", "fly a PX4 vehicle over MAVLink with the live pipeline");
  auto args = std::make_shared<FlyArgs>();
  sub->add_option("--device", args->device,
                  "openni2[:URI] | v4l2:/dev/videoN (Z16) | replay:DATASET (recorded rate)")
      ->required();
  sub->add_option("--mavlink", args->mavlink,
                  "udp://ADDR:PORT (bind, answer the first sender) | udpout://ADDR:PORT | "
                  "serial:/dev/ttyX:BAUD")
      ->required();
  sub->add_option("--track", args->input_options.track_file, "prior map / track YAML");
  sub->add_option("--camera", args->input_options.camera_file,
                  "camera YAML (devices: required; replay: default DATASET/camera.yaml)");
  sub->add_flag("--arm", args->arm, "arm and switch PX4 to OFFBOARD ourselves");
  sub->add_option("--control-rate", args->control_rate,
                  "Hz of SET_ATTITUDE_TARGET (default 100, at least 50)");
  sub->add_option("--hover-throttle", args->hover_throttle,
                  "normalised hover throttle (PX4 MPC_THR_HOVER; default m g / thrust_max)");
  sub->add_option("--duration", args->duration,
                  "s: race timeout; without --track, how long to hold (default 10)");
  sub->add_option("--start-timeout", args->start_timeout,
                  "s to connect, then to be armed in offboard (default 5)");
  sub->add_option("--heartbeat-timeout", args->heartbeat_timeout,
                  "s without an autopilot HEARTBEAT = failsafe (default 0.95: fires within 1 s; "
                  "needs the autopilot's HEARTBEAT at >= 2 Hz)");
  sub->add_option("--frame-latency", args->frame_latency,
                  "s from exposure to arrival of a depth frame (default 0)");
  sub->add_option("--quadrotor", args->quadrotor_file, "quadrotor YAML (thrust map, planner)");
  sub->add_option("--config-dir", args->config_dir, "config directory (default: the source's)");
  sub->add_flag("--verbose", args->verbose, "one progress line per accepted plan");
  sub->add_option("--out", args->out_dir,
                  "write summary.json, detections.jsonl, log.csv, plot.png, view.html here");
  sub->callback([args] { runJsonCommand([args] { return runFly(*args); }); });
}

}  // namespace racer::apps
