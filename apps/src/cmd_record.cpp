// `racer record TRACK.yaml --out DIR [--seed K] [--every N] [--max-frames M] [--duration S]`:
// flies the closed loop of `racer simulate` (racer::harness) and writes what its depth camera saw
// as a TUM-layout dataset with ground truth (docs/ARCHITECTURE.md "Datasets"):
//   DIR/depth/<t>.png (16-bit, the camera's depth_scale), DIR/depth.txt, DIR/groundtruth.txt
//   (the exact pose of every written frame plus the flight log at its 100 Hz), DIR/camera.yaml,
//   DIR/track.yaml (the track without its simulate-only keys), DIR/quadrotor.yaml (copy) and
//   DIR/record.json (this command's JSON).
// The JSON's `detection` is the flight's own detection metrics: what the pipeline's perception
// found in each written frame (float metres, exact pose), matched to the truth; and
// `gate_tracks` its gate estimates at the last frame. `racer replay DIR` runs the same pipeline
// on the written files and must reproduce both within the depth quantisation.
#include <filesystem>
#include <iostream>
#include <opencv2/core.hpp>

#include "racer/apps/command.h"
#include "racer/apps/replay_json.h"
#include "racer/apps/simulate_setup.h"
#include "racer/datasets/tum.h"
#include "racer/io/replay_input.h"
#include "racer/io/yaml_field.h"
#include "racer/runtime/replay.h"

