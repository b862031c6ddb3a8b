#pragma once
// Recorded or live frames at known poses through the runtime pipeline, open loop: the same
// perception, tracks, arbiter and global reference as a flight, with detection metrics when a
// ground-truth track is given. `racer replay` runs it on the recorded clock (plans solved at
// once, deterministic); `racer live` on the wall clock with the planner on its own thread.
//
// The state estimate of a frame is its pose, with the velocity from the previous frame's pose
// when at most max_velocity_dt earlier (otherwise at rest).
// Tracker prediction error: after each frame's update, for every gate that got a detection,
// |prediction(t + prediction_horizon) - truth(t + prediction_horizon)|.

#include <optional>

#include "racer/runtime/evaluation.h"
#include "racer/runtime/pipeline.h"

namespace racer::runtime {

struct ReplayOptions {
  PipelineOptions pipeline;
  bool replan = true;                ///< needs a map and a quadrotor
  double max_velocity_dt = 0.2;      ///< s
  double match_distance = 0.5;       ///< m, true-positive radius around a true gate centre
  double max_view_angle_deg = 60.0;  ///< visible: line of sight within this of the normal
  double prediction_horizon = 0.5;   ///< s, tracker prediction error look-ahead
  bool isValid(std::string* why) const;
};

struct ReplayFrame {
  MeasurementBatch batch;
  FrameMatch match;  ///< empty without ground truth
  bool plan_changed = false;
  int next_gate = 0;  ///< the pipeline's next sequence gate after this frame
};

struct ReplaySummary {
  int frames = 0;         ///< processed
  int frames_failed = 0;  ///< the detector rejected the frame
  bool has_ground_truth = false;
  DetectionMetrics metrics;
  std::vector<double> prediction_errors;  ///< m
  core::TimingStats detect_ms, replan_ms;
  int replans = 0, replans_accepted = 0, replans_kept_previous = 0;
  int gates_crossed = 0;  ///< the pipeline's own passages along the recorded path
  int track_resets = 0;
  bool global_usable = false;
  double global_lap = 0.0;
  /// Per map gate: the prediction at the last frame's time (with a map).
  std::vector<Eigen::Vector3d> final_gate_estimates;
  double final_estimate_time = 0.0;
};

class ReplaySession {
 public:
  /// truth: ground truth (metrics) and the map unless `prior` is given; without either, only
  /// detection. quadrotor: needed for replanning. Throws std::invalid_argument on bad input.
  ReplaySession(core::PinholeCamera camera, std::optional<core::Track> truth,
                std::optional<core::Track> prior, std::optional<core::QuadrotorParams> quadrotor,
                ReplayOptions options, const ExecutorFactory& make_executor);
  ~ReplaySession();

  /// Plans the global reference from the start pose at time t (before the first frame; a
  /// live loop calls it before the stream starts, so the solve costs no frame). Without it,
  /// the first process() does it. Only the first call has an effect.
  void start(const Eigen::Isometry3d& world_T_body, double t);
  /// One frame (times must not decrease) taken at world_T_body.
  ReplayFrame process(const core::DepthImageView& frame, const Eigen::Isometry3d& world_T_body);
  /// Detection only (no tracks, no planning): the cost of a frame, for overload tests.
  void detectOnly(const core::DepthImageView& frame, const Eigen::Isometry3d& world_T_body);
  ReplaySummary summary() const;
  const std::optional<core::Track>& truth() const { return truth_; }
  const Pipeline* pipeline() const { return pipeline_.get(); }

 private:
  core::PinholeCamera camera_;
  std::optional<core::Track> truth_;
  ReplayOptions options_;
  std::unique_ptr<Pipeline> pipeline_;           // with a map
  std::unique_ptr<PerceptionStage> perception_;  // without one (detection only)
  std::unique_ptr<PerceptionStage> spare_;       // detectOnly()
  bool replan_ = false;
  bool started_ = false;
  ReplaySummary summary_;
  std::vector<double> detect_ms_;
  std::optional<std::pair<double, Eigen::Vector3d>> previous_position_;
};

}  // namespace racer::runtime
