// `racer fly --device DEV --mavlink URL [--track T] [--arm]`: the runtime pipeline flying a MAVLink
// vehicle (link/flight_link.h): depth from the device as `racer live`, odometry from the
// autopilot, SET_ATTITUDE_TARGET out. Exit 0 when the run finished, 1 after a failsafe or timeout
// (one line on stderr, the JSON says which), 2 on bad input.
#include <atomic>
#include <csignal>
#include <iostream>

#include "racer/apps/command.h"
#include "racer/apps/run_outputs.h"
#include "racer/apps/simulate_setup.h"
#include "racer/datasets/live.h"
#include "racer/io/loaders.h"
#include "racer/io/replay_input.h"
#include "racer/link/flight_report.h"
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
  double control_rate = 100.0, hover_throttle = -1.0, duration = 10.0, start_timeout = 5.0;
  double frame_latency = 0.0, heartbeat_timeout = link::kHeartbeatTimeout;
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

  link::FlightOptions options;
  options.pipeline = pipelineOptions(config_dir);  // the flight planner settings, as racer live
  options.arm = args.arm;
  options.control_rate = args.control_rate;
  options.link.hover_throttle = args.hover_throttle;
  options.timeout = args.duration;
  options.start_timeout = args.start_timeout;
  options.link.heartbeat_timeout = args.heartbeat_timeout;
  if (!options.isValid(&why)) {
    // Name the option the user gave for the fields they set.
    for (const auto& [field, option] : {std::pair{"control_rate", "--control-rate"},
                                        {"timeout", "--duration"},
                                        {"start_timeout", "--start-timeout"},
                                        {"link.hover_throttle", "--hover-throttle"},
                                        {"link.heartbeat_timeout", "--heartbeat-timeout"}})
      if (why.rfind(std::string(field) + ":", 0) == 0)
        throw InputError(option + why.substr(why.find(':')));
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

  const link::FlightRunOptions run_options{false, args.frame_latency};
  const auto previous = std::signal(SIGINT, onInterrupt);
  const link::FlightRun run = link::fly(
      *transport, quadrotor, *device, track, options, run_options, args.verbose,
      [](const std::string& line) { std::cerr << line << std::endl; },
      [](double) { return g_interrupted.load(); });
  std::signal(SIGINT, previous);

  nlohmann::json j = link::flightJson(run, transport->describe());
  j["device"] = args.device;
  j["armed_by_us"] = args.arm;
  if (!args.out_dir.empty()) {
    writeRunOutputs(link::flightRunSummary(run.result), j, track.value_or(core::Track{}), quadrotor,
                    options.pipeline.replanner.racing.speed_max, args.out_dir);
    std::ofstream jsonl = openDetectionsJsonl(args.out_dir);
    for (const nlohmann::json& line : link::detectionsJson(run.result))
      jsonl << line.dump() << '\n';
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
                  "s without an autopilot HEARTBEAT = failsafe (default 0.95; needs >= 2 Hz)");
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
