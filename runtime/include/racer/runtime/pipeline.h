#pragma once
// The runtime pipeline that every mode runs (simulation, replay, live, flight): a stamped depth
// frame and an odometry estimate in; detections -> world measurements -> gate and obstacle
// tracks -> replanning -> the plan arbiter -> the plan the controller tracks, out.
//
//   perceive(frame, world_T_body)   frame thread: detector + filter (PerceptionStage)
//   integrate(batch)                the tracks (estimation::GateTracks); may trigger a replan
//   update(t, estimate)             gate progress on the estimates, collects solved replans
//                                   (arbiter), submits the next replan to the PlanExecutor
//   plan()                          the plan in force (null before the first)
//
// Where the replanner runs, and when its result arrives, is the executor's business
// (plan_executor.h): on the simulated clock after a modelled latency, or on its own thread.
// The pipeline itself never reads a clock.

#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "racer/core/quadrotor.h"
#include "racer/core/quadrotor_state.h"
#include "racer/core/status.h"
#include "racer/core/track.h"
#include "racer/estimation/gate_tracks.h"
#include "racer/planning/racing_optimizer.h"
#include "racer/planning/replanner.h"
#include "racer/runtime/gate_progress.h"
#include "racer/runtime/perception_stage.h"
#include "racer/runtime/plan_arbiter.h"
#include "racer/runtime/plan_executor.h"

namespace racer::runtime {

struct PipelineOptions {
  PerceptionOptions perception;
  estimation::GateTracksOptions tracking;
  /// Local replans and the global reference: from the planner configuration only.
  planning::ReplannerOptions replanner;
  planning::RacingOptions global;
  bool global_reference = true;  ///< plan a reference over all gates before the start
  /// false: plan on the map as given, no tracks (the known-gates ablation: the map is the truth).
  bool track_map = true;
  PlanArbiterOptions arbiter;
  double replan_rate = 10.0;  ///< Hz, minimum replanning rate
  /// m: replan at once when a planned gate's prediction at its planned time moved this much.
  double replan_gate_shift = 0.2;
  /// s: a replan starts from the state this far after its request (the expected solve time,
  /// so that the new plan continues the one in flight where it takes over).
  double plan_ahead = 0.005;
  /// m: farther than this from the plan in flight, a replan starts from the estimate.
  double replan_from_state_distance = 0.5;
  /// A crossing of the next gate's plane counts within this many gate extents of its centre.
  double crossing_zone = 3.0;
  /// m: an estimate this far from the previous one carried on at its velocity is a jump (an
  /// estimator reset or relocalisation): the map and the plan no longer hold in the odometry
  /// frame, so the pipeline stops safely (brakes to a hover) and says why. 0 disables.
  double odometry_jump_bound = 1.0;
  /// m/s^2: deceleration of that stop (well inside a racing quadrotor's authority).
  double safe_stop_deceleration = 6.0;
  /// Learnt motion: a moving gate whose motion is not yet identified (no turning point seen,
  /// estimation::GateMotionStatus) is not planned to be crossed before the start of its
  /// current observation run + its travel time + identification_reaction: a back-and-forth
  /// gate can reverse at any moment until then, and the plan needs time to follow it. Before
  /// the gate is detected, and while it is out of view (no detection for longer than
  /// GateTracksOptions::observation_gap), the run starts now: a stale constant-velocity track
  /// runs away from a gate that reversed unseen.
  bool wait_for_identification = true;
  double identification_reaction = 0.5;  ///< s, >= 0
  /// m/s: only gates whose published max_speed is at least this wait. Slower gates move less
  /// after a late turning point than the replans can follow (on the default track the wait at
  /// the 0.9 m/s circle gate G7 cost lap time and put the drone into obstacle O2).
  double identification_min_speed = 1.5;
  /// The wait is skipped when it would delay the plan in flight's crossing by more than this
  /// fraction of the time left to it (> 0), except for a gate already lost from view (its
  /// stale track is no place to cross). +inf (default): never skipped. Braking that hard can
  /// pitch the camera off the gate, but since a gate out of view is waited for again, skipping
  /// costs more: 0.5 gave 196 / 200 on the default track's seeds 1000..1199 (one O2 collision)
  /// and 12 / 20 on moving_gate.yaml (4 collisions with the gate), +inf 197 / 200 and 14 / 20.
  double max_wait_ratio = std::numeric_limits<double>::infinity();
  /// With gate_constraint opening (replanner.racing): each gate's crossing point also keeps
  /// opening_sigmas x the std of the gate's predicted position (GateTracks::gatePositionStd at
  /// the plan in flight's crossing, else now) from the frame, so an uncertain gate is aimed
  /// at its centre and a well-tracked one anywhere in its opening (GateOpening::extra_margin).
  /// >= 0.
  double opening_sigmas = 3.0;
  int threads = 2;  ///< replanner candidates
  bool isValid(std::string* why) const;
};

struct PipelineStats {
  int frames = 0;  ///< batches integrated
  int replans = 0, replans_rejected = 0, replans_kept_previous = 0;
  int replans_rescued = 0;  ///< rejected, but their rescue flew (Verdict::kRescue)
  int topologies_tried = 0;
  std::vector<double> replan_ms, detect_ms;
  std::vector<std::string> reject_reasons;  ///< "t=..: reason", at most kMaxReasons
  static constexpr std::size_t kMaxReasons = 200;
  double global_plan_ms = 0.0;
  bool global_usable = false;
  double global_lap = 0.0;
  core::PiecewisePolynomial global_reference;
  std::vector<GateCrossingEvent> crossings;  ///< estimated passages (the pipeline's own)
};

/// A plan from (p0, v0) at t0 that decelerates at `deceleration` along -v0 to rest, then holds
/// that point (degree-5 pieces like the planner's).
std::shared_ptr<const core::PiecewisePolynomial> brakeToHover(const Eigen::Vector3d& p0,
                                                              const Eigen::Vector3d& v0, double t0,
                                                              double deceleration);

/// The plan in flight, moved by `shift` (m), flown from t0 with its clock slowed down linearly
/// to a stop over `brake_time` s: the drone stays on the planned path (through the gates it
/// would have crossed) and comes to rest at plan(t0 + brake_time / 2) + shift, then holds there.
/// Exact: each piece is the plan's polynomial composed with the quadratic time warp
/// u(s) = t0 + s - s^2 / (2 brake_time).
std::shared_ptr<const core::PiecewisePolynomial> brakeAlongPlan(
    const core::PiecewisePolynomial& plan, const Eigen::Vector3d& shift, double t0,
    double brake_time);

/// The earliest crossing (absolute s) the identification wait gives a gate at t, or -inf for
/// none (PipelineOptions::wait_for_identification and the options after it). observation_gap:
/// GateTracksOptions'. planned: the plan in flight's crossing time of the gate (NaN: none);
/// the wait is skipped when it would delay that crossing by more than max_wait_ratio of the
/// time left to it, unless the gate has been lost from view.
double identificationBound(const estimation::GateMotionStatus& status, double t,
                           double observation_gap, double planned, const PipelineOptions& options);

class Pipeline {
 public:
  /// prior_map: the map the drone is given (positions with uncertainty, shapes, sizes).
  /// Throws std::invalid_argument on invalid options, parameters, camera or map.
  /// make_executor builds the executor with the replanner settings the pipeline derived.
  Pipeline(core::Track prior_map, core::QuadrotorParams quadrotor, core::PinholeCamera camera,
           PipelineOptions options, const ExecutorFactory& make_executor);
  ~Pipeline();

