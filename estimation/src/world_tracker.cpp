#include "racer/estimation/world_tracker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>

namespace racer::estimation {
namespace {
bool fail(std::string* why, const char* msg) {
  if (why) *why = msg;
  return false;
}

double chiSquare3Cdf(double x) {
  if (x <= 0.0) return 0.0;
  return std::erf(std::sqrt(0.5 * x)) - std::sqrt(2.0 * x / M_PI) * std::exp(-0.5 * x);
}

/// Initial position std of a track started at a detection: its largest axis std, at least
/// floor (a detector's covariance can be overconfident).
double startStd(const PositionMeasurement& detection, double floor) {
  return std::max(std::sqrt(detection.covariance_world.diagonal().maxCoeff()), floor);
}
}  // namespace

double chiSquare3Quantile(double p) {
  if (!(p > 0.0 && p < 1.0)) throw std::invalid_argument("chiSquare3Quantile: p must be in (0,1)");
  double lo = 0.0, hi = 1.0;
  while (chiSquare3Cdf(hi) < p) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (chiSquare3Cdf(mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

std::vector<int> associateNearestNeighbour(const Eigen::MatrixXd& cost, double gate) {
  std::vector<std::tuple<double, int, int>> pairs;
  for (int i = 0; i < cost.rows(); ++i)
    for (int j = 0; j < cost.cols(); ++j)
      if (cost(i, j) <= gate) pairs.emplace_back(cost(i, j), i, j);
  std::sort(pairs.begin(), pairs.end());
  std::vector<int> assignment(cost.rows(), -1);
  std::vector<bool> track_used(cost.cols(), false);
  for (const auto& [c, i, j] : pairs) {
    if (assignment[i] >= 0 || track_used[j]) continue;
    assignment[i] = j;
    track_used[j] = true;
  }
  return assignment;
}

bool WorldTrackerOptions::isValid(std::string* why) const {
  std::string inner;
  if (!gate_motion.isValid(&inner)) {
    if (why) *why = "gate_motion." + inner;
    return false;
  }
  if (!obstacle_motion.isValid(&inner)) {
    if (why) *why = "obstacle_motion." + inner;
    return false;
  }
  if (!(gate_probability > 0.0 && gate_probability < 1.0))
    return fail(why, "gate_probability: must be in (0, 1)");
  if (!(std::isfinite(min_prior_std) && min_prior_std > 0.0))
    return fail(why, "min_prior_std: must be > 0");
  if (!(obstacle_min_extent_share >= 0.0 && obstacle_min_extent_share <= 1.0))
    return fail(why, "obstacle_min_extent_share: must be in [0, 1]");
  if (!(std::isfinite(extent_time_constant) && extent_time_constant >= 0.0))
    return fail(why, "extent_time_constant: must be >= 0");
  if (confirm_updates < 0) return fail(why, "confirm_updates: must be >= 0");
  if (!(obstacle_max_offset > 0.0)) return fail(why, "obstacle_max_offset: must be > 0");
  if (!(obstacle_reset_margin >= 0.0))
    return fail(why, "obstacle_reset_margin: must be >= 0 (+inf: off)");
  if (obstacle_relock_frames < 0) return fail(why, "obstacle_relock_frames: must be >= 0");
  if (!(obstacle_bound_margin >= 0.0))
    return fail(why, "obstacle_bound_margin: must be >= 0 (+inf: off)");
  if (!(std::isfinite(drop_after) && drop_after > 0.0)) return fail(why, "drop_after: must be > 0");
  if (!(std::isfinite(spawn_min_std) && spawn_min_std > 0.0))
    return fail(why, "spawn_min_std: must be > 0");
  for (const MotionBounds& b : gate_bounds)
    if (!b.isValid(&inner)) {
      if (why) *why = "gate_bounds." + inner;
      return false;
    }
  for (const MotionBounds& b : obstacle_bounds)
    if (!b.isValid(&inner)) {
      if (why) *why = "obstacle_bounds." + inner;
      return false;
    }
  return true;
}

WorldTracker::WorldTracker(const core::Track& prior_map, const WorldTrackerOptions& options,
                           double t0)
    : prior_map_(prior_map), options_(options) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("WorldTrackerOptions." + why);
  if (!options.gate_bounds.empty() && options.gate_bounds.size() != prior_map.gates.size())
    throw std::invalid_argument("WorldTrackerOptions.gate_bounds: one entry per gate or none");
  if (!options.obstacle_bounds.empty() &&
      options.obstacle_bounds.size() != prior_map.obstacles.size())
    throw std::invalid_argument(
        "WorldTrackerOptions.obstacle_bounds: one entry per obstacle or none");
  gate_threshold_ = chiSquare3Quantile(options.gate_probability);
  for (size_t i = 0; i < prior_map.gates.size(); ++i) {
    const core::Gate& gate = prior_map.gates[i];
    MotionTrackerOptions motion = options.gate_motion;
    if (!options.gate_bounds.empty()) motion.bounds = options.gate_bounds[i];
    // Seeded from the map's centre (the motion centre), never from the map's motion model.
    gate_trackers_.emplace_back(
        gate.center, std::max(gate.prior_uncertainty, options.min_prior_std), t0, motion);
  }
  for (size_t i = 0; i < prior_map.obstacles.size(); ++i) {
    const core::Obstacle& obstacle = prior_map.obstacles[i];
    obstacles_.push_back(
        ObstacleTrack{MotionTracker(obstacle.center, options.min_prior_std, t0, obstacleMotion(i)),
                      obstacle, true, std::numeric_limits<double>::quiet_NaN(), t0});
  }
}

const MotionBounds& WorldTracker::obstacleBounds(std::size_t i) const {
  return options_.obstacle_bounds.empty() ? options_.obstacle_motion.bounds
                                          : options_.obstacle_bounds[i];
}

MotionTrackerOptions WorldTracker::obstacleMotion(std::size_t i) const {
  MotionTrackerOptions motion = options_.obstacle_motion;
  motion.bounds = obstacleBounds(i);
  motion.require_turning_point = options_.obstacle_fits_need_turning_point;
  return motion;
}

double WorldTracker::obstacleRange(std::size_t i) const {
  const double excursion = obstacleBounds(i).max_excursion;
  return excursion > 0.0 ? excursion : options_.obstacle_max_offset;
}

void WorldTracker::restartLostObstacles(double t) {
  // Prior tracks come first in obstacles_ and are never dropped.
  for (std::size_t i = 0; i < prior_map_.obstacles.size(); ++i) {
    const core::Obstacle& prior = prior_map_.obstacles[i];
    const double range = obstacleRange(i);
    ObstacleTrack& o = obstacles_[i];
    const Eigen::Vector3d p_world = o.tracker.prediction()->position(t);
    // A non-finite prediction is lost as well.
    if ((p_world - prior.center).norm() <= range + options_.obstacle_reset_margin) continue;
    o.tracker = MotionTracker(prior.center, options_.min_prior_std, t, obstacleMotion(i));
    ++obstacle_resets_;
  }
}

void WorldTracker::restartObstacleAt(std::size_t i, const PositionMeasurement& at,
                                     double start_std) {
  // Seeded like the first track, at the published centre: it is the centre of the motion that
  // the periodic fits take as their prior (obstacle_motion); the detection then moves the
  // static and constant-velocity filters there.
  PositionMeasurement wide = at;
  wide.covariance_world += Eigen::Matrix3d::Identity() * (start_std * start_std);
  obstacles_[i].tracker = MotionTracker(prior_map_.obstacles[i].center, options_.min_prior_std,
                                        at.t, obstacleMotion(i));
  obstacles_[i].tracker.update(wide);
}

std::vector<bool> WorldTracker::relockObstacles(const std::vector<ObstacleMeasurement>& detections,
                                                std::vector<int>* assignment) {
  std::vector<bool> relocked(detections.size(), false);
  const std::size_t num_prior = prior_map_.obstacles.size();
  std::vector<bool> taken(num_prior, false);
  for (int j : *assignment)
    if (j >= 0 && static_cast<std::size_t>(j) < num_prior) taken[j] = true;
  // The prior obstacle each free detection can only be: within its range, nearest centre.
  std::vector<int> candidate(num_prior, -1);
  std::vector<bool> partial_only(num_prior, false);  // a free truncated view, no whole one
  for (std::size_t k = 0; k < detections.size(); ++k) {
    if ((*assignment)[k] >= 0) continue;
    const Eigen::Vector3d& p = detections[k].center.position_world;
    if (!p.allFinite()) continue;
    int owner = -1;
    double nearest = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < num_prior; ++i) {
      const double d = (p - prior_map_.obstacles[i].center).norm();
      if (d < nearest) nearest = d, owner = static_cast<int>(i);
    }
    if (owner < 0 || nearest > obstacleRange(owner)) continue;
    // A truncated view's centre is off by up to the obstacle's size (O2 seen in slices from
    // 1 m relocked three times in 0.5 s before the drone hit it: default track seed 1155).
    if (detections[k].truncated)
      partial_only[owner] = true;
    else
      candidate[owner] = static_cast<int>(k);
  }
  for (std::size_t i = 0; i < num_prior; ++i) {
    ObstacleTrack& o = obstacles_[i];
    if (!taken[i] && candidate[i] < 0 && partial_only[i]) continue;  // keeps the count
    if (taken[i] || candidate[i] < 0) {
      o.missed_frames = 0;
      continue;
    }
    if (++o.missed_frames < options_.obstacle_relock_frames) continue;
    const ObstacleMeasurement& d = detections[candidate[i]];
    // The centre of a partial view is off by up to half the obstacle's size (the top of O1
    // seen alone put it 0.5 m high: fault soak seed 62), so the restart is that uncertain and
    // later detections move it.
    const double std_dev = std::max(startStd(d.center, options_.spawn_min_std),
                                    0.5 * prior_map_.obstacles[i].semi_axes.maxCoeff());
    restartObstacleAt(i, d.center, std_dev);
    o.last_time = d.center.t;
    o.missed_frames = 0;
    (*assignment)[candidate[i]] = static_cast<int>(i);
    relocked[candidate[i]] = true;
    ++obstacle_resets_;
  }
  return relocked;
}

std::vector<int> WorldTracker::associate(
    const std::vector<const MotionTracker*>& trackers,
    const std::vector<const PositionMeasurement*>& detections) const {
  Eigen::MatrixXd cost(detections.size(), trackers.size());
  for (size_t i = 0; i < detections.size(); ++i)
    for (size_t j = 0; j < trackers.size(); ++j)
      cost(i, j) = trackers[j]->mahalanobisSquared(*detections[i]);
  return associateNearestNeighbour(cost, gate_threshold_);
}

std::vector<int> WorldTracker::updateGates(const std::vector<PositionMeasurement>& detections) {
  std::vector<const PositionMeasurement*> ptrs;
  for (const auto& d : detections) ptrs.push_back(&d);
  std::vector<const MotionTracker*> trackers;
  for (const auto& t : gate_trackers_) trackers.push_back(&t);
  const std::vector<int> assignment = associate(trackers, ptrs);
  for (size_t i = 0; i < detections.size(); ++i)
    if (assignment[i] >= 0) gate_trackers_[assignment[i]].update(detections[i]);
  return assignment;
}

void WorldTracker::updateGateUngated(int i, const PositionMeasurement& detection) {
  gate_trackers_.at(i).update(detection);
}

std::vector<int> WorldTracker::updateObstacles(const std::vector<ObstacleMeasurement>& detections) {
  // Drop spawned tracks that have not been seen for drop_after.
  double t_now = -std::numeric_limits<double>::infinity();
  for (const auto& d : detections) t_now = std::max(t_now, d.center.t);
  obstacles_.erase(std::remove_if(obstacles_.begin(), obstacles_.end(),
                                  [&](const ObstacleTrack& o) {
                                    return !o.from_prior &&
                                           t_now - o.last_time > options_.drop_after;
                                  }),
                   obstacles_.end());
  if (std::isfinite(t_now)) restartLostObstacles(t_now);

  std::vector<const PositionMeasurement*> ptrs;
  for (const auto& d : detections) ptrs.push_back(&d.center);
  // Mahalanobis cost, except that a prior-map obstacle only takes detections within
  // obstacle_max_offset of its prior centre: an unobserved track's covariance grows without
  // bound, and it would otherwise swallow clutter tens of metres away (and its motion model
  // with it).
  Eigen::MatrixXd cost(ptrs.size(), obstacles_.size());
  for (size_t i = 0; i < ptrs.size(); ++i)
    for (size_t j = 0; j < obstacles_.size(); ++j) {
      const ObstacleTrack& o = obstacles_[j];
      const bool near_prior =
          !o.from_prior ||
          (ptrs[i]->position_world - o.description.center).norm() <= options_.obstacle_max_offset;
      cost(i, j) = near_prior ? o.tracker.mahalanobisSquared(*ptrs[i])
                              : std::numeric_limits<double>::infinity();
    }
  std::vector<int> assignment = associateNearestNeighbour(cost, gate_threshold_);
  const std::vector<bool> relocked = options_.obstacle_relock_frames > 0
                                         ? relockObstacles(detections, &assignment)
                                         : std::vector<bool>(detections.size(), false);
  for (size_t i = 0; i < detections.size(); ++i) {
    const ObstacleMeasurement& d = detections[i];
    const bool extent_ok = (d.semi_axes.array() > 0.0).all() && d.semi_axes.allFinite();
    const int j = assignment[i];
    if (j < 0) {
      if (!options_.spawn_obstacles || !d.center.position_world.allFinite()) continue;
      const double std_dev = startStd(d.center, options_.spawn_min_std);
      core::Obstacle description;
      description.id = "spawned_" + std::to_string(spawned_count_++);
      description.center = d.center.position_world;
      if (extent_ok) description.semi_axes = d.semi_axes;
      obstacles_.push_back(ObstacleTrack{
          MotionTracker(d.center.position_world, std_dev, d.center.t, options_.obstacle_motion),
          description, false, extent_ok ? d.center.t : std::numeric_limits<double>::quiet_NaN(),
          d.center.t});
      assignment[i] = static_cast<int>(obstacles_.size()) - 1;
      continue;
    }
    ObstacleTrack& o = obstacles_[j];
    // A relocked track starts at this detection already.
    if (!relocked[i] && !o.tracker.update(d.center)) continue;
    o.last_time = d.center.t;
    if (!extent_ok) continue;
    // Exponential smoothing with a time constant: alpha = 1 - exp(-dt / T).
    const double alpha = std::isnan(o.extent_time) || options_.extent_time_constant == 0.0
                             ? 1.0
                             : 1.0 - std::exp(-std::max(d.center.t - o.extent_time, 0.0) /
                                              options_.extent_time_constant);
    o.description.semi_axes += alpha * (d.semi_axes - o.description.semi_axes);
    if (o.from_prior)  // prior tracks come first: j indexes prior_map_.obstacles
      o.description.semi_axes = o.description.semi_axes.cwiseMax(
          options_.obstacle_min_extent_share * prior_map_.obstacles[j].semi_axes);
    o.extent_time = d.center.t;
  }
  return assignment;
}

bool WorldTracker::obstacleConfirmed(int i) const {
  const ObstacleTrack& o = obstacles_[i];
  return o.from_prior || o.tracker.numUpdates() >= options_.confirm_updates;
}

core::TimeFunctionPtr WorldTracker::obstaclePrediction(int i) const {
  UncertainPredictionPtr prediction = obstacles_[i].tracker.uncertainPrediction();
  if (static_cast<std::size_t>(i) >= prior_map_.obstacles.size() ||
      !std::isfinite(options_.obstacle_bound_margin))
    return prediction;
  const double excursion = obstacleBounds(i).max_excursion;
  if (!(excursion > 0.0)) return prediction;
  return std::make_shared<BoundedPrediction>(std::move(prediction), prior_map_.obstacles[i].center,
                                             excursion + options_.obstacle_bound_margin);
}

core::Track WorldTracker::predictedTrack() const {
  core::Track track = prior_map_;
  for (size_t i = 0; i < track.gates.size(); ++i) track.gates[i].motion = gatePrediction(i);
  track.obstacles.clear();
  for (int i = 0; i < numObstacles(); ++i) {
    if (!obstacleConfirmed(i)) continue;
    core::Obstacle o = obstacles_[i].description;
    o.motion = obstaclePrediction(i);
    track.obstacles.push_back(o);
  }
  return track;
}

}  // namespace racer::estimation
