#pragma once
// Prior-map fusion: one MotionTracker per gate and per obstacle of the prior map, detections
// associated by gated global nearest neighbour (chi-square gate on the squared Mahalanobis
// distance, Bar-Shalom et al. 2001 §2.5 / Blackman 1986). Predictions are core::TimeFunctions.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "racer/core/track.h"
#include "racer/estimation/motion_tracker.h"

namespace racer::estimation {

/// A detected obstacle: centre (with covariance) and ellipsoid semi-axes in the world frame.
struct ObstacleMeasurement {
  PositionMeasurement center;
  Eigen::Vector3d semi_axes = Eigen::Vector3d::Constant(0.5);  ///< m, > 0
  /// Not a whole view: the segment reached the image border, or is far smaller than any
  /// obstacle of the map (hidden in part behind something nearer); centre and extent are those
  /// of the part in view.
  bool truncated = false;
};

/// Quantile of the chi-square distribution with 3 degrees of freedom, for p in (0, 1).
/// CDF(x) = erf(sqrt(x/2)) - sqrt(2x/pi) exp(-x/2) (closed form for odd dof), inverted by
/// bisection. chiSquare3Quantile(0.99) = 11.345, (0.997) = 14.16.
double chiSquare3Quantile(double p);

/// Gated global nearest neighbour by greedy ascending cost: cost(i, j) is the squared
/// Mahalanobis distance of detection i to track j; pairs with cost > gate are never made; each
/// detection and each track is used at most once. Returns, per detection, the track index or -1.
std::vector<int> associateNearestNeighbour(const Eigen::MatrixXd& cost, double gate);

struct WorldTrackerOptions {
  MotionTrackerOptions gate_motion;  ///< motion models of gate centres
  /// Motion models of obstacle centres (require_turning_point is replaced by
  /// obstacle_fits_need_turning_point below).
  MotionTrackerOptions obstacle_motion;
  /// MotionTrackerOptions::require_turning_point of the obstacle tracks. Obstacles of the map
  /// are published at their motion centre (the prior map does not move them), so their
  /// periodic fits need no observed turning point: default track seed 1089, the back-and-forth
  /// fit of O1's one look predicted its turn 1 s ahead to 0.06 m, the harmonic filter selected
  /// instead 1.3 m off.
  bool obstacle_fits_need_turning_point = false;
  /// Probability mass inside the association gate (chi-square, 3 dof); 0.997 -> d^2 <= 14.16.
  double gate_probability = 0.997;
  /// m: floor of the prior position std (a prior_uncertainty of 0 is never taken literally).
  double min_prior_std = 0.05;
  /// m: a prior-map obstacle is only associated with detections this close to its prior
  /// centre (its range of motion plus the prior error).
  double obstacle_max_offset = 4.0;
  /// m: a prior-map obstacle whose track predicts it farther from its prior centre than its
  /// range (the published max_excursion, else obstacle_max_offset) plus this margin has lost
  /// lock: a constant-velocity model ran on while the obstacle was out of view, and detections
  /// of it were then too far from the prediction to be associated (default track seed 1147:
  /// O1 predicted 12 m from where it was seen for 4 s). At the next frame with obstacle
  /// detections it restarts from the prior, as at t0. >= 0; +inf disables.
  double obstacle_reset_margin = 1.0;
  /// Frames: a prior-map obstacle whose track takes no detection while a whole (not truncated)
  /// detection no track takes lies within its range (as above, without the margin) and nearer its
  /// prior centre than any other prior obstacle's, this many frames in a row, has lost lock as well
  /// (its prediction ran on past a reversal and the detections fell outside the association gate:
  /// default track seed 1062, O1 predicted 1.2 m off while seen for 0.15 s), and restarts at
  /// that detection. >= 1; 0 disables.
  /// A frame whose only free detections near the obstacle are partial views (truncated) neither
  /// counts nor breaks the run: cut views of O1 between whole ones kept resetting the count
  /// while its prediction ran 1.6 m off (fault soak seed 26).
  int obstacle_relock_frames = 3;
  /// m: the prediction of a prior-map obstacle with a published max_excursion stays within
  /// max_excursion + this of its published centre (BoundedPrediction): a constant-velocity
  /// track that ran on past a reversal unseen cannot leave the range the organiser published
  /// (fault soak seed 26: O1 predicted 3.7 m from its centre with a 3 m range). The margin
  /// covers the odometry's drift. The lost-lock restart above still tests the unbounded
  /// prediction. >= 0; +inf disables.
  double obstacle_bound_margin = 0.5;
  /// A prior-map obstacle's smoothed semi-axes stay at least this share of its published ones
  /// ([0, 1]; 0: off). Detections see the front surface only and lose the grazing rim, and as
  /// the drone closes in the image cuts the obstacle without every such view being marked
  /// truncated: default track seeds 1116 and 1159 hit O1 (0.4 x 0.4 x 0.8 m) tracked to 0.06 m
  /// but with semi-axes of 0.22-0.33 m for its 0.8 m, passing over what the planner took for its
  /// top.
  double obstacle_min_extent_share = 1.0;
  /// s: time constant of the exponential smoothing of obstacle semi-axes.
  double extent_time_constant = 0.5;
  /// Start a new obstacle track for an obstacle detection outside every obstacle's gate
  /// (obstacles missing from the prior map). Spawned tracks are tentative until confirmed.
  bool spawn_obstacles = false;
  int confirm_updates = 3;     ///< associated detections after the first that confirm a track
  double drop_after = 2.0;     ///< s without detections after which spawned tracks are dropped
  double spawn_min_std = 0.1;  ///< m, floor of a spawned track's initial position std
  /// Published motion bounds per prior-map gate / obstacle (same order as the map); empty:
  /// gate_motion.bounds / obstacle_motion.bounds for all. A non-empty list must have one entry
  /// per gate / obstacle.
  std::vector<MotionBounds> gate_bounds;
  std::vector<MotionBounds> obstacle_bounds;

