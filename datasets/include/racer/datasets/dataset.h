#pragma once
// Shared types of recorded and live depth data (docs/ARCHITECTURE.md "Datasets"): depth images in
// metres with their capture time, body poses in the world, and a log of what was skipped and why.
// Every reader (TUM layout, ROS1 bag) and every live device produces these, so replay and live
// run one processing path.

#include <Eigen/Geometry>
#include <map>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/track.h"

namespace racer::datasets {

/// Input size limits checked before anything is read or allocated (bounded work on any input).
struct InputLimits {
  /// YAML files, depth.txt, groundtruth.txt: 64 MiB is ~1e6 lines, far more than any dataset
  /// list and small enough to hold in memory.
  static constexpr std::size_t kMaxTextFileBytes = std::size_t{64} << 20;
  /// One depth image file (a 8192x8192 float TIFF is 256 MiB uncompressed; files beyond that
  /// are not depth frames).
  static constexpr std::size_t kMaxImageFileBytes = std::size_t{256} << 20;
  /// One line of a text list (a timestamp, a file name, a pose: far below this).
  static constexpr std::size_t kMaxLineBytes = 4096;
  /// Timestamps above this (s, ~year 2286 as a Unix time) are rejected: differences of larger
  /// values lose all sub-second resolution in double.
  static constexpr double kMaxTimestamp = 1e10;
};

/// True when `path` (symlinks followed) is an existing regular file; false with a short reason
/// ("no such file", "is a directory, not a file", "not a regular file (FIFO, device or
/// socket)") otherwise. Nothing is opened.
bool isRegularFile(const std::string& path, std::string* why);

/// Reads a whole file when it is a regular file (not a FIFO, device, directory) of at most
/// max_bytes; false with a short reason ("not a regular file", "larger than N bytes") otherwise.
/// Never blocks on a FIFO: the type is checked before the file is opened.
bool readRegularFile(const std::string& path, std::size_t max_bytes, std::string* contents,
                     std::string* why);
/// True when `text` is valid UTF-8 (no overlongs, surrogates or code points above U+10FFFF).
/// *bad_offset (optional) is the first bad byte.
bool isValidUtf8(const std::string& text, std::size_t* bad_offset = nullptr);
/// Copy of `text` with every byte of an invalid UTF-8 sequence replaced by '?', so that text
/// from input files can go into JSON.
std::string sanitizeUtf8(const std::string& text);

/// Pose of the body in the world at time t (s, the dataset's clock).
struct StampedPose {
  double t = 0.0;
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
};

/// One depth image: CV_32FC1 z-depth in metres, 0 = no return (converted from 16UC1 with the
/// camera's depth_scale, or from 32FC1 with NaN / Inf mapped to 0).
struct DepthImage {
  double t = 0.0;      ///< s, capture time on the dataset's clock
  cv::Mat depth_m;     ///< CV_32FC1, camera width x height
  std::string origin;  ///< file name, bag message index or device frame number (for messages)
};

/// Items (frames, pose lines, messages) that were skipped, counted by reason, with the first few
/// details kept for messages ("depth/17.png: truncated PNG").
class SkipLog {
 public:
  void add(const std::string& reason, const std::string& detail);
  int total() const;
  int count(const std::string& reason) const;
  const std::map<std::string, int>& counts() const { return counts_; }
  const std::vector<std::string>& examples() const { return examples_; }
  void merge(const SkipLog& other);

 private:
  std::map<std::string, int> counts_;
  std::vector<std::string> examples_;  ///< at most kMaxExamples
  static constexpr std::size_t kMaxExamples = 20;
};

/// Poses in time order, queried by time with linear / slerp interpolation.
class PoseHistory {
 public:
  /// Poses need not arrive sorted (they are inserted in time order; appending in order is
  /// O(1)). Returns false, and keeps the pose already there, for a duplicate (same t); also
  /// false for a non-finite t or pose.
  bool add(const StampedPose& pose);
  std::size_t size() const { return poses_.size(); }
  bool empty() const { return size() == 0; }
  /// Interpolated pose at t (translation linear, rotation slerp), or nullopt when t lies
  /// outside the poses or the two poses around it are more than max_gap (s) apart. A t equal
  /// to a pose's time returns that pose exactly.
  std::optional<Eigen::Isometry3d> at(double t, double max_gap) const;
  /// Time-sorted, unique times.
  const std::vector<StampedPose>& poses() const { return poses_; }
  double startTime() const { return poses_.empty() ? 0.0 : poses_.front().t; }
  double endTime() const { return poses_.empty() ? 0.0 : poses_.back().t; }

 private:
  std::vector<StampedPose> poses_;
};

/// A source of depth images in non-decreasing time order. Bad items are skipped inside the
/// source and counted in skipped(); next() returns false at the end of the data.
class DepthSource {
 public:
  virtual ~DepthSource() = default;
  virtual bool next(DepthImage* image) = 0;
  virtual const SkipLog& skipped() const = 0;
  /// Intrinsics, depth scale, range and body_T_camera the images were taken with.
  virtual const core::PinholeCamera& camera() const = 0;
};

}  // namespace racer::datasets
