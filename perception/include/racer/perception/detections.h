#pragma once
// Detector outputs: gates and obstacles in one frame, in the camera frame (OpenCV axes) as the
// detector returns them, or in another frame after transformDetections.

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "racer/core/track.h"
#include "racer/perception/depth_frame.h"

namespace racer::perception {

struct GateDetection {
  core::GateShape shape = core::GateShape::kRing;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();   ///< m, centre of the gate (tube centre-line)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit, points away from the camera
  double radius = 0.0;  ///< ring: centre-line radius; rectangle: half the smaller opening side
  Eigen::Vector2d size = Eigen::Vector2d::Zero();  ///< rectangle opening [w, h] (0 for rings)
  int inliers = 0;                                 ///< points supporting the model
  double confidence = 0.0;                         ///< in [0, 1]: angular coverage x inlier share
  double visible_fraction = 0.0;  ///< share of the outline inside the image and unoccluded
  Eigen::Matrix3d center_covariance = Eigen::Matrix3d::Zero();  ///< m^2
  /// Ring: tube radius used for the depth-bias correction (m): estimated from the tube's
  /// cross-section width in the image, or the known gate thickness / 2 when given. Rectangle:
  /// half the estimated bar width.
  double tube_radius = 0.0;
  double arc_fraction = 0.0;  ///< ring: share of the outline (angular bins) holding inliers
};

struct ObstacleDetection {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< m
  /// Semi-axes (m) of an ellipsoid aligned with the axes of the frame the detection is in.
  Eigen::Vector3d extent = Eigen::Vector3d::Zero();
  int points = 0;
  /// The object's segment reaches the image border: centre and extent are those of the part in
  /// view (biased towards the image centre, by up to the object's size).
  bool truncated = false;
};

struct DetectionTimings {
  double check_ms = 0.0;    ///< frame validation
  double cloud_ms = 0.0;    ///< back-projection onto the point grid
  double ground_ms = 0.0;   ///< ground plane estimation and removal
  double segment_ms = 0.0;  ///< connected components
  double fit_ms = 0.0;      ///< ring / rectangle / obstacle fitting
  double total_ms = 0.0;
};

struct DetectionSummary {
  FrameStatus status = FrameStatus::kOk;
  std::string message;  ///< one line; empty when kOk
  int valid_pixels = 0;
  int segments = 0;  ///< connected components considered
  bool ground_found = false;
  Eigen::Vector4d ground_plane_camera = Eigen::Vector4d::Zero();  ///< n (up), d: n.p + d = 0
  DetectionTimings timings;
  bool ok() const { return status == FrameStatus::kOk; }
};

struct FrameDetections {
  std::vector<GateDetection> gates;
  std::vector<ObstacleDetection> obstacles;
  DetectionSummary summary;
};

/// Maps camera-frame detections into another frame (e.g. world_T_camera). Normals and
/// covariances rotate; obstacle extents become the conservative axis-aligned box |R| e.
GateDetection transformGate(const GateDetection& gate, const Eigen::Isometry3d& target_T_camera);
ObstacleDetection transformObstacle(const ObstacleDetection& obstacle,
                                    const Eigen::Isometry3d& target_T_camera);
/// Every gate and obstacle of a camera-frame result mapped by target_T_camera (summary kept).
FrameDetections transformDetections(const FrameDetections& detections,
                                    const Eigen::Isometry3d& target_T_camera);

}  // namespace racer::perception