  bool isValid(std::string* why) const;
};

/// Tracks the gates and obstacles of a prior map. Indices follow prior_map.gates and
/// prior_map.obstacles. Not thread-safe; the predictions it returns are.
class WorldTracker {
 public:
  /// Throws std::invalid_argument when options are invalid. t0: time of the prior (s).
  WorldTracker(const core::Track& prior_map, const WorldTrackerOptions& options, double t0 = 0.0);

  /// Associates one frame of gate detections and updates the matched trackers. Returns, per
  /// detection, the gate index (into prior_map.gates) or -1 (outside every gate: clutter).
  std::vector<int> updateGates(const std::vector<PositionMeasurement>& detections);
  /// Updates gate i's tracker with a detection already associated by the caller, without the
  /// association gate (replaying a gate's history into a restarted track).
  void updateGateUngated(int i, const PositionMeasurement& detection);
  /// Same for obstacle detections: index of the obstacle track or -1. Tracks 0..P-1 are the
  /// prior map's obstacles (never dropped); with spawn_obstacles, unassociated detections start
  /// tracks P.. (returned as their index), and spawned tracks not detected for drop_after are
  /// dropped at the start of a call, which renumbers the later spawned tracks (use obstacleId).
  std::vector<int> updateObstacles(const std::vector<ObstacleMeasurement>& detections);

  int numGates() const { return static_cast<int>(gate_trackers_.size()); }
  /// Obstacle tracks: prior ones first, then spawned ones (confirmed or tentative).
  int numObstacles() const { return static_cast<int>(obstacles_.size()); }
  const MotionTracker& gateTracker(int i) const { return gate_trackers_[i]; }
  const MotionTracker& obstacleTracker(int i) const { return obstacles_[i].tracker; }
  core::TimeFunctionPtr gatePrediction(int i) const { return gate_trackers_[i].prediction(); }
  core::TimeFunctionPtr obstaclePrediction(int i) const;
  /// Smoothed semi-axes of obstacle i (prior value until it is detected), m.
  const Eigen::Vector3d& obstacleSemiAxes(int i) const {
    return obstacles_[i].description.semi_axes;
  }
  /// Prior id, or "spawned_<k>" (k counts spawned tracks from 0, never reused).
  const std::string& obstacleId(int i) const { return obstacles_[i].description.id; }
  /// Prior obstacles and spawned tracks with at least confirm_updates updates.
  bool obstacleConfirmed(int i) const;
  /// The prior map with every gate's and obstacle's motion replaced by its current prediction
  /// and obstacle extents by the smoothed ones, plus confirmed spawned obstacles (appended):
  /// what the planner should plan against.
  core::Track predictedTrack() const;
  double associationGate() const { return gate_threshold_; }
  /// Prior obstacle tracks restarted so far (WorldTrackerOptions::obstacle_reset_margin and
  /// obstacle_relock_frames).
  int obstacleResets() const { return obstacle_resets_; }

 private:
  std::vector<int> associate(const std::vector<const MotionTracker*>& trackers,
                             const std::vector<const PositionMeasurement*>& detections) const;
  /// Published bounds of prior obstacle i (obstacle_bounds[i], else obstacle_motion.bounds).
  const MotionBounds& obstacleBounds(std::size_t i) const;
  /// Motion options of prior obstacle i (obstacle_motion with its published bounds).
  MotionTrackerOptions obstacleMotion(std::size_t i) const;
  /// Restarts the prior obstacle tracks predicted out of their range at t.
  void restartLostObstacles(double t);
  /// Range of prior obstacle i around its prior centre: max_excursion, else obstacle_max_offset.
  double obstacleRange(std::size_t i) const;
  /// Counts, per prior obstacle, the frames in a row with a detection only it can explain but
  /// its track did not take (obstacle_relock_frames), and restarts it at the last such one.
  /// Assigns that detection to it; returns, per detection, whether it restarted a track.
  std::vector<bool> relockObstacles(const std::vector<ObstacleMeasurement>& detections,
                                    std::vector<int>* assignment);
  /// Restarts prior obstacle i's track at detection `at`, whose covariance is widened by
  /// start_std (m) per axis.
  void restartObstacleAt(std::size_t i, const PositionMeasurement& at, double start_std);

  struct ObstacleTrack {
    MotionTracker tracker;
    core::Obstacle description;  // id, extent (smoothed), orientation; motion unused
    bool from_prior = true;
    double extent_time;     // time of the last extent update (NaN: none)
    double last_time;       // time of the last associated detection (or of the spawn)
    int missed_frames = 0;  // frames in a row with an unexplained detection in its range
  };

  core::Track prior_map_;
  WorldTrackerOptions options_;
  double gate_threshold_;
  std::vector<MotionTracker> gate_trackers_;
  std::vector<ObstacleTrack> obstacles_;
  int spawned_count_ = 0;
  int obstacle_resets_ = 0;
};

}  // namespace racer::estimation
