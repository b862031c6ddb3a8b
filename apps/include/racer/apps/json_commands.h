#pragma once
// The JSON bodies of `racer plan`, `racer traj` and `racer detect`, callable from other front
// ends (the Python module in python/) with input that is not a file. Same fields, same one-line
// InputError messages as the command line.

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/io/yaml_field.h"

namespace racer::apps {

/// `racer plan`: `root` is a problem map (track, quadrotor, planner, start); relative paths
/// resolve against root.directory(). `config_dir` holds planner.yaml.
nlohmann::json planJson(const YamlField& root, const std::string& config_dir);

/// `racer traj`: `root` holds head, tail, waypoints and durations or total_time + pieces.
nlohmann::json trajJson(const YamlField& root);

/// Body pose in the world from `px py pz qw qx qy qz` (empty: identity); InputError naming
/// `option` when not 7 finite numbers, a position beyond 1e5 m or a zero quaternion.
Eigen::Isometry3d bodyPoseArgument(const std::vector<double>& pose, const std::string& option);
/// Camera pose in the world from a body pose `px py pz qw qx qy qz` (empty: none). `option`
/// names the input in error messages ("--pose").
std::optional<Eigen::Isometry3d> worldTCameraFromPose(const std::vector<double>& pose,
                                                      const core::PinholeCamera& camera,
                                                      const std::string& option);

/// `racer detect` on a z-depth image in metres (camera.width x camera.height, row-major).
/// `source` names the image in messages; world_T_camera may be null (camera-frame output).
/// gate_thickness: ring tube diameter (m) when known, 0 to estimate it per ring.
nlohmann::json detectJson(const core::PinholeCamera& camera, const float* depth_m,
                          const Eigen::Isometry3d* world_T_camera, bool allow_nan,
                          const std::string& source, double gate_thickness = 0.0);

}  // namespace racer::apps
