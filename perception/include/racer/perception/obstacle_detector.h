#pragma once
// Obstacles: point clusters (ground removed) that are not gates, summarised as ellipsoids.
// Only the front surface of an object is seen, so the depth semi-axis is taken as at least the
// smaller lateral semi-axis and the centre is placed that far behind the nearest surface.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "racer/perception/detections.h"

namespace racer::perception {

struct ObstacleDetectorOptions {
  int min_points = 15;          ///< smaller clusters are ignored
  double trim_fraction = 0.02;  ///< percentile trimmed on each side for robust extents
  double min_semi_axis = 0.02;  ///< m; floor on every semi-axis
  bool isValid(std::string* why) const;
};

class ObstacleDetector {
 public:
  explicit ObstacleDetector(ObstacleDetectorOptions options = {}) : options_(options) {}
  const ObstacleDetectorOptions& options() const { return options_; }
  /// Ellipsoid (axis-aligned in the camera frame) from camera-frame points; false when the
  /// cluster is too small.
  bool fit(const std::vector<Eigen::Vector3f>& points_camera, ObstacleDetection* out);

 private:
  ObstacleDetectorOptions options_;
  std::vector<float> xs_, ys_, zs_;
};

}  // namespace racer::perception
