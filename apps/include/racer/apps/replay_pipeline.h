#pragma once
// Open-loop processing of recorded (or live) depth frames at known body poses, on the frames'
// own clock: perception (GateDetector) -> the closed loop's detection filter -> per-gate
// tracking against the prior map (when a track is given) -> replanning through the next gates
// from the recorded state (when a track and a quadrotor are given). Frame by frame, so that
// `racer replay` and `racer live` share it.
//
// Detection metrics (when a ground-truth track is given), per frame at the frame's time t:
//   - a true gate is *visible* when its centre (motion at t) projects inside the image at a
//     depth within the camera's [min_range, max_range] and the camera looks at its face: the
//     angle between the line of sight to the centre and the gate normal (either side) is below
//     ReplayOptions::max_view_angle_deg. Occlusion is not modelled, and a close gate whose
//     ring runs out of the image still counts: recall includes partial views;
//   - every raw detector gate is matched to the nearest true gate centre (motion at t) of the
//     same shape; it is a true positive when that distance is below match_distance and no
//     nearer detection of the frame took that gate (greedy by distance), else a false positive;
//   - recall = visible gates matched / visible gates; precision = true positives / detections
//     (a true positive of a gate that is not fully visible still counts for precision).
// Tracker prediction error: after each frame's update, for every gate that got a detection,
// |prediction(t + prediction_horizon) - truth(t + prediction_horizon)|.

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "racer/apps/pipeline.h"  // TimingStats
#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/track.h"
#include "racer/datasets/dataset.h"
#include "racer/estimation/measurement_model.h"
#include "racer/estimation/world_tracker.h"
#include "racer/perception/gate_detector.h"
#include "racer/planning/replanner.h"

namespace racer::apps {

// ---------------------------------------------------------------------------------------------
// Pieces shared with the closed loop (pipeline.cpp does the same inline in detectFrame and
// GateTrackers::updateGates; see the notes there).

struct DetectionFilterOptions {
  /// m: ring detections whose radius (rectangles: any side) differs from every map gate of the
  /// same shape by more than this are dropped (clutter, partial fits).
  double gate_radius_tolerance = 0.3;
  /// m: a gate detection closer than this to an earlier one of the same frame is dropped.
  double duplicate_distance = 0.5;
  bool isValid(std::string* why) const;
};

/// Gate detections that passed the filter, as world-frame measurements.
struct FilteredGates {
  std::vector<estimation::PositionMeasurement> measurements;
  std::vector<core::GateShape> shapes;
  std::vector<int> detection_index;  ///< index into the detector's (world-frame) gate list
};

/// The closed loop's filter of one frame: `gates_world` are detector gates in the world frame
/// (detector called with world_T_camera), `map` gives the shapes and sizes that are plausible.
FilteredGates filterGateDetections(const std::vector<perception::GateDetection>& gates_world,
                                   const core::Track& map, const Eigen::Isometry3d& world_T_body,
                                   const core::PinholeCamera& camera, double t,
                                   const DetectionFilterOptions& options,
                                   const estimation::DetectionNoise& noise);

/// Association of one frame's gate measurements to gates: each measurement goes to the gate
/// of the same shape whose prediction at t is nearest, and each gate keeps only its nearest
/// measurement. Returns per gate the measurement index or -1.
std::vector<int> associateNearestGate(const std::vector<estimation::PositionMeasurement>& gates,
                                      const std::vector<core::GateShape>& shapes,
                                      const std::vector<core::TimeFunctionPtr>& predictions,
                                      const std::vector<core::GateShape>& gate_shapes, double t);

// ---------------------------------------------------------------------------------------------
// Ground truth

/// True gates visible in a frame (see the definition at the top). Indices into track.gates.
std::vector<int> visibleGates(const core::Track& track, double t,
                              const Eigen::Isometry3d& world_T_camera,
                              const core::PinholeCamera& camera, double max_view_angle_deg);

struct FrameMatch {
  std::vector<int> detection_gate;      ///< per detection: true gate index (true positive) or -1
  std::vector<double> detection_error;  ///< m, distance to that gate's centre (TP only, else 0)
  std::vector<int> visible;             ///< visible true gates
};

/// Matches world-frame detections of one frame to the true gates (see the top of the file).
FrameMatch matchDetections(const std::vector<perception::GateDetection>& gates_world,
                           const core::Track& truth, double t,
                           const Eigen::Isometry3d& world_T_camera,
                           const core::PinholeCamera& camera, double match_distance,
                           double max_view_angle_deg);

/// Accumulates FrameMatches into recall, precision and centre errors per gate and overall.
class DetectionMetrics {
 public:
  explicit DetectionMetrics(int num_gates = 0);
  void add(const FrameMatch& match);

