// ROS1 bag branch of openReplayInput (`racer replay FILE.bag --depth-topic T --pose-topic T
// [--camera-info-topic T] --camera CAMERA.yaml [--track TRACK.yaml]`): the bag's depth topic as
// the frame source, its pose topic as the body poses, the camera file for extrinsics and ranges
// (intrinsics overridden by the camera-info topic when given).
#include <filesystem>

#include "racer/datasets/rosbag_source.h"
#include "racer/io/loaders.h"
#include "racer/io/replay_input.h"
#include "racer/io/yaml_field.h"

namespace racer::io {

#ifdef RACER_HAVE_ROSBAG
ReplayInput openBagReplayInput(const std::string& file, const ReplayInputOptions& options) {
  auto topicsLine = [&] {
    try {
      return datasets::describeTopics(datasets::listBagTopics(file));
    } catch (const datasets::DatasetError& e) {
      throw InputError(e.what());
    }
  };
  if (options.depth_topic.empty())
    throw InputError(file + ": --depth-topic is required (available: " + topicsLine() + ")");
  if (options.pose_topic.empty())
    throw InputError(file + ": --pose-topic is required, replay works in the world frame " +
                     "(available: " + topicsLine() + ")");
  if (options.camera_file.empty())
    throw InputError(file + ": --camera CAMERA.yaml is required for bags (extrinsics, ranges)");
  const core::PinholeCamera camera = loadCamera(options.camera_file);

  ReplayInput in;
  in.path = file;
  in.kind = "bag";
  if (!options.track_file.empty()) {
    in.track = loadTrack(options.track_file);
    in.track_file = options.track_file;
  }
  datasets::RosbagOptions bag_options;
  bag_options.depth_topic = options.depth_topic;
  bag_options.camera_info_topic = options.camera_info_topic;
  bag_options.pose_topic = options.pose_topic;
  try {
    auto source = std::make_unique<datasets::RosbagSource>(file, bag_options, camera);
    in.listed_frames = static_cast<int>(source->depthMessages());
    in.poses = source->poses();
    in.pose_skips = source->poseSkips();
    in.frames = std::move(source);
  } catch (const datasets::DatasetError& e) {
    throw InputError(e.what());
  }
  if (in.poses.empty())
    throw InputError(file + ": pose topic '" + options.pose_topic +
                     "' has no usable message (replay needs the body pose of every frame)" +
                     (in.pose_skips.examples().empty()
                          ? std::string()
                          : "; first problem: " + in.pose_skips.examples().front()));
  return in;
}
#else
ReplayInput openBagReplayInput(const std::string& file, const ReplayInputOptions&) {
  throw InputError(file + ": this racer was built without ROS1 bag support " +
                   "(install librosbag-storage-dev, see scripts/install_deps.sh)");
}
#endif

}  // namespace racer::io
