#pragma once
// Pinhole depth camera model (OpenCV convention: x right, y down, z forward).

#include <Eigen/Geometry>
#include <string>

namespace racer::core {

struct PinholeCamera {
  int width = 640;
  int height = 480;
  double fx = 337.0, fy = 337.0;  ///< px (default ~87 deg horizontal field of view at 640 px)
  double cx = 319.5, cy = 239.5;  ///< px
  double depth_scale = 1000.0;    ///< PNG units per metre (1000 = mm, 5000 = TUM)
  double min_range = 0.2;         ///< m
  double max_range = 10.0;        ///< m
  /// Maps camera-frame points into the body frame (file key T_body_camera).
  Eigen::Isometry3d body_T_camera = Eigen::Isometry3d::Identity();

  /// Horizontal field of view, rad.
  double horizontalFov() const;
  /// False with a reason (field name first) when a parameter is out of range: sides 1..8192 px,
  /// fx, fy in [1, 1e6] px, depth_scale in [1e-3, 1e6], ranges <= 1e4 m, body_T_camera finite
  /// with a proper rotation (orthonormal, determinant +1; a mirror image is rejected).
  bool isValid(std::string* why) const;
};

}  // namespace racer::core
