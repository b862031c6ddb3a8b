#pragma once
// Tracks of the gates and obstacles of a prior map, as the runtime flies them: association of
// each frame's detections, one tracker per gate, track resets, and (optionally) a known motion
// pattern plus an estimated offset.
//
// Association: a gate detection goes to the gate of the same shape whose current prediction is
// nearest, among the gates whose published position (with its uncertainty and excursion) it can
// be, and each gate keeps only its nearest detection of a frame. Every gate has its own
// WorldTracker seeded from the prior map, whose chi-square gate still rejects detections far
// from its prediction. (WorldTracker's joint association by Mahalanobis distance alone let a
// converged gate's detection update the wide-prior track of the next gate 10 m away.)
//
// Track reset: a gate whose filter rejects `reset_after` consecutive detections nearest to it
// has lost lock (a wrong motion model drifted away): it restarts at the latest detection and
// the recent ones are replayed. A gate with learnt motion and published bounds restarts with
// all its accepted detections of the motion window replayed (ungated) before the rejected
// ones: its usual loss of lock is a reversal that the constant-velocity model did not expect,
// and the detections before it are what pins the periodic models' phase.
//
// Prior motion (`prior_motion`): a moving gate or obstacle is predicted by the prior map's
// motion pattern plus a constant offset estimated by a 3-state Kalman filter (random walk of
// offset_psd) on detection - pattern, chi-square gated (3 dof, 99.7 %) and reset like a track.
// Otherwise every motion is learnt from detections (MotionTracker models), with the map's
// published MotionBound (or that the gate is static) as the prior.
//
// Obstacles without a known pattern go to one WorldTracker; the planner sees their semi-axes
// grown by obstacle_sigmas x the largest std of the predicted centre obstacle_sigma_lookahead
// s ahead (at most obstacle_max_inflation): a learnt motion seen for a second is uncertain.

#include <deque>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "racer/core/track.h"
#include "racer/estimation/world_tracker.h"

namespace racer::estimation {

/// A gate detection in the world frame with the shape the detector found.
struct GateMeasurement {
  PositionMeasurement position;
  core::GateShape shape = core::GateShape::kRing;
};

struct GateTracksOptions {
  WorldTrackerOptions tracker;  ///< per-gate and obstacle trackers
  /// Consecutive rejected nearest detections after which a track restarts; 0 disables.
  int reset_after = 3;
  double reset_std = 0.5;  ///< m, prior std of a restarted track
  /// Predict moving gates and obstacles with the prior map's motion pattern plus an offset.
  bool prior_motion = false;
  /// m/s, learnt motion: prior speed std of a gate the map says is static (it appears to move
  /// only by the odometry's drift); such gates get no harmonic models. Moving gates take their
  /// motion prior from the map's MotionBound (excursion and speed).
  double static_gate_speed_std = 0.2;
  /// m/s, learnt motion: a gate whose published max_speed is at least this gets
  /// constant-velocity predictions whose velocity decays with time constant max_excursion /
  /// max_speed (MotionTrackerOptions::cv_velocity_time_constant): between its turning points
  /// such a gate is indistinguishable from constant velocity, and a straight extrapolation
  /// soon leaves its range. +inf (default): off. Measured with 1.5 (the 2 m/s gates decay):
  /// config/tracks/moving_gate.yaml seeds 1..20 17 / 20 instead of 12 / 20, but the default
  /// track's seeds 1000..1049 43 / 50 instead of 48 / 50.
  double velocity_decay_min_speed = std::numeric_limits<double>::infinity();
  /// A gate takes only detections within association_prior_scale x prior_uncertainty + its
  /// published max_excursion + association_margin of its published centre: the prior map
  /// bounds where a gate can be, and a wide track nearest to another gate's detection took it
  /// and ran off (the static G11 of the default track, 30 m away on seed 1125).
  double association_prior_scale = 2.0;
  double association_margin = 1.0;  ///< m, > 0: odometry drift of the map over a lap and more
  /// m: world z of the ground (z = 0 in the simulator and the track files) and how far below
  /// it a detected gate centre may still be (odometry drift, detection noise). A centre lower
  /// than ground_height - ground_tolerance is inside the ground: not a gate (a false detection
  /// there took the default track's G10 2.4 m underground and the drone into the ground, fault
  /// soak seed 125). ground_height -inf: off.
  double ground_height = 0.0;
  double ground_tolerance = 0.5;  ///< m, >= 0
  /// Learnt moving gates: predictions are kept within 2 max_excursion + bound_margin of the
  /// mean of the gate's detections in the motion window (estimation::BoundedPrediction): a
  /// stale constant-velocity track otherwise runs on for as long as the gate stays out of view
  /// (40 m on config/tracks/moving_gate.yaml seed 5).
  bool bound_moving_gate_predictions = true;
  double bound_margin = 0.3;  ///< m, >= 0: detection noise and odometry drift over the window
  /// Every tracked gate's prediction is also kept within its association radius (above) of
  /// its published centre: where the map says it can be.
  bool bound_to_prior_map = true;
  /// s: a gate's detections form one observation run while no two consecutive ones are further
  /// apart than this (GateMotionStatus::observed_since); at 30 Hz it spans 9 frames.
  double observation_gap = 0.3;
  double offset_psd = 0.01;         ///< m^2/s, random walk of the offset filter
  double obstacle_prior_std = 0.5;  ///< m, offset prior of patterned obstacles
  double obstacle_sigmas = 1.0;     ///< growth of learnt obstacles' semi-axes, in stds
  /// s. 1 s fixed 6 of the fault soak's O1 / O2 collisions on seeds 1..88 (5 more runs
  /// completed) but lost default-track seeds 1020 (O2) and 1068 (G4 missed) of 1000..1068.
  double obstacle_sigma_lookahead = 0.5;
  double obstacle_max_inflation = 1.0;  ///< m
  bool isValid(std::string* why) const;
};

/// How well a gate's learnt motion is known (GateTracks::gateMotionStatus).
struct GateMotionStatus {
  /// Learnt motion of a gate the map publishes motion bounds for (false with prior_motion, or
  /// for a gate the map says is static).
  bool moving = false;
  /// A periodic fit consistent with its window (chi-square per dof at most the tracker's
  /// max_consistent_chi_square) holds a turning point of the motion: the phase is pinned. Before
  /// that a back-and-forth gate is indistinguishable from constant velocity.
  bool identified = false;
  /// Absolute s of the first detection associated with the gate; NaN before any.
  double first_detection = std::numeric_limits<double>::quiet_NaN();
  /// Absolute s of the latest detection associated with the gate; NaN before any.
  double last_detection = std::numeric_limits<double>::quiet_NaN();
  /// Absolute s of the first detection of the current observation run (no gap longer than
  /// GateTracksOptions::observation_gap since); NaN before any. A gate that went out of view
  /// and came back starts a new run.
  double observed_since = std::numeric_limits<double>::quiet_NaN();
  /// s: 2 max_excursion / max_speed, the longest a motion inside the published bounds goes
  /// between turning points (a back-and-forth at full speed).
  double travel_time = 0.0;
  double max_speed = 0.0;  ///< m/s, published (0 when not moving)
};

class GateTracks {
 public:
  /// Throws std::invalid_argument on invalid options or a prior map without gates.
  GateTracks(const core::Track& prior_map, const GateTracksOptions& options);
  ~GateTracks();
  GateTracks(const GateTracks&) = delete;
  GateTracks& operator=(const GateTracks&) = delete;

