// `racer detect DEPTH.png --camera CAMERA.yaml [--pose px py pz qw qx qy qz]`: one depth frame
// through the gate / obstacle detector (docs/ARCHITECTURE.md, Interfaces). The image is decoded
// here, at the edge (16-bit PNG in camera depth_scale units, or a 32-bit float TIFF/EXR in metres).

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>

#include "racer/apps/command.h"
#include "racer/apps/json_commands.h"
#include "racer/io/loaders.h"
#include "racer/io/yaml_field.h"
#include "racer/perception/gate_detector.h"

namespace racer::apps {
namespace {

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

constexpr double kMaxPosition = 1e5;  // m, |px|, |py|, |pz| of --pose

struct DetectArgs {
  std::string depth_file;
  std::string camera_file;
  std::vector<double> pose;  // px py pz qw qx qy qz (body in the world)
  bool allow_nan = false;
  double gate_thickness = 0.0;  // m, ring tube diameter when known (0: estimated per ring)
};

}  // namespace

Eigen::Isometry3d bodyPoseArgument(const std::vector<double>& pose, const std::string& option) {
  if (pose.empty()) return Eigen::Isometry3d::Identity();
  if (pose.size() != 7)
    throw InputError(option + ": expected 7 numbers px py pz qw qx qy qz, got " +
                     std::to_string(pose.size()));
  for (double v : pose)
    if (!std::isfinite(v)) throw InputError(option + ": values must be finite");
  for (int i = 0; i < 3; ++i)
    if (!(std::abs(pose[i]) <= kMaxPosition))
      throw InputError(option + ": position values must be within +-1e5 m");
  Eigen::Quaterniond q(pose[3], pose[4], pose[5], pose[6]);
  // Scaled by the largest component first: the norm of huge components overflows to Inf and
  // normalising by it would give a zero (not a unit) quaternion.
  const double q_scale = q.coeffs().cwiseAbs().maxCoeff();
  if (!(q_scale > 0.0)) throw InputError(option + ": quaternion must be non-zero");
  q.coeffs() /= q_scale;
  q.normalize();
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  world_T_body.linear() = q.toRotationMatrix();
  world_T_body.translation() = Eigen::Vector3d(pose[0], pose[1], pose[2]);
  return world_T_body;
}

std::optional<Eigen::Isometry3d> worldTCameraFromPose(const std::vector<double>& pose,
                                                      const core::PinholeCamera& camera,
                                                      const std::string& option) {
  if (pose.empty()) return std::nullopt;
  return bodyPoseArgument(pose, option) * camera.body_T_camera;
}

nlohmann::json detectJson(const core::PinholeCamera& camera, const float* depth_m,
                          const Eigen::Isometry3d* world_T_camera, bool allow_nan,
                          const std::string& source, double gate_thickness) {
  perception::GateDetectorOptions options;
  options.allow_non_finite = allow_nan;
  if (gate_thickness != 0.0) {
    if (!std::isfinite(gate_thickness) || gate_thickness < 0.0 ||
        0.5 * gate_thickness >= options.min_radius)
      throw InputError("--gate-thickness: must be a tube diameter in (0, " +
                       std::to_string(2.0 * options.min_radius) + ") m");
    options.known_tube_radius = 0.5 * gate_thickness;
  }
  perception::GateDetector detector(options);
  const perception::DepthFrame frame{camera.width, camera.height, depth_m};
  // The detector works in the camera frame; the pose gives its ground prior and the output frame.
  const Eigen::Vector3d up_camera =
      world_T_camera ? perception::upInCamera(*world_T_camera) : Eigen::Vector3d::Zero();
  const perception::FrameDetections det_camera =
      detector.detect(frame, camera, world_T_camera ? &up_camera : nullptr);
  const perception::FrameDetections det =
      world_T_camera ? perception::transformDetections(det_camera, *world_T_camera) : det_camera;

  // Corrupt pixel values are bad input, not "no result".
  if (det.summary.status == perception::FrameStatus::kNonFiniteDepth)
    throw InputError(source + ": " + det.summary.message +
                     " (pass --allow-nan to treat them as missing returns)");
  if (det.summary.status == perception::FrameStatus::kNegativeDepth)
    throw InputError(source + ": " + det.summary.message);
  nlohmann::json out;
  out["frame"] = world_T_camera ? "world" : "camera";
  out["status"] = perception::toString(det.summary.status);
  if (!det.summary.ok()) out["message"] = source + ": " + det.summary.message;
  nlohmann::json gates = nlohmann::json::array();
  for (const perception::GateDetection& g : det.gates) {
    nlohmann::json j;
    j["shape"] = g.shape == core::GateShape::kRing ? "ring" : "rectangle";
    j["center"] = vec(g.center);
    j["normal"] = vec(g.normal);
    j["radius"] = g.radius;
    if (g.shape == core::GateShape::kRectangle) j["size"] = {g.size.x(), g.size.y()};
    j["tube_radius"] = g.tube_radius;
    j["arc_fraction"] = g.arc_fraction;
    j["inliers"] = g.inliers;
    j["confidence"] = g.confidence;
    nlohmann::json cov = nlohmann::json::array();
    for (int r = 0; r < 3; ++r)
      cov.push_back(
          {g.center_covariance(r, 0), g.center_covariance(r, 1), g.center_covariance(r, 2)});
    j["center_covariance"] = cov;
    gates.push_back(j);
  }
  nlohmann::json obstacles = nlohmann::json::array();
  for (const perception::ObstacleDetection& o : det.obstacles)
    obstacles.push_back(
        {{"center", vec(o.center)}, {"extent", vec(o.extent)}, {"truncated", o.truncated}});
  out["gates"] = gates;
  out["obstacles"] = obstacles;
  out["ms"] = det.summary.timings.total_ms;
  out["ground_found"] = det.summary.ground_found;
  return out;
}

namespace {

nlohmann::json runDetect(const DetectArgs& args) {
  const core::PinholeCamera camera = loadCamera(args.camera_file);
  const std::optional<Eigen::Isometry3d> world_T_camera =
      worldTCameraFromPose(args.pose, camera, "--pose");
  const std::vector<float> depth = loadDepthImage(args.depth_file, camera, args.camera_file);
  return detectJson(camera, depth.data(), world_T_camera ? &*world_T_camera : nullptr,
                    args.allow_nan, args.depth_file, args.gate_thickness);
}

}  // namespace

void registerDetectCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("detect", "gates and obstacles in one depth frame");
  auto args = std::make_shared<DetectArgs>();
  sub->add_option("DEPTH", args->depth_file,
                  "depth image: 16-bit PNG (camera depth_scale units) or 32-bit float TIFF/EXR (m)")
      ->required();
  sub->add_option("--camera", args->camera_file, "camera YAML (intrinsics, range, T_body_camera)")
      ->required();
  sub->add_option("--pose", args->pose,
                  "body pose in the world: px py pz qw qx qy qz (outputs in the world frame)")
      ->expected(7);
  sub->add_flag("--allow-nan", args->allow_nan,
                "treat NaN/Inf pixels of float images as missing returns instead of rejecting");
  sub->add_option("--gate-thickness", args->gate_thickness,
                  "ring tube diameter in m when known (default: measured per ring in the image)");
  sub->callback([args] { runJsonCommand([args] { return runDetect(*args); }); });
}

}  // namespace racer::apps
