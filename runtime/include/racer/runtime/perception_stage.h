#pragma once
// The perception stage of the runtime: one depth frame at a body pose -> the detector ->
// plausibility filter against the map -> world-frame measurements with range-dependent
// covariance, ready for the gate tracks. Every mode (simulation, replay, live, flight) runs
// this one stage.

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/depth_image.h"
#include "racer/core/track.h"
#include "racer/estimation/gate_tracks.h"
#include "racer/estimation/measurement_model.h"
#include "racer/perception/gate_detector.h"

namespace racer::runtime {

struct DetectionFilterOptions {
  /// m: ring detections whose radius (rectangles: any side) differs from every map gate of the
  /// same shape by more than this are dropped (clutter, partial fits).
  double gate_radius_tolerance = 0.3;
  /// m: a gate detection closer than this to an earlier one of the same frame is dropped.
  double duplicate_distance = 0.5;
  bool isValid(std::string* why) const;
};

struct PerceptionOptions {
  perception::GateDetectorOptions detector;
  /// The gates' tube radius from the map (when all rings share a thickness) instead of the
  /// detector's estimate per ring.
  bool use_map_tube_radius = true;
  DetectionFilterOptions filter;
  estimation::DetectionNoise detection_noise;
  /// An obstacle's centre is fitted to its visible surface, so beyond the depth noise it is
  /// uncertain by a share of its size: per camera axis std share x the detected semi-axis,
  /// added in quadrature. Measured in closed loop (default track, seeds 1000..1005, 421
  /// detections): rms error / |semi-axes| 0.24 for whole segments and 0.82 for segments cut by
  /// the image border, where the depth noise alone claims a 0.02-0.06 m std per axis against
  /// median errors of 0.16 / 0.38 m. >= 0. Both 0 (the depth noise alone) by default: with
  /// 0.25 / 0.8 the default track completed 189 / 200 (O1 predictions ran away: see
  /// estimation::WorldTrackerOptions::obstacle_reset_margin), with 0 / 0.8 191 / 200 although
  /// the obstacles' 0.25 s prediction error fell from 0.73 / 0.68 m median to 0.32 / 0.48 m
  /// (O1 / O2), against 196 / 200; with the lost-track restart as well, 191 / 200 (0.25 / 0.8)
  /// and 193 / 200 (0 / 0.8) against 196 / 200.
  double obstacle_shape_share = 0.0;
  /// The same share for an obstacle whose segment reaches the image border
  /// (perception::ObstacleDetection::truncated), applied per camera axis to the larger of the
  /// detected semi-axis and the largest semi-axis of the map's obstacles: the part out of view
  /// can be as large as the obstacle, while the part in view shrinks as the border cuts it (in
  /// the default track's seed 1000, O1's truncated centres sat 0.39 m above the truth with a
  /// visible extent of 0.13 m, so a share of the visible extent claimed a 0.1 m std). >= 0.
  /// With 0.5 (and partial_obstacle_ratio, obstacle_bound_margin and the relock rule of
  /// session 17) the obstacles' 0.25 s prediction error on the default track fell from
  /// 0.60 / 1.87 m (O1, median / p95) and 0.42 / 1.68 m (O2) to 0.29 / 0.87 and 0.31 / 1.41 m;
  /// completions 191 / 200 against 194 / 200 and fault soak 1..200 142 + 26 safe
  /// stops against 140 + 30 (both within the scatter).
  double truncated_obstacle_share = 0.5;
  /// A detection whose largest detected semi-axis is below this share of the smallest largest
  /// semi-axis among the map's obstacles is a partial view as well (part of it hidden behind
  /// something nearer), treated like a truncated one: O1 of the default track (0.4 x 0.4
  /// x 0.8 m) came out of such views at 0.14-0.27 m extent, 0.5-0.7 m above its centre, with
  /// a 0.02 m std and not cut by the border. In [0, 1]; 0 disables. Whole views measured
  /// 0.39-0.7 m on the default track's obstacles (smallest largest semi-axis 0.6 m).
  double partial_obstacle_ratio = 0.5;
  bool isValid(std::string* why) const;
};

/// What one frame produced.
struct MeasurementBatch {
  double t = 0.0;                                                  ///< s, capture time
  bool ok = true;                                                  ///< detector status ok
  std::string message;                                             ///< detector message when not ok
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();  ///< pose used
  std::vector<perception::GateDetection> gates_world;  ///< raw detector gates, world frame
  std::vector<perception::ObstacleDetection> obstacles_world;
  std::vector<bool> gate_used;  ///< per raw gate: passed the filter (fed to the tracks)
  std::vector<estimation::GateMeasurement> gates;          ///< filtered, world frame
  std::vector<estimation::ObstacleMeasurement> obstacles;  ///< world frame
  double detect_ms = 0.0;  ///< wall-clock compute time of the detector
};

/// One camera-frame point seen at world_T_camera, as a world measurement. The covariance is
/// evaluated at the point's depth in the camera (estimation::cameraToWorldMeasurement).
estimation::PositionMeasurement worldMeasurement(const Eigen::Vector3d& p_camera, double t,
                                                 const Eigen::Isometry3d& world_T_body,
                                                 const core::PinholeCamera& camera,
                                                 const estimation::DetectionNoise& noise);

class PerceptionStage {
 public:
  /// `map` gives the shapes and sizes that are plausible. Throws std::invalid_argument on
  /// invalid options or camera.
  PerceptionStage(core::PinholeCamera camera, core::Track map, PerceptionOptions options);

  /// Detects in one frame taken at world_T_body (frame.t is its capture time).
  MeasurementBatch process(const core::DepthImageView& frame,
                           const Eigen::Isometry3d& world_T_body);

  const core::PinholeCamera& camera() const { return camera_; }
  const PerceptionOptions& options() const { return options_; }

 private:
  core::PinholeCamera camera_;
  core::Track map_;
  double largest_obstacle_semi_axis_ = 0.0;  ///< m, over map_.obstacles
  double smallest_obstacle_size_ = 0.0;  ///< m, min over map_.obstacles of the largest semi-axis
  PerceptionOptions options_;
  perception::GateDetector detector_;
};

}  // namespace racer::runtime
