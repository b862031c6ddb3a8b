#include "racer/estimation/measurement_model.h"

#include <algorithm>
#include <cmath>

namespace racer::estimation {

bool DetectionNoise::isValid(std::string* why) const {
  auto bad = [&](const char* msg) {
    if (why) *why = msg;
    return false;
  };
  if (!(std::isfinite(depth_quadratic) && depth_quadratic >= 0.0))
    return bad("depth_quadratic: must be >= 0");
  if (!(std::isfinite(lateral_linear) && lateral_linear >= 0.0))
    return bad("lateral_linear: must be >= 0");
  if (!(std::isfinite(floor) && floor > 0.0)) return bad("floor: must be > 0");
  return true;
}

PositionMeasurement cameraToWorldMeasurement(const Eigen::Vector3d& p_camera, double t,
                                             const Eigen::Isometry3d& world_T_body,
                                             const Eigen::Isometry3d& body_T_camera,
                                             const DetectionNoise& noise) {
  const Eigen::Isometry3d world_T_camera = world_T_body * body_T_camera;
  const double z = std::max(p_camera.z(), 0.0);
  const double sigma_depth = noise.floor + noise.depth_quadratic * z * z;
  const double sigma_lateral = noise.floor + noise.lateral_linear * z;
  const Eigen::Vector3d variances_camera(sigma_lateral * sigma_lateral,
                                         sigma_lateral * sigma_lateral, sigma_depth * sigma_depth);
  const Eigen::Matrix3d world_R_camera = world_T_camera.linear();
  PositionMeasurement m;
  m.t = t;
  m.position_world = world_T_camera * p_camera;
  m.covariance_world = world_R_camera * variances_camera.asDiagonal() * world_R_camera.transpose();
  return m;
}

}  // namespace racer::estimation
