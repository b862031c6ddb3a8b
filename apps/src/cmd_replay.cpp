// `racer replay DATASET --out DIR`: the runtime pipeline (runtime/replay.h: the perception,
// gate tracks, arbiter and global reference a flight uses; replanning from the recorded state)
// over a recorded dataset, open loop, on the recorded clock (plans solved at once). Inputs are
// opened by openReplayInput (replay_input.h: TUM-layout directories; ROS1 bags are a branch there).
// Writes DIR/summary.json (the JSON printed on stdout), DIR/detections.jsonl (one line per
// processed frame, world frame) and DIR/detections.png (top view of the detections over the
// ground-truth map). Progress on stderr.
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "racer/apps/command.h"
#include "racer/apps/replay_json.h"
#include "racer/apps/run_outputs.h"
#include "racer/apps/simulate_setup.h"
#include "racer/datasets/tum.h"
#include "racer/harness/closed_loop.h"
#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/io/replay_input.h"
#include "racer/io/yaml_field.h"
#include "racer/runtime/replay.h"
#include "racer/sim/world.h"
#include "racer/viz/figure.h"
#include "racer/viz/viewer.h"

namespace racer::apps {
namespace {
namespace fs = std::filesystem;

struct ReplayArgs {
  std::string input;
  std::string out_dir;
  ReplayInputOptions input_options;
  std::string quadrotor_file;  // "" = DATASET/quadrotor.yaml, else the config default
  std::string config_dir;
  double max_pose_gap = 0.1;  // s
  bool no_replan = false;
  int prior_seed = -1;  // >= 0: prior map = the track shifted as the closed loop's seed K
  int progress_every = 30;
};

// Top view of a replay (figure.h): the recorded path, the true gates and the detections.
bool writeDetectionPlot(const std::optional<core::Track>& track,
                        const std::vector<Eigen::Vector3d>& path, const std::vector<double>& times,
                        const std::vector<Eigen::Vector3d>& detections, const std::string& title,
                        const std::string& file) {
  viz::figure::RunPlotData d;
  d.title = title;
  d.flown_position = path;
  for (std::size_t k = 0; k < path.size(); ++k) {  // speed between recorded poses
    const std::size_t a = k > 0 ? k - 1 : 0,
                      b = k > 0 ? k : std::min<std::size_t>(1, path.size() - 1);
    const double dt = times[b] - times[a];
    d.flown_speed.push_back(dt > 0.0 ? (path[b] - path[a]).norm() / dt : 0.0);
  }
  d.detections = detections;
  if (track)
    for (const core::Gate& g : track->gates)
      d.true_gates.push_back({g.id, g.center, g.yaw_deg, g.extent()});
  return viz::figure::writeRunPlot(d, file);
}

nlohmann::json skipsJson(const datasets::SkipLog& log) {
  nlohmann::json reasons = nlohmann::json::object();
  for (const auto& [reason, count] : log.counts()) reasons[reason] = count;
  return {{"total", log.total()}, {"reasons", reasons}, {"examples", log.examples()}};
}

nlohmann::json runReplay(const ReplayArgs& args) {
  if (!(args.max_pose_gap > 0.0)) throw InputError("--max-pose-gap: must be > 0");
  const std::string config_dir = args.config_dir.empty() ? defaultConfigDir() : args.config_dir;
  ReplayInput in = openReplayInput(args.input, args.input_options);

  std::optional<core::QuadrotorParams> quadrotor;
  std::string quadrotor_file = args.quadrotor_file;
  if (quadrotor_file.empty()) quadrotor_file = in.quadrotor_file;
  if (quadrotor_file.empty()) quadrotor_file = config_dir + "/quadrotors/racer.yaml";
  if (!args.no_replan && in.track) quadrotor = loadQuadrotor(quadrotor_file);

  runtime::ReplayOptions options;
  options.pipeline = pipelineOptions(config_dir);
  options.replan = !args.no_replan;
  std::optional<core::Track> prior;
  if (in.track && args.prior_seed >= 0)  // the prior map `racer simulate --seed K` flies with
    prior = harness::priorMap(*in.track, static_cast<std::uint32_t>(args.prior_seed),
                              options.pipeline.tracking.prior_motion);
  const core::PinholeCamera camera = in.frames->camera();
  runtime::ReplaySession session(camera, in.track, prior, quadrotor, options,
                                 runtime::simulatedExecutor(0.0));

  std::ofstream jsonl;
  if (!args.out_dir.empty()) jsonl = openDetectionsJsonl(args.out_dir);
  std::cerr << "replaying " << args.input << " (" << in.kind << "): " << in.listed_frames
            << " frames listed, " << in.poses.size() << " poses"
            << (in.track ? ", ground truth " + in.track_file : ", no ground truth") << std::endl;

  datasets::SkipLog replay_skips;  // frames without a pose
  datasets::DepthImage image;
  std::vector<Eigen::Vector3d> path;
  std::vector<Eigen::Vector3d> plot_points;
  std::vector<double> plot_times;
  std::vector<double> path_times;
  double t_first = 0.0, t_last = 0.0;
  int processed = 0;
  while (in.frames->next(&image)) {
    const std::optional<Eigen::Isometry3d> world_T_body = in.poses.at(image.t, args.max_pose_gap);
    if (!world_T_body) {
      replay_skips.add(datasets::skip::kNoPose, image.origin);
      continue;
    }
    const runtime::ReplayFrame r = session.process(depthView(image), *world_T_body);
    const runtime::MeasurementBatch& b = r.batch;
    if (processed == 0) t_first = b.t;
    t_last = b.t;
    ++processed;
    path.push_back(world_T_body->translation());
    path_times.push_back(b.t);
    for (const perception::GateDetection& g : b.gates_world) {
      plot_points.push_back(g.center);
      plot_times.push_back(b.t);
    }
    if (jsonl.is_open()) jsonl << frameJson(r, image.origin, in.track).dump() << '\n';
    if (args.progress_every > 0 && processed % args.progress_every == 0)
      std::cerr << "frame " << processed << " t=" << std::fixed << std::setprecision(3) << b.t
                << std::defaultfloat << ": " << b.gates_world.size() << " gates, detect "
                << std::setprecision(3) << b.detect_ms << " ms" << std::endl;
  }

  const runtime::ReplaySummary s = session.summary();
  datasets::SkipLog skipped = in.frames->skipped();
  skipped.merge(replay_skips);
  nlohmann::json j;
  j["input"] = args.input;
  j["kind"] = in.kind;
  j["frames"] = s.frames;
  j["frames_listed"] = in.listed_frames;
  j["frames_skipped"] = skipsJson(skipped);
  j["frames_failed"] = s.frames_failed;  // processed, but the detector rejected the frame
  j["frames_out_of_order"] = in.out_of_order;
  j["pose_lines"] = in.poses.size();
  j["pose_lines_skipped"] = skipsJson(in.pose_skips);
  j["time_span"] = {t_first, t_last};
  j["ground_truth"] = in.track ? nlohmann::json(in.track_file) : nlohmann::json(nullptr);
  if (in.track) {
    j["detection"] = detectionMetricsJson(s.metrics, *in.track);
    j["detection"]["matching"] =
        "true positive: nearest true gate centre of the same shape (motion at the frame time) "
        "within " +
        std::to_string(options.match_distance) +
        " m, one detection per gate and frame; visible: the centre projects into the image "
        "within range, line of sight within " +
        std::to_string(options.max_view_angle_deg) + " deg of the gate normal";
    j["tracker_prediction_error"] = timingJson(s.prediction_errors);
    j["tracker_prediction_error"]["horizon_s"] = options.prediction_horizon;
    j["prior_map"] = args.prior_seed >= 0
                         ? "track shifted with seed " + std::to_string(args.prior_seed)
                         : std::string("the ground-truth track");
  }
  j["detect_ms"] = timingJson(s.detect_ms);
  j["replans"] = s.replans;
  j["replans_accepted"] = s.replans_accepted;
  j["replan_ms"] = timingJson(s.replan_ms);
  j["replans_kept_previous"] = s.replans_kept_previous;
  j["gates_crossed"] = s.gates_crossed;
  j["track_resets"] = s.track_resets;
  j["global_reference"] = {{"usable", s.global_usable}, {"lap_time", s.global_lap}};
  if (session.pipeline())
    j["gate_tracks"] = gateTracksJson(*in.track, s.final_gate_estimates, s.final_estimate_time);
  if (!args.out_dir.empty()) {
    const fs::path dir(args.out_dir);
    writeJsonFile(j, (dir / "summary.json").string());
    std::ostringstream title;
    title << std::fixed << std::setprecision(3) << s.frames << " frames";
    if (in.track)
      title << "  recall " << s.metrics.recall() << "  precision " << s.metrics.precision();
    if (!writeDetectionPlot(in.track, path, path_times, plot_points, title.str(),
                            (dir / "detections.png").string()))
      std::cerr << "warning: " << (dir / "detections.png").string() << " could not be written"
                << std::endl;
    // view.html: the recorded path, the map and the detections on the recording's clock.
    viz::viewer::RunViewData view;
    view.title = title.str();
    for (std::size_t k = 0; k < path.size(); ++k) {
      view.time.push_back(path_times[k] - t_first);
      view.position.push_back(path[k]);
    }
    if (in.track) addTrackToView(*in.track, t_first, t_last - t_first, &view);
    for (std::size_t k = 0; k < plot_points.size(); ++k)
      view.detections.push_back({plot_times[k] - t_first, plot_points[k], 0.0});
    std::string why;
    if (!viz::viewer::writeRunViewer(view, (dir / "view.html").string(), &why))
      std::cerr << "warning: " << (dir / "view.html").string() << ": " << why << std::endl;
  }
  std::cerr << "replayed " << s.frames << " frames (" << skipped.total() << " skipped)";
  if (in.track)
    std::cerr << ", recall " << s.metrics.recall() << ", precision " << s.metrics.precision();
  std::cerr << ", " << s.replans << " replans" << std::endl;
  return j;
}

}  // namespace

void registerReplayCommand(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "replay", "detection, tracking and replanning over a recorded dataset (open loop)");
  auto args = std::make_shared<ReplayArgs>();
  sub->add_option("DATASET", args->input, "TUM-layout dataset directory")->required();
  sub->add_option("--out", args->out_dir,
                  "write summary.json, detections.jsonl and detections.png here");
  sub->add_option("--camera", args->input_options.camera_file,
                  "camera YAML (default: DATASET/camera.yaml)");
  sub->add_option("--track", args->input_options.track_file,
                  "ground-truth track YAML (default: DATASET/track.yaml when present)");
  sub->add_option("--depth-topic", args->input_options.depth_topic, "bags: depth image topic");
  sub->add_option("--camera-info-topic", args->input_options.camera_info_topic,
                  "bags: CameraInfo topic (overrides the camera file's intrinsics)");
  sub->add_option("--pose-topic", args->input_options.pose_topic,
                  "bags: PoseStamped / Odometry topic of the body");
  sub->add_option("--quadrotor", args->quadrotor_file,
                  "quadrotor YAML for replanning (default: DATASET/quadrotor.yaml, else the "
                  "config's)");
  sub->add_option("--config-dir", args->config_dir, "config directory (default: the source's)");
  sub->add_option("--max-pose-gap", args->max_pose_gap,
                  "s: frames between poses farther apart than this are skipped (default 0.1)");
  sub->add_option("--prior-seed", args->prior_seed,
                  "prior map of the tracker: the track shifted as `racer simulate --seed K` "
                  "does (default: the ground-truth track itself)");
  sub->add_flag("--no-replan", args->no_replan, "detection and tracking only");
  sub->add_option("--progress-every", args->progress_every,
                  "progress line on stderr every N frames (0: none; default 30)");
  sub->callback([args] { runJsonCommand([args] { return runReplay(*args); }); });
}

}  // namespace racer::apps
