#pragma once
// ROS1 bags (docs/ARCHITECTURE.md "Datasets") read with Debian's rosbag_storage, without a ROS install:
// sensor_msgs/Image depth (16UC1 in mm, 32FC1 in m), sensor_msgs/CameraInfo (intrinsics that
// override the camera file), geometry_msgs/PoseStamped or nav_msgs/Odometry (the body in the
// world). Uncompressed, bz2 and lz4 chunks. rosbag headers stay inside the .cpp (the build
// needs the workarounds of cmake/FindRosbagStorage.cmake only for this module).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "racer/datasets/dataset.h"
#include "racer/datasets/tum.h"  // DatasetError, skip reasons shared with the TUM reader

namespace racer::datasets {

namespace skip {
inline constexpr const char* kWrongEncoding = "wrong encoding";
inline constexpr const char* kUndecodable = "undecodable message";
inline constexpr const char* kUnreadableBag = "unreadable bag data";
}  // namespace skip

struct RosbagOptions {
  std::string depth_topic;        ///< required: sensor_msgs/Image, encoding 16UC1 / 32FC1
  std::string camera_info_topic;  ///< "" = none; else its first message sets size + K
  std::string pose_topic;         ///< "" = none; PoseStamped or Odometry of the body
  /// Scale of 16UC1 depth, units per metre (ROS convention REP 118: millimetres).
  double depth_16u_per_metre = 1000.0;
  bool isValid(std::string* why) const;
};

struct BagTopic {
  std::string topic;
  std::string datatype;  ///< e.g. "sensor_msgs/Image"
  std::uint32_t messages = 0;
};

/// Topics of a bag in name order. Throws DatasetError ("FILE: ...", one line) when the file is
/// missing or is not a readable ROS1 bag (e.g. truncated: its index sits at the end).
std::vector<BagTopic> listBagTopics(const std::string& file);
/// "/a (sensor_msgs/Image, 5 msgs), /b (...)" for error messages.
std::string describeTopics(const std::vector<BagTopic>& topics);

/// The depth topic of a bag as a DepthSource. Poses and camera info are read in the
/// constructor; depth messages are decoded one by one in next(). Messages with a wrong encoding
/// or size, or that do not deserialise, are skipped and counted in skipped().
class RosbagSource : public DepthSource {
 public:
  /// Throws DatasetError (one line naming the file and the topic) when the bag cannot be
  /// opened, a requested topic is missing (the message lists the available ones) or has the
  /// wrong message type, the camera-info topic has no usable message, or the camera (file +
  /// info) is invalid; std::invalid_argument for invalid options.
  RosbagSource(const std::string& file, const RosbagOptions& options,
               const core::PinholeCamera& camera);
  ~RosbagSource() override;
  RosbagSource(const RosbagSource&) = delete;
  RosbagSource& operator=(const RosbagSource&) = delete;

  bool next(DepthImage* image) override;
  const SkipLog& skipped() const override;
  const core::PinholeCamera& camera() const override;

  /// Poses of the pose topic (empty without one); bad ones are counted in poseSkips().
  const PoseHistory& poses() const;
  const SkipLog& poseSkips() const;
  /// True when the intrinsics came from the camera-info topic.
  bool cameraFromInfo() const;
  /// Messages on the depth topic (each ends up a frame or a skip).
  std::uint32_t depthMessages() const;
  const std::vector<BagTopic>& topics() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace racer::datasets