  /// One frame's gate detections (all taken at the same time). Returns, per detection, the
  /// index of the gate it was associated with (nearest same-shape gate, one per gate), or -1.
  /// A detection associated but rejected by that gate's filter still returns the gate.
  std::vector<int> updateGates(const std::vector<GateMeasurement>& detections);
  /// One frame's obstacle detections.
  void updateObstacles(const std::vector<ObstacleMeasurement>& detections);

  int numGates() const { return static_cast<int>(gates_.size()); }
  /// Prediction of gate i (prior map order); valid until the next update.
  core::TimeFunctionPtr gatePrediction(int gate) const;
  /// Identification state of gate i's motion (prior map order).
  GateMotionStatus gateMotionStatus(int gate) const;
  /// m: the largest std of gate i's predicted position at t (square root of the largest
  /// eigenvalue of its covariance); the map's prior_uncertainty before any detection.
  double gatePositionStd(int gate, double t) const;
  /// The prior map with predicted gate motions and tracked obstacles (grown as above) at t.
  core::Track predictedTrack(double t) const;
  const core::Track& priorMap() const { return prior_; }
  int resets() const { return resets_; }
  const GateTracksOptions& options() const { return options_; }

 private:
  struct Offset {
    bool enabled = false;
    Eigen::Vector3d value = Eigen::Vector3d::Zero();
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
    double time = 0.0;
  };
  std::unique_ptr<WorldTracker> makeTracker(const core::Gate& gate, double t0) const;
  // Learnt motion of a gate with published (non-zero) motion bounds.
  bool learntMovingGate(int gate) const;
  // m: how far from its published centre a detection of the gate can be (see the options).
  double associationRadius(std::size_t gate) const;
  // m, learnt moving gate: 2 max_excursion + bound_margin, the farthest two of its detections
  // can be apart (noise and drift included).
  double motionReach(std::size_t gate) const;
  void updateOffset(const core::TimeFunctionPtr& pattern, const PositionMeasurement& m,
                    Offset* offset, int* rejected);

  core::Track prior_;
  GateTracksOptions options_;
  int resets_ = 0;
  std::vector<std::unique_ptr<WorldTracker>> gates_;
  std::vector<Offset> offset_;
  std::vector<int> rejected_;
  std::vector<std::deque<PositionMeasurement>> recent_;
  std::vector<double> first_detection_;  // per gate, NaN before any
  std::vector<double> last_detection_;   // per gate, NaN before any
  std::vector<double> observed_since_;   // per gate: start of the current observation run
  // Per learnt moving gate: accepted detections within the motion window, oldest first.
  std::vector<std::deque<PositionMeasurement>> history_;
  // Per gate: mean position of history_ (the BoundedPrediction anchor), refreshed once per
  // updateGates instead of on every gatePrediction (association calls it per detection).
  std::vector<Eigen::Vector3d> history_mean_;
  std::vector<Offset> obstacle_offset_;  // per prior obstacle (enabled: pattern known)
  std::vector<int> obstacle_rejected_;
  std::unique_ptr<WorldTracker> obstacles_;
};

}  // namespace racer::estimation
