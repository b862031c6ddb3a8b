// libFuzzer harness: the ROS1 bag reader (datasets/src/rosbag_source.cpp over
// librosbag-storage). The input is written as a .bag file; its first Image topic, pose topic and
// CameraInfo topic are used, and a few frames are read.
#include "fuzz_common.h"
#include "racer/datasets/rosbag_source.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace racer::datasets;
  constexpr int kMaxFrames = 3;
  const std::string file = racer::fuzz::writeScratch("input.bag", data, size);
  try {
    RosbagOptions options;
    for (const BagTopic& t : listBagTopics(file)) {
      if (t.datatype == "sensor_msgs/Image" && options.depth_topic.empty())
        options.depth_topic = t.topic;
      if (t.datatype == "sensor_msgs/CameraInfo" && options.camera_info_topic.empty())
        options.camera_info_topic = t.topic;
      if ((t.datatype == "geometry_msgs/PoseStamped" || t.datatype == "nav_msgs/Odometry") &&
          options.pose_topic.empty())
        options.pose_topic = t.topic;
    }
    if (options.depth_topic.empty()) return 0;
    RosbagSource source(file, options, racer::core::PinholeCamera{});
    DepthImage image;
    for (int i = 0; i < kMaxFrames && source.next(&image); ++i) {
    }
  } catch (const DatasetError&) {
  }
  return 0;
}
