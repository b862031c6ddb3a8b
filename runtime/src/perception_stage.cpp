#include "racer/runtime/perception_stage.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "racer/core/status.h"

namespace racer::runtime {

bool DetectionFilterOptions::isValid(std::string* why) const {
  if (!(std::isfinite(gate_radius_tolerance) && gate_radius_tolerance > 0.0))
    return core::fail(why, "gate_radius_tolerance: must be > 0");
  if (!(std::isfinite(duplicate_distance) && duplicate_distance > 0.0))
    return core::fail(why, "duplicate_distance: must be > 0");
  return true;
}

bool PerceptionOptions::isValid(std::string* why) const {
  std::string inner;
  if (!detector.isValid(&inner)) return core::fail(why, "detector." + inner);
  if (!filter.isValid(&inner)) return core::fail(why, "filter." + inner);
  if (!detection_noise.isValid(&inner)) return core::fail(why, "detection_noise." + inner);
  if (!(std::isfinite(obstacle_shape_share) && obstacle_shape_share >= 0.0))
    return core::fail(why, "obstacle_shape_share: must be >= 0");
  if (!(std::isfinite(truncated_obstacle_share) && truncated_obstacle_share >= 0.0))
    return core::fail(why, "truncated_obstacle_share: must be >= 0");
  if (!(partial_obstacle_ratio >= 0.0 && partial_obstacle_ratio <= 1.0))
    return core::fail(why, "partial_obstacle_ratio: must be in [0, 1]");
  return true;
}

estimation::PositionMeasurement worldMeasurement(const Eigen::Vector3d& p_camera, double t,
                                                 const Eigen::Isometry3d& world_T_body,
                                                 const core::PinholeCamera& camera,
                                                 const estimation::DetectionNoise& noise) {
  return estimation::cameraToWorldMeasurement(p_camera, t, world_T_body, camera.body_T_camera,
                                              noise);
}

namespace {
// The map's ring tube radius when every ring of it has the same thickness (the detector then
// uses it instead of estimating it per ring); 0 otherwise.
double mapTubeRadius(const core::Track& map) {
  double thickness = 0.0;
  for (const core::Gate& g : map.gates) {
    if (g.shape != core::GateShape::kRing) continue;
    if (thickness > 0.0 && g.thickness != thickness) return 0.0;
    thickness = g.thickness;
  }
  return thickness > 0.0 ? 0.5 * thickness : 0.0;
}

PerceptionOptions withMapTube(PerceptionOptions options, const core::Track& map) {
  if (options.use_map_tube_radius && options.detector.known_tube_radius == 0.0)
    options.detector.known_tube_radius = mapTubeRadius(map);
  return options;
}
}  // namespace

PerceptionStage::PerceptionStage(core::PinholeCamera camera, core::Track map,
                                 PerceptionOptions options)
    : camera_(std::move(camera)),
      map_(std::move(map)),
      options_(withMapTube(std::move(options), map_)),
      detector_(options_.detector) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("perception options: " + why);
  if (!camera_.isValid(&why)) throw std::invalid_argument("camera: " + why);
  for (std::size_t i = 0; i < map_.obstacles.size(); ++i) {
    const double size = map_.obstacles[i].semi_axes.maxCoeff();
    largest_obstacle_semi_axis_ = std::max(largest_obstacle_semi_axis_, size);
    smallest_obstacle_size_ = i == 0 ? size : std::min(smallest_obstacle_size_, size);
  }
}

MeasurementBatch PerceptionStage::process(const core::DepthImageView& frame,
                                          const Eigen::Isometry3d& world_T_body) {
  MeasurementBatch batch;
  batch.t = frame.t;
  batch.world_T_body = world_T_body;
  const Eigen::Isometry3d world_T_camera = world_T_body * camera_.body_T_camera;
  const core::Stopwatch watch;
  // The pose gives the detector the expected up direction of the ground; the detections are
  // in the camera frame and worldMeasurement maps them.
  const Eigen::Vector3d up_camera = perception::upInCamera(world_T_camera);
  const perception::FrameDetections det = detector_.detect(frame, camera_, &up_camera);
  batch.detect_ms = watch.ms();
  batch.ok = det.summary.ok();
  batch.message = det.summary.message;
  const perception::FrameDetections det_world =
      perception::transformDetections(det, world_T_camera);
  batch.gates_world = det_world.gates;
  batch.obstacles_world = det_world.obstacles;
  batch.gate_used.assign(det.gates.size(), false);
  for (std::size_t i = 0; i < det.gates.size(); ++i) {
    const perception::GateDetection& g = det.gates[i];
    bool plausible = false;  // a gate of the map with this shape and size
    for (const core::Gate& m : map_.gates) {
      if (m.shape != g.shape) continue;
      const double tolerance = options_.filter.gate_radius_tolerance;
      if (m.shape == core::GateShape::kRing)
        plausible |= std::abs(m.radius - g.radius) < tolerance;
      else
        plausible |= (m.size - g.size).cwiseAbs().maxCoeff() < tolerance;
    }
    if (!plausible) continue;
    bool duplicate = false;  // two fits of one gate in the same frame
    for (const estimation::GateMeasurement& m : batch.gates)
      duplicate |= (m.position.position_world - batch.gates_world[i].center).norm() <
                   options_.filter.duplicate_distance;
    if (duplicate) continue;
    batch.gate_used[i] = true;
    batch.gates.push_back(
        {worldMeasurement(g.center, frame.t, world_T_body, camera_, options_.detection_noise),
         g.shape});
  }
  for (const perception::ObstacleDetection& ob : det.obstacles) {
    estimation::ObstacleMeasurement m;
    m.center =
        worldMeasurement(ob.center, frame.t, world_T_body, camera_, options_.detection_noise);
    const bool partial = ob.truncated || ob.extent.maxCoeff() < options_.partial_obstacle_ratio *
                                                                    smallest_obstacle_size_;
    const Eigen::Vector3d size_camera =
        partial ? ob.extent.cwiseMax(largest_obstacle_semi_axis_) : ob.extent;
    const double share =
        partial ? options_.truncated_obstacle_share : options_.obstacle_shape_share;
    const Eigen::Vector3d shape_variance_camera = (share * size_camera).array().square();
    const Eigen::Matrix3d world_R_camera = world_T_camera.linear();
    m.center.covariance_world +=
        world_R_camera * shape_variance_camera.asDiagonal() * world_R_camera.transpose();
    m.semi_axes = ob.extent.cwiseMax(0.05);
    m.truncated = partial;
    batch.obstacles.push_back(m);
  }
  return batch;
}

}  // namespace racer::runtime
