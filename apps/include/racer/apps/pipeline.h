#pragma once
// Closed-loop racing on simulated time (DESIGN.md data flow, paper §V-B): one process that
// renders depth frames of the simulated world at the true drone pose, detects gates and
// obstacles, tracks them against the prior map (WorldTracker), replans through the next N gates
// (planning::Replanner, warm-started from a global reference over the prior map), tracks the
// last accepted plan with the MPC and integrates the quadrotor simulator at 1 kHz.
//
// Every clock here is simulated: detection and planning latencies are applied on the simulated
// clock (fixed by default, or the measured compute time with measured_latency). All randomness
// (prior map, depth noise, dropped frames, wind) is seeded from Options::seed, so a run is a
// pure function of its inputs unless measured_latency is set.

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "racer/control/mpc.h"
#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/track.h"
#include "racer/estimation/measurement_model.h"
#include "racer/estimation/world_tracker.h"
#include "racer/perception/gate_detector.h"
#include "racer/planning/racing_optimizer.h"
#include "racer/planning/replanner.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/quadrotor_sim.h"

namespace racer::apps {

struct ClosedLoopOptions {
  std::uint32_t seed = 1;  ///< prior map, depth noise, dropped frames and wind
  // --- rates (simulated time)
  double camera_rate = 30.0;  ///< Hz, depth frames
  double mpc_rate = 100.0;    ///< Hz, MPC solves (command held in between)
  double replan_rate = 10.0;  ///< Hz, minimum replanning rate
  /// m: replan at once when the prediction of a planned gate at its planned crossing time moved
  /// by more than this since the plan was made.
  double replan_gate_shift = 0.2;
  /// s: no replan when the plan reaches the next gate sooner than this (the last segment would
  /// be too short to move; the plan in flight already meets the gate).
  double freeze_before_gate = 0.15;
  // --- latencies on the simulated clock
  double detection_latency = 0.030;      ///< s, frame capture -> detections available
  double planning_latency = 0.005;       ///< s, replan start -> trajectory available
  double extra_detection_latency = 0.0;  ///< s, fault: added to every detection
  /// Use the measured wall-clock compute time of detection / planning instead of the fixed
  /// latencies (breaks determinism).
  bool measured_latency = false;
  // --- faults
  double drop_frames = 0.0;  ///< fraction in [0, 1) of depth frames lost (seeded)
  // --- perception off
  /// Planner uses the true gate and obstacle motions (no rendering, detection or tracking);
  /// the global reference is computed on the true map as well.
  bool known_gates = false;
  // --- stop conditions and bookkeeping
  double timeout = 60.0;  ///< s of simulated time
  /// A crossing of a gate's plane counts as an attempt at that gate only within this many gate
  /// radii of its centre (farther crossings of the infinite plane are ignored).
  double crossing_zone = 3.0;
  double finish_radius = 1.0;  ///< m: the lap ends within this distance of the finish
  /// m: when the drone is farther than this from the plan in flight, a replan starts from the
  /// measured state instead of the plan's state.
  double replan_from_state_distance = 0.5;
  double log_rate = 100.0;  ///< Hz, rows of Summary::log (0: no log)
  int threads = 2;          ///< renderer rows and replanner candidates
  bool verbose = false;     ///< progress line per accepted plan
  /// m: gate detections whose ring radius differs from the map's by more than this are
  /// discarded (they are clutter or partial fits).
  double gate_radius_tolerance = 0.3;
  /// m: gate detections of one frame closer than this to an earlier one are dropped.
  double duplicate_distance = 0.5;
  /// A gate track that rejects this many consecutive detections associated with it (nearest
  /// prediction) is restarted at the latest one and the recent ones are replayed; 0 disables.
  int track_reset_after = 3;
  /// Moving gates: predict with the prior map's motion pattern plus an estimated constant
  /// offset (a 3-state Kalman filter on detection - prior motion) instead of the WorldTracker's
  /// motion models. sim::World::priorMap shifts a gate's motion with its centre, so the
  /// pattern (type, amplitude, period, phase) is prior knowledge and only the position is
  /// uncertain. false: WorldTracker for every gate (motion learnt from detections only).
  bool prior_motion = true;
  double track_reset_std = 0.5;  ///< m, prior std of a restarted gate track
  /// s: a periodic (untriggered) replan is not flown when it reaches the farthest gate it
  /// shares with the plan in flight later than that plan by more than this; 0 disables.
  double keep_better_plan = 0.05;
  /// A new plan is not flown (the one in flight is kept) when it reaches the next gate later
  /// than max(ratio x, 1 s +) the straight-line time at max(current speed, detour_min_speed);
  /// 0 disables.
  double max_detour_ratio = 2.0;
  double detour_min_speed = 2.0;  ///< m/s
  /// The two rules above keep the plan in flight only while it stays this far (m) outside
  /// every obstacle's current prediction until it ends ...
  double keep_clearance = 0.15;
  /// ... and passes within this distance (m) of the next gate's current prediction at its
  /// planned crossing time. Otherwise any usable new plan is flown.
  double keep_gate_error = 0.25;
  /// When a plan is not flown (slower or detour), recreate the Replanner so that its next warm
  /// start comes from the global reference instead of that plan, and retry once. Off by
  /// default: on the default track it lowered the completion rate (apps/RESULTS.md).
  bool forget_unflown_plans = false;