  struct Gate {
    int visible = 0;                    ///< frames in which it was visible
    int visible_detected = 0;           ///< ... and matched
    int true_positives = 0;             ///< matched detections (visible or not)
    std::vector<double> center_errors;  ///< m, of its true positives
  };
  const std::vector<Gate>& gates() const { return gates_; }
  int detections() const { return detections_; }
  int truePositives() const { return true_positives_; }
  int visible() const;
  int visibleDetected() const;
  double recall() const;     ///< NaN when no gate was visible
  double precision() const;  ///< NaN without detections
  std::vector<double> centerErrors() const;

 private:
  std::vector<Gate> gates_;
  int detections_ = 0, true_positives_ = 0;
};

// ---------------------------------------------------------------------------------------------
// The stage

struct ReplayOptions {
  perception::GateDetectorOptions detector;
  DetectionFilterOptions filter;
  estimation::DetectionNoise detection_noise;
  estimation::WorldTrackerOptions tracker;
  /// Local planner settings (apps load them from config/planner.yaml); horizon N = 2.
  planning::ReplannerOptions replanner;
  double replan_rate = 10.0;  ///< Hz on the frames' clock; 0 disables replanning
  /// s: velocity of the replan start state from the poses of frames at most this far apart
  /// (otherwise the replan starts at rest).
  double max_velocity_dt = 0.2;
  /// A crossing of a gate plane counts (advances the next gate) within this many gate radii.
  double crossing_zone = 3.0;
  double match_distance = 0.5;       ///< m, true-positive radius around a true gate centre
  double max_view_angle_deg = 60.0;  ///< visible: line of sight within this of the normal
  double prediction_horizon = 0.5;   ///< s, tracker prediction error look-ahead
  ReplayOptions();
  bool isValid(std::string* why) const;
};

/// What one frame produced. Detections are in the world frame.
struct FrameResult {
  double t = 0.0;
  bool ok = true;       ///< detector status ok
  std::string message;  ///< detector message when not ok
  std::vector<perception::GateDetection> gates;
  std::vector<perception::ObstacleDetection> obstacles;
  std::vector<bool> gate_used;  ///< per gate detection: passed the filter (fed to the tracker)
  FrameMatch match;             ///< empty without ground truth
  double detect_ms = 0.0;
  bool replanned = false, replan_accepted = false;
  double replan_ms = 0.0;
  int next_gate = 0;  ///< sequence index of the next gate after this frame
};

struct ReplaySummary {
  int frames = 0;         ///< processed
  int frames_failed = 0;  ///< detector rejected the frame (status not ok)
  bool has_ground_truth = false;
  DetectionMetrics metrics;
  std::vector<double> prediction_errors;  ///< m, see the top of the file
  TimingStats detect_ms, replan_ms;
  int replans = 0, replans_accepted = 0;
  int gates_crossed = 0;  ///< sequence gates whose plane the recorded path crossed
};

class ReplayPipeline {
 public:
  /// truth: ground-truth track (metrics) — also the prior map of the tracker unless `prior`
  /// is given; without either no tracking and no replanning. quadrotor: needed for replanning.
  /// Throws std::invalid_argument on invalid options or camera.
  ReplayPipeline(core::PinholeCamera camera, std::optional<core::Track> truth,
                 std::optional<core::Track> prior, std::optional<core::QuadrotorParams> quadrotor,
                 ReplayOptions options = {});
  ~ReplayPipeline();
  ReplayPipeline(const ReplayPipeline&) = delete;
  ReplayPipeline& operator=(const ReplayPipeline&) = delete;

  /// Processes one frame (times must not decrease) taken at world_T_body.
  FrameResult process(const datasets::DepthImage& image, const Eigen::Isometry3d& world_T_body);
  /// Same for a raw buffer (width x height metres, row-major), e.g. a simulator frame.
  FrameResult process(double t, int width, int height, const float* depth_m,
                      const Eigen::Isometry3d& world_T_body);

  ReplaySummary summary() const;
  const core::PinholeCamera& camera() const { return camera_; }
  const std::optional<core::Track>& truth() const { return truth_; }
  /// Tracker prediction of gate i at t (prior map order), or null without a prior map.
  core::TimeFunctionPtr gatePrediction(int i) const;

 private:
  struct Tracking;
  core::PinholeCamera camera_;
  std::optional<core::Track> truth_;
  std::optional<core::QuadrotorParams> quadrotor_;
  ReplayOptions options_;
  perception::GateDetector detector_;
  std::unique_ptr<Tracking> tracking_;
  std::unique_ptr<planning::Replanner> replanner_;
  ReplaySummary summary_;
  std::vector<double> detect_ms_, replan_ms_;
  std::optional<datasets::StampedPose> previous_pose_;
  double next_replan_ = -1e300;
  int next_gate_ = 0;
  bool have_side_ = false;
  double previous_side_ = 0.0;
};

}  // namespace racer::apps
