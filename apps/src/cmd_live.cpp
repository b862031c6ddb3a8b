// `racer live --device openni2[:URI] | v4l2:/dev/videoN | replay:DATASET [--camera CAMERA.yaml]
// [--track TRACK.yaml] [--pose px py pz qw qx qy qz] [--duration S] [--overload K] [--out DIR]`:
// a depth stream in real time (wall clock) through the runtime pipeline (runtime/replay.h), the
// planner on its own thread so that a slow solve does not cost frames. The
// grabber keeps only the newest frame; frames that arrive while one is processed replace the
// waiting one and are counted as dropped (datasets/live.h), so latency stays bounded under load.
// Odometry: replay uses the dataset's poses; devices a constant pose (--pose, default identity).
#include <filesystem>
#include <fstream>
#include <iostream>

#include "racer/apps/command.h"
#include "racer/apps/json_commands.h"
#include "racer/apps/replay_json.h"
#include "racer/apps/simulate_setup.h"
#include "racer/datasets/live.h"
#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/io/replay_input.h"
#include "racer/io/yaml_field.h"
#include "racer/runtime/replay.h"

namespace racer::apps {
namespace {
namespace fs = std::filesystem;

/// s of wall clock a device runs when --duration is not given (devices never end by themselves).
constexpr double kDefaultDeviceDuration = 10.0;

struct LiveArgs {
  std::string device;
  ReplayInputOptions input_options;  // camera, track; topics for replay:FILE.bag
  std::vector<double> pose;          // px py pz qw qx qy qz for devices
  std::string quadrotor_file;
  std::string config_dir;
  double duration = 0.0;  // s; 0: replay the whole dataset / kDefaultDeviceDuration
  int overload = 1;
  runtime::ThreadedExecutorOptions planner_thread;  // --plan-overload, --plan-min-ms
  double speed = 1.0;
  double max_pose_gap = 0.1;  // s, as racer replay
  double grab_timeout = 2.0;  // s
  bool no_replan = false;
  std::string out_dir;
};

nlohmann::json runLive(const LiveArgs& args) {
  if (!(args.max_pose_gap > 0.0)) throw InputError("--max-pose-gap: must be > 0");
  datasets::LiveLoopOptions loop;
  loop.duration = args.duration;
  loop.overload = args.overload;
  loop.grab_timeout = args.grab_timeout;
  std::string why;
  if (!loop.isValid(&why)) throw InputError("--" + why);  // "duration: ..." -> "--duration: ..."
  datasets::DeviceSpec spec;
  try {
    spec = datasets::parseDeviceSpec(args.device);
  } catch (const std::invalid_argument& e) {
    throw InputError(e.what());
  }
  const std::string config_dir = args.config_dir.empty() ? defaultConfigDir() : args.config_dir;

  std::unique_ptr<datasets::LiveDevice> device;
  std::unique_ptr<datasets::OdometrySource> odometry;
  std::optional<core::Track> track;
  std::string quadrotor_file = args.quadrotor_file;
  std::string odometry_name;
  try {
    if (spec.kind == datasets::DeviceSpec::Kind::kReplay) {
      if (!args.pose.empty()) throw InputError("--pose: not used with replay (dataset poses)");
      ReplayInput in = openReplayInput(spec.address, args.input_options);
      track = in.track;
      if (quadrotor_file.empty()) quadrotor_file = in.quadrotor_file;
      datasets::ReplayDeviceOptions replay;
      replay.speed = args.speed;
      if (!replay.isValid(&why)) throw InputError("--" + why);
      device = datasets::openReplay(std::move(in.frames), args.device, replay);
      odometry =
          std::make_unique<datasets::PoseHistoryOdometry>(std::move(in.poses), args.max_pose_gap);
      odometry_name = "dataset poses";
    } else {
      if (args.input_options.camera_file.empty())
        throw InputError("--camera: required for " + args.device +
                         " (intrinsics, depth_scale, T_body_camera)");
      const core::PinholeCamera camera = loadCamera(args.input_options.camera_file);
      if (!args.input_options.track_file.empty()) track = loadTrack(args.input_options.track_file);
      if (spec.kind == datasets::DeviceSpec::Kind::kOpenNI2)
        device = datasets::openOpenNI2(spec.address, camera);
      else
        device = datasets::openV4l2(spec.address, camera);
      odometry =
          std::make_unique<datasets::ConstantOdometry>(bodyPoseArgument(args.pose, "--pose"));
      odometry_name = args.pose.empty() ? "constant identity pose" : "constant --pose";
      if (loop.duration == 0.0) loop.duration = kDefaultDeviceDuration;
    }
  } catch (const datasets::DeviceError& e) {
    throw InputError(e.what());  // one line naming the device
  }
  const core::PinholeCamera camera = device->camera();
  if (quadrotor_file.empty()) quadrotor_file = config_dir + "/quadrotors/racer.yaml";
  std::optional<core::QuadrotorParams> quadrotor;
  if (!args.no_replan && track) quadrotor = loadQuadrotor(quadrotor_file);

  if (!args.planner_thread.isValid(&why))  // "repetitions: ..." -> "--plan-overload: ..."
    throw InputError(
        std::string(why.rfind("repetitions", 0) == 0 ? "--plan-overload" : "--plan-min-ms") +
        why.substr(why.find(':')));
  runtime::ReplayOptions options;
  options.pipeline = pipelineOptions(config_dir);
  // The planner's thread solves its candidates one after another: the frame thread keeps a
  // core of a 2-core companion computer to itself.
  options.pipeline.threads = 1;
  options.replan = !args.no_replan;
  runtime::ReplaySession session(camera, track, std::nullopt, quadrotor, options,
                                 runtime::threadedExecutor(args.planner_thread));

  std::ofstream jsonl;
  if (!args.out_dir.empty()) jsonl = openDetectionsJsonl(args.out_dir);
  std::cerr << "live " << args.device << ": " << camera.width << "x" << camera.height
            << ", odometry: " << odometry_name << ", overload " << args.overload << std::endl;

  int without_pose = 0;
  std::vector<std::string> lines;  // detections.jsonl, written after the loop (no I/O in it)
  const datasets::LiveProcess process = [&](const datasets::LiveFrame& frame, int repetition) {
    const std::optional<Eigen::Isometry3d> world_T_body = odometry->poseAt(frame.image.t);
    if (!world_T_body) {
      if (repetition == 0) ++without_pose;
      return;
    }
    // Overload repetitions re-run the detector (the per-frame cost) without feeding the tracks
    // twice, so results equal those of overload 1 for the frames that were processed.
    if (repetition > 0) {
      session.detectOnly(depthView(frame.image), *world_T_body);
      return;
    }
    const runtime::ReplayFrame r = session.process(depthView(frame.image), *world_T_body);
    if (!jsonl.is_open()) return;
    nlohmann::json line = frameJson(r, frame.image.origin, track);
    line["sequence"] = frame.sequence;
    lines.push_back(line.dump());
  };

  // The global reference is solved at the start pose before the stream starts (a race's
  // start: the drone waits on the line), not on the first frame, which would cost frames.
  if (const std::optional<datasets::StampedPose> at_start = odometry->start())
    session.start(at_start->world_T_body, at_start->t);
  datasets::LiveStats stats;
  try {
    stats = datasets::runLiveLoop(*device, process, loop);
  } catch (const datasets::DeviceError& e) {
    throw InputError(e.what());
  }
  for (const std::string& line : lines) jsonl << line << '\n';

  const runtime::ReplaySummary s = session.summary();
  nlohmann::json j;
  j["device"] = args.device;
  j["odometry"] = odometry_name;
  j["overload"] = args.overload;
  j["stop_reason"] = stats.stop_reason;
  j["wall_s"] = stats.wall_s;
  j["frames_captured"] = stats.captured;
  j["frames_processed"] = stats.processed;
  j["frames_dropped"] = stats.dropped;
  j["drop_rate"] = stats.dropRate();
  j["frames_without_pose"] = without_pose;
  j["driver_drops"] = stats.driver_drops;
  j["capture_rate_hz"] = stats.wall_s > 0 ? stats.captured / stats.wall_s : 0.0;
  // Load = processing time per frame / frame interval (> 1: the device outruns processing).
  j["load"] =
      core::TimingStats::of(stats.process_ms).median * j["capture_rate_hz"].get<double>() / 1e3;
  j["latency_ms"] = timingJson(stats.latency_ms);
  j["wait_ms"] = timingJson(stats.wait_ms);
  j["process_ms"] = timingJson(stats.process_ms);
  j["detect_ms"] = timingJson(s.detect_ms);
  j["replans"] = s.replans;
  j["plan_overload"] = args.planner_thread.repetitions;
  j["plan_min_ms"] = args.planner_thread.min_solve_ms;
  j["replan_ms"] = timingJson(s.replan_ms);
  if (track) j["detection"] = detectionMetricsJson(s.metrics, *track);
  if (!args.out_dir.empty()) writeJsonFile(j, (fs::path(args.out_dir) / "summary.json").string());
  std::cerr << "live: " << stats.captured << " captured, " << stats.processed << " processed, "
            << stats.dropped << " dropped in " << stats.wall_s << " s" << std::endl;
  return j;
}

}  // namespace

void registerLiveCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("live", "live depth camera in real time (drops, never queues)");
  auto args = std::make_shared<LiveArgs>();
  sub->add_option("--device", args->device,
                  "openni2[:URI] | v4l2:/dev/videoN (Z16) | replay:DATASET (recorded rate)")
      ->required();
  sub->add_option("--camera", args->input_options.camera_file,
                  "camera YAML (devices: required; replay: default DATASET/camera.yaml)");
  sub->add_option("--track", args->input_options.track_file,
                  "ground-truth / prior track YAML (replay default: DATASET/track.yaml)");
  sub->add_option("--depth-topic", args->input_options.depth_topic, "replay of a bag: depth topic");
  sub->add_option("--camera-info-topic", args->input_options.camera_info_topic,
                  "replay of a bag: CameraInfo topic");
  sub->add_option("--pose-topic", args->input_options.pose_topic, "replay of a bag: pose topic");
  sub->add_option("--pose", args->pose,
                  "devices: constant body pose px py pz qw qx qy qz (default identity)")
      ->expected(7);
  sub->add_option("--duration", args->duration,
                  "s of wall clock (default: replay the whole dataset; devices 10 s)");
  sub->add_option("--overload", args->overload,
                  "testing aid: run each frame's detection K times (default 1)");
  sub->add_option("--plan-overload", args->planner_thread.repetitions,
                  "testing aid: solve each replan K times (a slow planner; default 1)");
  sub->add_option("--plan-min-ms", args->planner_thread.min_solve_ms,
                  "testing aid: repeat each replan until it took MS ms of wall clock (a slow "
                  "planner on any machine; default 0)");
  sub->add_option("--speed", args->speed, "replay speed factor (default 1: recorded rate)");
  sub->add_option("--grab-timeout", args->grab_timeout,
                  "s without a frame = device failure (default 2)");
  sub->add_option("--max-pose-gap", args->max_pose_gap,
                  "s: replay frames between poses farther apart are not processed (default 0.1)");
  sub->add_option("--quadrotor", args->quadrotor_file, "quadrotor YAML for replanning");
  sub->add_option("--config-dir", args->config_dir, "config directory (default: the source's)");
  sub->add_flag("--no-replan", args->no_replan, "detection and tracking only");
  sub->add_option("--out", args->out_dir, "write summary.json and detections.jsonl here");
  sub->callback([args] { runJsonCommand([args] { return runLive(*args); }); });
}

}  // namespace racer::apps