  /// s: the MPC's heading reference looks this far ahead along the plan (forward camera).
  double heading_lookahead = 0.4;
  /// m/s: speed penalty bound of the local and global plans (RacingOptions::speed_max) so that
  /// a gate first seen at the camera's range (<= 10 m) leaves time to correct a prior error of
  /// up to 2 m; 0 keeps the planner settings' value.
  double speed_limit = 9.0;
  /// m: obstacle margin of the local plans (RacingOptions::obstacle_margin: drone radius plus
  /// the error of the learnt obstacle motion); <= 0 keeps the planner settings' value.
  double obstacle_margin = 0.0;
  /// Obstacle semi-axes seen by the planner grow by this many standard deviations of the
  /// tracker's predicted centre obstacle_sigma_lookahead s ahead, at most
  /// obstacle_max_inflation m (0 sigmas: the tracked extent only).
  double obstacle_sigmas = 1.0;
  double obstacle_sigma_lookahead = 0.5;  ///< s
  double obstacle_max_inflation = 1.0;    ///< m
  /// m: local and global plans are penalised below this height and rejected by validation
  /// more than RacingOptions::floor_tolerance below it (RacingOptions::floor_height); without
  /// it, replans dived below 0.15 m after low gates. 0 keeps the planner settings' value.
  double ground_clearance = 0.5;
  /// Local plans end at rest at their last gate (a terminal constraint that keeps every plan
  /// stoppable inside the horizon; the receding horizon never lets the drone actually stop).
  /// false: free end velocity/acceleration (replanner.racing.free_tail), which with N = 2 can
  /// arrive at the horizon's end too fast to turn for the gates behind it.
  bool stop_at_horizon = false;

  // --- module options (defaults: the modules' own, with the paper's N = 2, M = 4)
  planning::ReplannerOptions replanner;
  planning::RacingOptions global;  ///< global reference over all gates (before takeoff)
  control::MpcOptions mpc;
  sim::QuadrotorSimOptions sim;
  sim::RenderOptions render;
  perception::GateDetectorOptions detector;
  estimation::WorldTrackerOptions tracker;
  estimation::DetectionNoise detection_noise;

