#pragma once
// Closed-loop racing on simulated time: the simulation harness around the runtime pipeline.
//
//   simulated clock + simulated depth camera (renders the world at the true pose) +
//   runtime::Pipeline (perception -> tracks -> replanning -> arbiter) + runtime::Controller
//   (MPC) + sim::QuadrotorSim (1 kHz) + scoring (gate passages, collisions) on the truth.
//
// The flight side sees only what a drone has: depth frames, the pose estimate, the prior map
// and the quadrotor's parameters. Truth renders frames and scores the run (and, in the
// known-gates ablation, is the map the planner is given). Detections reach the pipeline after
// the detection latency, plans after the planning latency, both on the simulated clock (fixed,
// or measured with measured_latency). All randomness is seeded from SimOptions::seed, so a
// run is a pure function of its inputs unless measured_latency is set.

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/status.h"
#include "racer/core/track.h"
#include "racer/harness/faults.h"
#include "racer/harness/prediction_error.h"
#include "racer/runtime/controller.h"
#include "racer/runtime/pipeline.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/odometry_error.h"
#include "racer/sim/quadrotor_sim.h"

namespace racer::harness {

/// What the simulator does: rates, latencies, faults, limits.
struct SimOptions {
  std::uint32_t seed = 1;                ///< prior map, depth noise, dropped frames and wind
  double camera_rate = 30.0;             ///< Hz, depth frames
  double mpc_rate = 100.0;               ///< Hz, controller commands (held in between)
  double detection_latency = 0.030;      ///< s, frame capture -> detections available
  double planning_latency = 0.005;       ///< s, replan start -> trajectory available
  double extra_detection_latency = 0.0;  ///< s, fault: added to every detection
  /// Apply the measured wall-clock compute time of detection / planning instead of the fixed
  /// latencies (breaks determinism).
  bool measured_latency = false;
  double drop_frames = 0.0;  ///< fault: fraction in [0, 1) of depth frames lost (seeded)
  /// Soak: the run draws its FaultProfile from its seed (drawFaultMix) and suffers it; the
  /// profile replaces drop_frames, extra_detection_latency and the odometry jump.
  bool fault_mix = false;
  /// Ablation: the planner gets the true gate and obstacle motions (no camera, no tracks), and
  /// flies on the true state (odometry is ignored: nothing seen could correct its drift).
  bool known_gates = false;
  double timeout = 60.0;    ///< s of simulated time
  double log_rate = 100.0;  ///< Hz, rows of RunSummary::log (0: no log)
  int threads = 2;          ///< renderer rows and replanner candidates
  sim::QuadrotorSimOptions quadrotor;
  sim::RenderOptions render;
  /// The pose estimate perception and control get (drift, noise, latency; seeded from seed).
  /// odometry.enabled = false gives them the true state: an ablation.
  sim::OdometryErrorOptions odometry;
  bool isValid(std::string* why) const;
};

/// How a run is scored (on the truth).
struct ScoringOptions {
  /// A crossing of a gate's plane counts as an attempt at that gate only within this many
  /// gate extents of its centre.
  double crossing_zone = 3.0;
  double finish_radius = 1.0;  ///< m: the lap ends within this distance of the finish
  /// s ahead at which predictions of moving gates and obstacles are scored (each > 0).
  std::vector<double> prediction_horizons{0.25, 0.5, 1.0};
  /// m: an obstacle detection within this distance of a moving obstacle's true position (in
  /// the odometry frame) counts as a detection of it, for prediction scoring.
  double obstacle_match_distance = 1.5;
  bool isValid(std::string* why) const;
};

struct ClosedLoopOptions {
  SimOptions sim;
  ScoringOptions scoring;
  runtime::PipelineOptions pipeline;  ///< planner settings: from the planner configuration
  runtime::ControllerOptions controller;
  bool isValid(std::string* why) const;
};

struct GateCrossing {
  int sequence_index = 0;
  std::string gate_id;
  double t = 0.0;       ///< s, plane crossing time
  double error = 0.0;   ///< m, distance to the true gate centre at the crossing
  bool inside = false;  ///< through the opening
};

/// One row of the flight log; true state in the world frame.
struct LogRow {
  double t = 0.0;
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero(), v_world = Eigen::Vector3d::Zero();
  Eigen::Quaterniond world_q_body = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_ref_world = Eigen::Vector3d::Zero();  ///< plan in force at t
  core::ThrustRateCommand command;
  int next_gate = 0;  ///< sequence index of the next gate (scoring)
  Eigen::Vector3d next_gate_estimate = Eigen::Vector3d::Zero();  ///< pipeline's prediction at t
  Eigen::Vector3d next_gate_true = Eigen::Vector3d::Zero();
};

/// A plan the pipeline put in force, sampled (for the viewer).
struct PlanRecord {
  double t = 0.0;                       ///< s, when it took over
  std::vector<Eigen::Vector3d> points;  ///< world, from t to its end
};

/// A gate detection that reached the tracks.
struct DetectionRecord {
  double t = 0.0;  ///< s, capture
  Eigen::Vector3d center_world = Eigen::Vector3d::Zero();
  double radius = 0.0;  ///< m
};

struct RunSummary {
  bool completed = false;
  std::string failure;  ///< empty when completed
  /// The pipeline stopped racing on its own (failure says why) and the drone came to rest
  /// without a collision.
  bool safe_stop = false;
  FaultProfile faults;    ///< what the run suffered (SimOptions::fault_mix)
  double lap_time = 0.0;  ///< s (time of the finish, or of the last gate without a finish)
  int gates_passed = 0;   ///< sequence gates crossed inside their opening, in order
  int gates_total = 0;
  std::vector<GateCrossing> crossings;
  std::vector<sim::Collision> collisions;
  /// m: lower bound of the distance from the drone centre to the nearest obstacle surface,
  /// (sqrt(E) - 1) a_min with E the true ellipsoid value; +inf without obstacles.
  double min_obstacle_clearance = 0.0;
  double max_speed = 0.0;  ///< m/s
  core::TimingStats replan_ms, detect_ms, render_ms, mpc_ms;
  int frames = 0, frames_dropped = 0;
  int replans = 0, replans_rejected = 0;
  int replans_kept_previous = 0;  ///< accepted but slower or a detour: not flown
  int replans_rescued = 0;        ///< rejected, but their rescue flew (replans_rejected excludes)
  int track_resets = 0;           ///< gate tracks restarted after losing lock
  std::vector<std::string> reject_reasons;
  int topologies_tried = 0;  ///< candidates over all replans
  double global_plan_ms = 0.0;
  double global_lap = 0.0;  ///< s, total time of the global reference
  bool global_usable = false;
  /// The odometry's error at the end of the run (odometry frame minus truth, without noise).
  Eigen::Vector3d odometry_drift = Eigen::Vector3d::Zero();  ///< m
  double odometry_yaw_drift = 0.0;                           ///< rad
  double distance_flown = 0.0;                               ///< m
  double sim_time = 0.0;                                     ///< s simulated
  double wall_s = 0.0;                                       ///< s wall clock of run()
  std::vector<LogRow> log;
  core::PiecewisePolynomial global_reference;
  std::vector<Eigen::Vector3d> prior_gate_centers;  ///< per track.gates
  /// Per gate of the map: the pipeline's prediction at the last integrated frame's time.
  std::vector<Eigen::Vector3d> final_gate_estimates;
  double final_estimate_time = 0.0;  ///< s, that frame's capture time
  /// Per moving gate and obstacle of the truth and per ScoringOptions::prediction_horizons:
  /// errors of the pipeline's predictions made right after a detection of it, against the
  /// truth seen from the odometry frame that far ahead.
  std::vector<PredictionErrors> prediction_errors;
  std::vector<PlanRecord> plans;            ///< every plan put in force
  std::vector<DetectionRecord> detections;  ///< filtered gate detections
};

/// The prior map of seed `seed`: gates shifted within their prior_uncertainty. With
/// prior_motion false (learnt motion), moving gates and obstacles keep only their centre and a
/// published MotionBound (max speed and excursion, sampled from the truth), not the pattern.
core::Track priorMap(const core::Track& truth, std::uint32_t seed, bool prior_motion);

class ClosedLoop {
 public:
  /// Throws std::invalid_argument when options or parameters are invalid.
  ClosedLoop(core::Track track, core::QuadrotorParams quadrotor, core::PinholeCamera camera,
             ClosedLoopOptions options = {});
  /// Called for every rendered depth frame (after dropped-frame faults) with the image, the
  /// true body pose at capture and what perception made of it: how `racer record` writes
  /// datasets.
  using FrameObserver = std::function<void(const sim::DepthImage& image, double t,
                                           const Eigen::Isometry3d& world_T_body,
                                           const runtime::MeasurementBatch& batch)>;
  void setFrameObserver(FrameObserver observer) { frame_observer_ = std::move(observer); }

  /// One lap; `progress` (may be empty) gets human-readable lines; verbose: one per plan.
  RunSummary run(const std::function<void(const std::string&)>& progress = {},
                 bool verbose = false) const;

  const core::Track& track() const { return track_; }
  const ClosedLoopOptions& options() const { return options_; }

 private:
  core::Track track_;
  core::QuadrotorParams quadrotor_;
  core::PinholeCamera camera_;
  ClosedLoopOptions options_;
  FrameObserver frame_observer_;
};

}  // namespace racer::harness
