#pragma once
// Depth frames as the detector sees them (metres, row-major, 0 = no return), their validation,
// and back-projection into a point cloud in the camera frame (OpenCV axes) or the world frame.

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/depth_image.h"

namespace racer::perception {

/// Non-owning view of a z-depth image in metres (not ray length). 0 marks a missing return.
using DepthFrame = core::DepthImageView;

/// Why a frame produced no detections. kOk frames may still contain no gates.
enum class FrameStatus {
  kOk,
  kInvalidCamera,   ///< camera intrinsics fail PinholeCamera::isValid
  kInvalidOptions,  ///< detector options fail their validity check
  kSizeMismatch,    ///< frame size differs from camera width x height
  kMissingData,     ///< null pointer or zero-sized frame
  kNonFiniteDepth,  ///< NaN / Inf in a 32-bit frame (unless allowed by the options)
  kNegativeDepth,   ///< negative depth values: a corrupt frame
  kNoValidDepth,    ///< every pixel is 0 (or outside [min_range, max_range])
};

const char* toString(FrameStatus status);

struct FrameCheck {
  FrameStatus status = FrameStatus::kOk;
  std::string message;   ///< one line, empty when kOk
  int valid_pixels = 0;  ///< finite, > 0 and inside the camera's range
  int non_finite_pixels = 0;
  bool ok() const { return status == FrameStatus::kOk; }
};

/// Checks size against the camera and scans the values. With allow_non_finite, NaN / Inf
/// pixels are treated as missing returns (the REP 118 convention for 32FC1 images) instead of
/// rejecting the frame.
FrameCheck checkDepthFrame(const DepthFrame& frame, const core::PinholeCamera& camera,
                           bool allow_non_finite = false);

/// Converts 16-bit depth units to metres: z = value / depth_scale (0 stays 0).
void depthFromUint16(const std::uint16_t* units, int width, int height, double depth_scale,
                     std::vector<float>* metres);

/// Back-projects every `stride`-th valid pixel (inside [min_range, max_range]):
/// p_camera = z ((u - cx) / fx, (v - cy) / fy, 1). When world_T_camera is given the points are
/// mapped into the world frame. Invalid frames (see checkDepthFrame) give an empty cloud.
std::vector<Eigen::Vector3f> depthToPoints(const DepthFrame& frame,
                                           const core::PinholeCamera& camera, int stride = 1,
                                           const Eigen::Isometry3d* world_T_camera = nullptr);

}  // namespace racer::perception
