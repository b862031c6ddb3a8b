#pragma once
// From a detector's camera-frame point to a world-frame PositionMeasurement with a
// range-dependent covariance: structured-light / stereo depth noise grows quadratically with
// range (sigma_z = k z^2, e.g. Nguyen, Izadi & Lovell 2012 for the Kinect; the architecture
// document's synthetic scenes use k = 0.0015), the lateral error linearly. Camera frame: OpenCV (x
// right, y down, z forward).

#include <Eigen/Geometry>
#include <string>

#include "racer/estimation/motion_tracker.h"

namespace racer::estimation {

struct DetectionNoise {
  double depth_quadratic = 0.0015;  ///< k in sigma_depth = floor + k z^2, 1/m
  double lateral_linear = 0.003;    ///< sigma_lateral = floor + this * z (rad-like), -
  double floor = 0.01;              ///< m, added to both sigmas (fit / discretisation error)
  bool isValid(std::string* why) const;
};

/// p_world = world_T_body * body_T_camera * p_camera; covariance R_wc diag(sl^2, sl^2, sd^2)
/// R_wc^T with sl, sd evaluated at the point's depth z = p_camera.z() (m).
PositionMeasurement cameraToWorldMeasurement(const Eigen::Vector3d& p_camera, double t,
                                             const Eigen::Isometry3d& world_T_body,
                                             const Eigen::Isometry3d& body_T_camera,
                                             const DetectionNoise& noise = {});

}  // namespace racer::estimation
