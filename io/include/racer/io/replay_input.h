#pragma once
// Recorded inputs of `racer replay` (and `racer live --device replay:DATASET`): a DepthSource,
// the body poses, the camera and the optional ground-truth track, whatever the container. The
// dispatch on the input type lives in openReplayInput (replay_input.cpp); a ROS1 bag branch
// calls a function defined in replay_bag.cpp.
//
// Also the YAML side of the TUM layout (camera.yaml, track.yaml), which the datasets module
// leaves to the apps edge.

#include <fstream>
#include <memory>
#include <optional>
#include <string>

#include "racer/core/camera.h"
#include "racer/core/depth_image.h"
#include "racer/core/track.h"
#include "racer/datasets/dataset.h"

namespace racer::io {

struct ReplayInputOptions {
  std::string camera_file;  ///< "" = the dataset's camera.yaml (TUM); bags: required
  std::string track_file;   ///< "" = the dataset's track.yaml when present (ground truth)
  // ROS1 bags (replay_bag.cpp):
  std::string depth_topic;        ///< sensor_msgs/Image, 16UC1 mm or 32FC1 m (required)
  std::string camera_info_topic;  ///< sensor_msgs/CameraInfo ("" = the camera file's intrinsics)
  std::string pose_topic;         ///< geometry_msgs/PoseStamped or nav_msgs/Odometry (required)
};

struct ReplayInput {
  std::string path;  ///< as given
  std::string kind;  ///< "tum" (directory), "bag"
  std::unique_ptr<datasets::DepthSource> frames;
  datasets::PoseHistory poses;       ///< body in world; empty when the input has none
  datasets::SkipLog pose_skips;      ///< pose lines / messages that could not be used
  std::optional<core::Track> track;  ///< ground truth (and prior map), when available
  std::string track_file;            ///< where it came from ("" = none)
  std::string quadrotor_file;        ///< DATASET/quadrotor.yaml when present, else ""
  /// Frames listed by the input (TUM: non-comment depth.txt lines) so that frames processed +
  /// skipped can be checked against it; -1 when the container cannot tell.
  int listed_frames = -1;
  /// List entries that were out of time order (sorted, not skipped).
  int out_of_order = 0;
};

/// Opens a dataset directory (TUM layout) or a file by its type. Throws InputError (one line
/// naming the file and the field) on unusable input: missing depth.txt, malformed camera.yaml.
ReplayInput openReplayInput(const std::string& path, const ReplayInputOptions& options);
/// TUM layout directory: DIR/camera.yaml (or options.camera_file), DIR/depth.txt,
/// DIR/groundtruth.txt (required: replay works in the world frame), DIR/track.yaml optional.
ReplayInput openTumReplayInput(const std::string& dir, const ReplayInputOptions& options);

/// ROS1 bag (replay_bag.cpp): options.camera_file is required (extrinsics, ranges), the
/// camera-info topic overrides its intrinsics. Throws InputError naming the file and the topic.
ReplayInput openBagReplayInput(const std::string& file, const ReplayInputOptions& options);

/// camera.yaml in the camera-file format of docs/ARCHITECTURE.md (numbers with 17 significant
/// digits, so that loadCamera reads back exactly what was written). Throws InputError when it
/// cannot write.
void writeCameraYaml(const core::PinholeCamera& camera, const std::string& file);

/// Creates out_dir (and parents) and opens out_dir/detections.jsonl for writing; InputError
/// naming the path when either fails (`racer replay` and `racer live`).
/// The runtime's view of a decoded frame (CV_32FC1 metres); an empty view (the detector then
/// reports missing data) for any other matrix.
core::DepthImageView depthView(const datasets::DepthImage& image);
std::ofstream openDetectionsJsonl(const std::string& out_dir);
/// Copies a track file without its racer-simulate-only keys `quadrotor:` / `camera:` (paths
/// relative to the original file that would not resolve next to the copy).
void writeTrackYaml(const std::string& track_file, const std::string& out_file);

}  // namespace racer::io

// The CLI (racer::apps) uses these names as its own.
namespace racer::apps {
using io::depthView;
using io::openBagReplayInput;
using io::openDetectionsJsonl;
using io::openReplayInput;
using io::openTumReplayInput;
using io::ReplayInput;
using io::ReplayInputOptions;
using io::writeCameraYaml;
using io::writeTrackYaml;
}  // namespace racer::apps
