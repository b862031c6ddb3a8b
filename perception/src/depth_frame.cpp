#include "racer/perception/depth_frame.h"

#include <cmath>

#include "racer/perception/detections.h"

namespace racer::perception {

const char* toString(FrameStatus status) {
  switch (status) {
    case FrameStatus::kOk:
      return "ok";
    case FrameStatus::kInvalidCamera:
      return "invalid_camera";
    case FrameStatus::kInvalidOptions:
      return "invalid_options";
    case FrameStatus::kSizeMismatch:
      return "size_mismatch";
    case FrameStatus::kMissingData:
      return "missing_data";
    case FrameStatus::kNonFiniteDepth:
      return "non_finite_depth";
    case FrameStatus::kNegativeDepth:
      return "negative_depth";
    case FrameStatus::kNoValidDepth:
      return "no_valid_depth";
  }
  return "unknown";
}

FrameCheck checkDepthFrame(const DepthFrame& frame, const core::PinholeCamera& camera,
                           bool allow_non_finite) {
  FrameCheck check;
  std::string why;
  if (!camera.isValid(&why)) {
    check.status = FrameStatus::kInvalidCamera;
    check.message = "camera " + why;
    return check;
  }
  if (frame.width <= 0 || frame.height <= 0 || frame.depth == nullptr) {
    check.status = FrameStatus::kMissingData;
    check.message = "empty depth frame";
    return check;
  }
  if (frame.width != camera.width || frame.height != camera.height) {
    check.status = FrameStatus::kSizeMismatch;
    check.message = "frame is " + std::to_string(frame.width) + "x" + std::to_string(frame.height) +
                    " but the camera is " + std::to_string(camera.width) + "x" +
                    std::to_string(camera.height);
    return check;
  }
  const std::size_t n = static_cast<std::size_t>(frame.width) * frame.height;
  int negative = 0;
  const float lo = static_cast<float>(camera.min_range), hi = static_cast<float>(camera.max_range);
  // Branch-free counts (the compiler vectorises them): this pass touches every pixel.
  int non_finite = 0, valid = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float z = frame.depth[i];
    const bool finite = std::isfinite(z);
    non_finite += !finite;
    negative += finite & (z < 0.0f);
    valid += finite & (z >= lo) & (z <= hi) & (z > 0.0f);
  }
  check.non_finite_pixels = non_finite;
  check.valid_pixels = valid;
  if (check.non_finite_pixels > 0 && !allow_non_finite) {
    check.status = FrameStatus::kNonFiniteDepth;
    check.message = std::to_string(check.non_finite_pixels) + " NaN/Inf depth values";
  } else if (negative > 0) {
    check.status = FrameStatus::kNegativeDepth;
    check.message = std::to_string(negative) + " negative depth values";
  } else if (check.valid_pixels == 0) {
    check.status = FrameStatus::kNoValidDepth;
    check.message = "no depth inside [min_range, max_range] (all zeros or out of range)";
  }
  return check;
}

void depthFromUint16(const std::uint16_t* units, int width, int height, double depth_scale,
                     std::vector<float>* metres) {
  const std::size_t n = static_cast<std::size_t>(width) * height;
  metres->resize(n);
  const float inv = static_cast<float>(1.0 / depth_scale);
  for (std::size_t i = 0; i < n; ++i) (*metres)[i] = static_cast<float>(units[i]) * inv;
}

std::vector<Eigen::Vector3f> depthToPoints(const DepthFrame& frame,
                                           const core::PinholeCamera& camera, int stride,
                                           const Eigen::Isometry3d* world_T_camera) {
  std::vector<Eigen::Vector3f> points;
  if (stride < 1 || !checkDepthFrame(frame, camera, true).ok()) return points;
  const Eigen::Isometry3f T =
      world_T_camera ? world_T_camera->cast<float>() : Eigen::Isometry3f::Identity();
  const float fx = static_cast<float>(camera.fx), fy = static_cast<float>(camera.fy);
  const float cx = static_cast<float>(camera.cx), cy = static_cast<float>(camera.cy);
  const float lo = static_cast<float>(camera.min_range), hi = static_cast<float>(camera.max_range);
  for (int v = 0; v < frame.height; v += stride) {
    for (int u = 0; u < frame.width; u += stride) {
      const float z = frame.at(u, v);
      if (!(z >= lo && z <= hi && z > 0.0f)) continue;
      const Eigen::Vector3f p_camera(z * (u - cx) / fx, z * (v - cy) / fy, z);
      points.push_back(world_T_camera ? Eigen::Vector3f(T * p_camera) : p_camera);
    }
  }
  return points;
}

GateDetection transformGate(const GateDetection& gate, const Eigen::Isometry3d& target_T_camera) {
  GateDetection g = gate;
  const Eigen::Matrix3d R = target_T_camera.linear();
  g.center = target_T_camera * gate.center;
  g.normal = R * gate.normal;
  g.center_covariance = R * gate.center_covariance * R.transpose();
  return g;
}

ObstacleDetection transformObstacle(const ObstacleDetection& obstacle,
                                    const Eigen::Isometry3d& target_T_camera) {
  ObstacleDetection o = obstacle;
  o.center = target_T_camera * obstacle.center;
  o.extent = target_T_camera.linear().cwiseAbs() * obstacle.extent;
  return o;
}

FrameDetections transformDetections(const FrameDetections& detections,
                                    const Eigen::Isometry3d& target_T_camera) {
  FrameDetections out = detections;
  for (GateDetection& g : out.gates) g = transformGate(g, target_T_camera);
  for (ObstacleDetection& o : out.obstacles) o = transformObstacle(o, target_T_camera);
  return out;
}

}  // namespace racer::perception