  ClosedLoopOptions();
  bool isValid(std::string* why) const;
};

/// count, median, p95 and max of a list of timings (ms).
struct TimingStats {
  int count = 0;
  double median = 0.0, p95 = 0.0, max = 0.0;
  static TimingStats of(std::vector<double> values);
};

struct GateCrossing {
  int sequence_index = 0;
  std::string gate_id;
  double t = 0.0;       ///< s, plane crossing time
  double error = 0.0;   ///< m, distance to the true gate centre at the crossing
  bool inside = false;  ///< through the opening (ring: error < opening radius)
};

/// One row of the flight log.
struct LogRow {
  double t = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  Eigen::Vector3d p_ref = Eigen::Vector3d::Zero();
  double thrust_cmd = 0.0;
  Eigen::Vector3d rate_cmd = Eigen::Vector3d::Zero();
  int next_gate = 0;  ///< sequence index of the next gate
  Eigen::Vector3d next_gate_estimate = Eigen::Vector3d::Zero();  ///< tracker prediction at t
  Eigen::Vector3d next_gate_true = Eigen::Vector3d::Zero();
};

struct ClosedLoopSummary {
  bool completed = false;
  std::string failure;    ///< empty when completed
  double lap_time = 0.0;  ///< s (time of the finish, or of the last gate without a finish)
  int gates_passed = 0;   ///< sequence gates crossed inside their opening, in order
  int gates_total = 0;
  std::vector<GateCrossing> crossings;
  std::vector<sim::Collision> collisions;
  /// m: lower bound of the distance from the drone centre to the nearest obstacle surface
  /// over the flight, (sqrt(E) - 1) a_min with E the true ellipsoid value; +inf without any.
  double min_obstacle_clearance = 0.0;
  double max_speed = 0.0;  ///< m/s
  TimingStats replan_ms, detect_ms, render_ms, mpc_ms;
  int frames = 0, frames_dropped = 0;
  int replans = 0, replans_rejected = 0;
  int replans_kept_previous = 0;
  int track_resets = 0;  ///< gate tracks restarted after losing lock  ///< accepted but slower than
                         ///< the plan in flight (not flown)
  std::vector<std::string> reject_reasons;  ///< "t=..: reason" of rejected replans
  int topologies_tried = 0;                 ///< candidates over all replans
  double global_plan_ms = 0.0;
  double global_lap = 0.0;  ///< s, total time of the global reference
  bool global_usable = false;
  double sim_time = 0.0;  ///< s simulated
  double wall_s = 0.0;    ///< s wall clock of run()
  std::vector<LogRow> log;
  core::PiecewisePolynomial global_reference;
  std::vector<Eigen::Vector3d> prior_gate_centers;  ///< per track.gates
};

class ClosedLoop {
 public:
  /// Throws std::invalid_argument when options or parameters are invalid.
  ClosedLoop(core::Track track, core::QuadrotorParams quadrotor, core::PinholeCamera camera,
             ClosedLoopOptions options = {});
  /// Called for every rendered depth frame (after dropped-frame faults) with its capture time,
  /// the image and the true body pose at capture: how `racer record` writes datasets.
  using FrameObserver = std::function<void(double t, const sim::DepthImage& image,
                                           const Eigen::Isometry3d& world_T_body)>;
  void setFrameObserver(FrameObserver observer) { frame_observer_ = std::move(observer); }

  /// One lap; `progress` (may be empty) gets human-readable lines.
  ClosedLoopSummary run(const std::function<void(const std::string&)>& progress = {}) const;

  const core::Track& track() const { return track_; }
  const ClosedLoopOptions& options() const { return options_; }

 private:
  core::Track track_;
  core::QuadrotorParams quadrotor_;
  core::PinholeCamera camera_;
  ClosedLoopOptions options_;
  FrameObserver frame_observer_;
};

/// CSV flight log (header row; t, px..qz, then reference, commands, gate estimates).
void writeLogCsv(const ClosedLoopSummary& summary, const std::string& file);
/// Top view (gates, obstacles, flown path coloured by speed, planned reference) above a speed
/// plot, as PNG. Returns false when the image could not be written.
bool writePlot(const ClosedLoopSummary& summary, const core::Track& track, const std::string& file);

}  // namespace racer::apps
