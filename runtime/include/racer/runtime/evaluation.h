#pragma once
// Detection metrics against ground truth, per frame at the frame's time t:
//   - a true gate is *visible* when its centre (motion at t) projects inside the image at a
//     depth within the camera's [min_range, max_range] and the camera looks at its face: the
//     angle between the line of sight to the centre and the gate normal (either side) is below
//     max_view_angle_deg. Occlusion is not modelled, and a close gate whose ring runs out of
//     the image still counts: recall includes partial views;
//   - every raw detector gate is matched to the nearest true gate centre (motion at t) of the
//     same shape; it is a true positive when that distance is below match_distance and no
//     nearer detection of the frame took that gate (greedy by distance), else a false positive;
//   - recall = visible gates matched / visible gates; precision = true positives / detections
//     (a true positive of a gate that is not fully visible still counts for precision).
// Scoring only: the flight software never sees the truth.

#include <Eigen/Geometry>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/track.h"
#include "racer/perception/detections.h"

namespace racer::runtime {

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

}  // namespace racer::runtime