  /// Global reference over every gate of the map from `start` at t0; the replanner's warm
  /// starts come from it. Without it, warm starts come from the replanner's own last plan.
  void planGlobal(const planning::BoundaryState& start, double t0);

  MeasurementBatch perceive(const core::DepthImageView& frame,
                            const Eigen::Isometry3d& world_T_body);
  /// Returns, per filtered gate measurement of the batch, the gate it went to (or -1).
  std::vector<int> integrate(const MeasurementBatch& batch);
  /// Returns true when the plan in force changed.
  bool update(double t, const core::QuadrotorState& estimate);

  std::shared_ptr<const core::PiecewisePolynomial> plan() const { return active_; }
  /// Why the pipeline stopped racing (empty while it races). Once set, the plan in force is
  /// the stop and no more replans are made.
  const std::string& safeStop() const { return safe_stop_; }
  int nextGate() const { return progress_.next(); }
  bool done() const;  ///< past the last gate, and no finish to fly to
  core::TimeFunctionPtr gatePrediction(int gate) const;
  /// What the planner plans against at t.
  core::Track estimatedTrack(double t) const;
  const estimation::GateTracks* tracks() const { return tracks_.get(); }
  const PipelineStats& stats() const { return stats_; }
  const PlanArbiter& arbiter() const { return arbiter_; }
  const PipelineOptions& options() const { return options_; }
  /// Progress lines (accepted plans only with verbose).
  void setLog(std::function<void(const std::string&)> log, bool verbose) {
    log_ = std::move(log), verbose_ = verbose;
  }

 private:
  bool collect(double t);
  bool checkOdometryJump(double t, const core::QuadrotorState& estimate);
  void submitReplan(double t, const core::QuadrotorState& estimate, bool triggered);
  /// GateTarget::earliest_crossing of the problem's unidentified moving gates (see
  /// PipelineOptions::wait_for_identification).
  void setEarliestCrossings(double t, planning::RacingProblem* problem) const;
  void setOpeningMargins(double t, planning::RacingProblem* problem) const;
  planning::BoundaryState planState(double tau) const;
  void say(const std::string& line) const {
    if (log_) log_(line);
  }

  core::Track prior_;
  core::QuadrotorParams quadrotor_;
  PipelineOptions options_;
  std::unique_ptr<PerceptionStage> perception_;
  std::unique_ptr<estimation::GateTracks> tracks_;
  std::unique_ptr<PlanExecutor> executor_;
  PlanArbiter arbiter_;
  GateProgress progress_;
  std::shared_ptr<const core::PiecewisePolynomial> active_;
  PipelineStats stats_;
  double next_replan_ = 0.0;
  bool replan_triggered_ = true;
  std::string safe_stop_;
  bool have_last_estimate_ = false;
  double last_estimate_t_ = 0.0;
  Eigen::Vector3d last_p_ = Eigen::Vector3d::Zero(), last_v_ = Eigen::Vector3d::Zero();
  std::function<void(const std::string&)> log_;
  bool verbose_ = false;
};

}  // namespace racer::runtime