namespace racer::apps {
namespace {
namespace fs = std::filesystem;

struct RecordArgs {
  SimulateFiles files;
  std::string out_dir;
  int seed = 1;
  int every = 1;            // write every N-th rendered frame
  int max_frames = 0;       // 0: no limit
  double duration = 0.0;    // s of simulated flight; 0: the closed loop's timeout
  int png_compression = 1;  // see TumWriterOptions
  int threads = 2;
  bool true_odometry = false;  // fly on the true state (the dataset's poses are the truth)
};

nlohmann::json runRecord(const RecordArgs& args) {
  if (args.out_dir.empty()) throw InputError("--out: required (the dataset directory)");
  if (args.seed < 0) throw InputError("--seed: must be >= 0");
  if (args.every < 1) throw InputError("--every: must be >= 1");
  if (args.max_frames < 0) throw InputError("--max-frames: must be >= 0");
  if (!(args.duration >= 0.0)) throw InputError("--duration: must be >= 0");
  if (args.png_compression < 0 || args.png_compression > 9)
    throw InputError("--png-compression: must be in 0..9");
  if (args.threads < 1) throw InputError("--threads: must be >= 1");
  const SimulateSetup setup = loadSimulateSetup(args.files);
  harness::ClosedLoopOptions options = closedLoopOptions(setup.config_dir);
  options.sim.seed = static_cast<std::uint32_t>(args.seed);
  options.sim.threads = args.threads;
  if (args.duration > 0.0) options.sim.timeout = args.duration;
  options.sim.odometry.enabled = !args.true_odometry;
  std::string why;
  if (!options.isValid(&why)) throw InputError("options: " + why);

  datasets::TumWriterOptions writer_options;
  writer_options.png_compression = args.png_compression;
  datasets::TumWriter writer(args.out_dir, setup.camera, writer_options);
  const runtime::ReplayOptions matching;  // the matching rules of racer replay
  runtime::DetectionMetrics metrics(static_cast<int>(setup.track.gates.size()));
  std::vector<double> detect_ms;

  long rendered = 0;
  harness::ClosedLoop loop(setup.track, setup.quadrotor, setup.camera, options);
  loop.setFrameObserver([&](const sim::DepthImage& image, double t,
                            const Eigen::Isometry3d& world_T_body,
                            const runtime::MeasurementBatch& batch) {
    const long k = rendered++;
    if (k % args.every != 0) return;
    if (args.max_frames > 0 && writer.frames() >= args.max_frames) return;
    datasets::DepthImage frame;
    frame.t = t;
    frame.depth_m = cv::Mat(image.height, image.width, CV_32FC1);
    std::copy(image.depth.begin(), image.depth.end(), frame.depth_m.ptr<float>());
    writer.addFrame(frame);
    writer.addPose({t, world_T_body});  // before the log rows: the exact pose wins
    metrics.add(runtime::matchDetections(batch.gates_world, setup.track, t,
                                         world_T_body * setup.camera.body_T_camera, setup.camera,
                                         matching.match_distance, matching.max_view_angle_deg));
    detect_ms.push_back(batch.detect_ms);
  });
  const harness::RunSummary s =
      loop.run([](const std::string& line) { std::cerr << line << std::endl; });
  for (const harness::LogRow& row : s.log) {
    datasets::StampedPose pose;
    pose.t = row.t;
    pose.world_T_body.linear() = row.world_q_body.normalized().toRotationMatrix();
    pose.world_T_body.translation() = row.p_world;
    writer.addPose(pose);
  }
  try {
    writer.finish();
  } catch (const datasets::DatasetError& e) {
    throw InputError(e.what());
  }
  const fs::path dir(args.out_dir);
  writeCameraYaml(setup.camera, (dir / datasets::TumLayout::kCamera).string());
  writeTrackYaml(setup.track_file, (dir / datasets::TumLayout::kTrack).string());
  fs::copy_file(setup.quadrotor_file, dir / "quadrotor.yaml", fs::copy_options::overwrite_existing);

  nlohmann::json j;
  j["path"] = args.out_dir;
  j["track"] = setup.track_file;
  j["seed"] = args.seed;
  j["every"] = args.every;
  j["frames_rendered"] = rendered;
  j["frames_written"] = writer.frames();
  j["poses_written"] = writer.poses();  // added; groundtruth.txt has one per distinct time
  j["png_bytes"] = writer.pngBytes();
  j["depth_scale"] = setup.camera.depth_scale;
  j["detection"] = detectionMetricsJson(metrics, setup.track);
  j["detect_ms"] = timingJson(detect_ms);
  j["gate_tracks"] = gateTracksJson(setup.track, s.final_gate_estimates, s.final_estimate_time);
  const nlohmann::json loop_json = closedLoopSummaryJson(s, args.seed);
  nlohmann::json basics;
  for (const char* key : {"completed", "failure", "lap_time", "gates_passed", "gates_total",
                          "collisions", "max_speed", "frames", "replans", "sim_time", "wall_s"})
    if (loop_json.contains(key)) basics[key] = loop_json[key];
  j["closed_loop"] = basics;
  writeJsonFile(j, (dir / "record.json").string());
  return j;
}

}  // namespace

void registerRecordCommand(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "record", "fly the closed loop and write its depth frames as a TUM-layout dataset");
  auto args = std::make_shared<RecordArgs>();
  sub->add_option("TRACK", args->files.track_file, "track YAML")->required();
  sub->add_option("--out", args->out_dir, "dataset directory to write")->required();
  sub->add_option("--seed", args->seed, "seed of the closed loop (prior map, noise, wind)");
  sub->add_option("--every", args->every, "write every N-th rendered frame (default 1)");
  sub->add_option("--max-frames", args->max_frames, "stop writing after M frames (0: all)");
  sub->add_option("--duration", args->duration,
                  "simulated flight time limit, s (default: the closed loop's 60 s timeout)");
  sub->add_option("--png-compression", args->png_compression,
                  "zlib level 0..9 (default 1; 9: ~4 % smaller, ~5x slower)");
  sub->add_option("--threads", args->threads, "renderer / replanner threads (default 2)");
  sub->add_flag("--true-odometry", args->true_odometry,
                "ablation: fly on the true state, the poses the dataset records (a replay of the "
                "dataset then sees what the flight saw)");
  sub->add_option("--config-dir", args->files.config_dir,
                  "config directory (default: the source's)");
  sub->add_option("--quadrotor", args->files.quadrotor_file,
                  "quadrotor YAML (overrides the track's)");
  sub->add_option("--camera", args->files.camera_file, "camera YAML (overrides the track's)");
  sub->callback([args] {
    runJsonCommand([args] {
      try {
        return runRecord(*args);
      } catch (const datasets::DatasetError& e) {
        throw InputError(e.what());  // e.g. an --out directory that cannot be created
      }
    });
  });
}

}  // namespace racer::apps
