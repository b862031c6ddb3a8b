#include "racer/estimation/gate_tracks.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "racer/core/status.h"
#include "racer/estimation/motion_models.h"
#include "racer/estimation/prediction.h"

namespace racer::estimation {
namespace {
constexpr double kOffsetGate = 14.16;  // chi-square 3 dof, p = 0.997

Eigen::Vector3d meanPosition(const std::deque<PositionMeasurement>& measurements) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const PositionMeasurement& m : measurements) sum += m.position_world;
  return sum / static_cast<double>(measurements.size());
}

bool isPatterned(const core::TimeFunctionPtr& motion) {
  return motion && !dynamic_cast<const core::StaticMotion*>(motion.get());
}
}  // namespace

bool GateTracksOptions::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  std::string inner;
  if (!tracker.isValid(&inner)) return core::fail(why, "tracker." + inner);
  if (reset_after < 0) return core::fail(why, "reset_after: must be >= 0");
  if (!positive(reset_std)) return core::fail(why, "reset_std: must be > 0");
  if (!(velocity_decay_min_speed >= 0.0))  // +inf: off
    return core::fail(why, "velocity_decay_min_speed: must be >= 0 (+inf: off)");
  if (!positive(static_gate_speed_std))
    return core::fail(why, "static_gate_speed_std: must be > 0");
  if (!positive(association_prior_scale))
    return core::fail(why, "association_prior_scale: must be > 0");
  if (!positive(association_margin)) return core::fail(why, "association_margin: must be > 0");
  if (std::isnan(ground_height) || ground_height == std::numeric_limits<double>::infinity())
    return core::fail(why, "ground_height: must be finite or -inf (off)");
  if (!non_negative(ground_tolerance)) return core::fail(why, "ground_tolerance: must be >= 0");
  if (!non_negative(bound_margin)) return core::fail(why, "bound_margin: must be >= 0");
  if (!positive(observation_gap)) return core::fail(why, "observation_gap: must be > 0");
  if (!non_negative(offset_psd)) return core::fail(why, "offset_psd: must be >= 0");
  if (!positive(obstacle_prior_std)) return core::fail(why, "obstacle_prior_std: must be > 0");
  if (!non_negative(obstacle_sigmas)) return core::fail(why, "obstacle_sigmas: must be >= 0");
  if (!non_negative(obstacle_sigma_lookahead))
    return core::fail(why, "obstacle_sigma_lookahead: must be >= 0");
  if (!non_negative(obstacle_max_inflation))
    return core::fail(why, "obstacle_max_inflation: must be >= 0");
  return true;
}

GateTracks::GateTracks(const core::Track& prior_map, const GateTracksOptions& options)
    : prior_(prior_map), options_(options) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("GateTracksOptions." + why);
  if (prior_.gates.empty()) throw std::invalid_argument("GateTracks: the prior map has no gates");
  for (const core::Gate& gate : prior_.gates) {
    gates_.push_back(makeTracker(gate, 0.0));
    const double std0 = std::max(gate.prior_uncertainty, 0.05);
    offset_.push_back({options_.prior_motion && gate.isMoving(), Eigen::Vector3d::Zero(),
                       Eigen::Matrix3d::Identity() * std0 * std0, 0.0});
  }
  rejected_.assign(gates_.size(), 0);
  recent_.resize(gates_.size());
  first_detection_.assign(gates_.size(), std::numeric_limits<double>::quiet_NaN());
  last_detection_ = first_detection_;
  observed_since_ = first_detection_;
  history_.resize(gates_.size());
  history_mean_.assign(gates_.size(), Eigen::Vector3d::Zero());
  const double obstacle_var = options_.obstacle_prior_std * options_.obstacle_prior_std;
  for (const core::Obstacle& obstacle : prior_.obstacles)
    obstacle_offset_.push_back({options_.prior_motion && isPatterned(obstacle.motion),
                                Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity() * obstacle_var,
                                0.0});
  obstacle_rejected_.assign(prior_.obstacles.size(), 0);
  if (!prior_.obstacles.empty()) {
    core::Track obstacles_only = prior_;
    obstacles_only.gates.clear();
    obstacles_only.sequence.clear();
    WorldTrackerOptions tracker = options_.tracker;
    if (!options_.prior_motion) {
      tracker.obstacle_bounds.clear();
      for (const core::Obstacle& obstacle : prior_.obstacles) {
        MotionBounds bounds;  // zeros: not published
        if (obstacle.motion_bound)
          bounds.max_speed = obstacle.motion_bound->max_speed,
          bounds.max_excursion = obstacle.motion_bound->max_excursion;
        tracker.obstacle_bounds.push_back(bounds);
      }
    }
    obstacles_ = std::make_unique<WorldTracker>(obstacles_only, tracker, 0.0);
  }
}

GateTracks::~GateTracks() = default;

std::unique_ptr<WorldTracker> GateTracks::makeTracker(const core::Gate& gate, double t0) const {
  core::Track one = prior_;
  one.gates = {gate};
  one.sequence = {0};
  one.obstacles.clear();
  WorldTrackerOptions tracker = options_.tracker;
  if (!options_.prior_motion) {
    MotionTrackerOptions& motion = tracker.gate_motion;
    if (gate.motion_bound) {
      // The published bounds scale the motion prior and bound the fitted motions.
      motion.initial_motion_std = std::max(gate.motion_bound->max_excursion, 0.05);
      motion.initial_speed_std = std::max(gate.motion_bound->max_speed, 0.05);
      motion.bounds.max_speed = gate.motion_bound->max_speed;
      motion.bounds.max_excursion = gate.motion_bound->max_excursion;
      // A fast bounded mover cannot keep its velocity: the time from its centre to a turning
      // point (GateTracksOptions::velocity_decay_min_speed).
      if (gate.motion_bound->max_speed > 0.0 &&
          gate.motion_bound->max_speed >= options_.velocity_decay_min_speed)
        motion.cv_velocity_time_constant =
            gate.motion_bound->max_excursion / gate.motion_bound->max_speed;
    } else if (!gate.isMoving()) {
      // A gate the map says is static only appears to move by the odometry's drift: static
      // and constant-velocity models only.
      motion.initial_motion_std = std::max(gate.prior_uncertainty, 0.05);
      motion.initial_speed_std = options_.static_gate_speed_std;
      motion.enable_harmonic = motion.enable_back_and_forth = false;
      motion.enable_sinusoid = motion.enable_circle = false;
    }
  }
  return std::make_unique<WorldTracker>(one, tracker, t0);
}

std::vector<int> GateTracks::updateGates(const std::vector<GateMeasurement>& detections) {
  std::vector<int> best(gates_.size(), -1);
  std::vector<double> best_distance(gates_.size(), 0.0);
  std::vector<int> assignment(detections.size(), -1);
  for (std::size_t d = 0; d < detections.size(); ++d) {
    int nearest = -1;
    double nearest_distance = std::numeric_limits<double>::infinity();
    const PositionMeasurement& m = detections[d].position;
    if (m.position_world.z() < options_.ground_height - options_.ground_tolerance) continue;
    for (std::size_t g = 0; g < gates_.size(); ++g) {
      if (prior_.gates[g].shape != detections[d].shape) continue;
      if ((m.position_world - prior_.gates[g].center).norm() > associationRadius(g)) continue;
      const double dist =
          (gatePrediction(static_cast<int>(g))->position(m.t) - m.position_world).norm();
      if (dist < nearest_distance) nearest = static_cast<int>(g), nearest_distance = dist;
    }
    if (nearest < 0) continue;
    if (best[nearest] < 0 || nearest_distance < best_distance[nearest])
      best[nearest] = static_cast<int>(d), best_distance[nearest] = nearest_distance;
  }
  for (std::size_t g = 0; g < gates_.size(); ++g) {
    if (best[g] < 0) continue;
    assignment[best[g]] = static_cast<int>(g);
    const PositionMeasurement& m = detections[best[g]].position;
    if (std::isnan(first_detection_[g])) first_detection_[g] = m.t;
    // NaN compares false: the first detection starts a run too.
    if (!(m.t - last_detection_[g] <= options_.observation_gap)) observed_since_[g] = m.t;
    last_detection_[g] = m.t;
    std::deque<PositionMeasurement>& recent = recent_[g];
    recent.push_back(m);
    while (recent.size() > static_cast<std::size_t>(std::max(options_.reset_after, 1)) + 2)
      recent.pop_front();
    if (offset_[g].enabled) {
      updateOffset(prior_.gates[g].motion, m, &offset_[g], &rejected_[g]);
      continue;
    }
    const bool keep_history = learntMovingGate(static_cast<int>(g));
    std::deque<PositionMeasurement>& history = history_[g];
    const double window = options_.tracker.gate_motion.window_duration;
    while (!history.empty() && history.front().t < m.t - window) history.pop_front();
    if (gates_[g]->updateGates({m}).front() >= 0) {
      rejected_[g] = 0;
      if (keep_history) history.push_back(m);
      continue;
    }
    if (options_.reset_after > 0 && ++rejected_[g] >= options_.reset_after) {
      // Replay the detections the lost track rejected (older ones are where it was), after
      // the accepted history of a moving gate (see the header).
      const std::size_t first = recent.size() - std::min<std::size_t>(recent.size(), rejected_[g]);
      std::deque<PositionMeasurement> replay(recent.begin() + first, recent.end());
      if (keep_history) {
        // Any two positions of the gate lie within 2 max_excursion of each other (its
        // published bound): accepted detections farther than that from the rejected ones the
        // track restarts on were not this gate. A false detection the wide prior took first
        // was otherwise replayed into the new motion fit (fault soak seed 35: G4 predicted
        // 1.9 m short two seconds later, and the drone hit the real gate).
        const Eigen::Vector3d anchor = meanPosition(replay);
        const double reach = motionReach(g);
        history.erase(std::remove_if(history.begin(), history.end(),
                                     [&](const PositionMeasurement& h) {
                                       return (h.position_world - anchor).norm() > reach;
                                     }),
                      history.end());
        history.insert(history.end(), replay.begin(), replay.end());
        replay = history;
      }
      core::Gate seed = prior_.gates[g];
      seed.center = replay.front().position_world;
      seed.motion = std::make_shared<core::StaticMotion>(seed.center);
      seed.prior_uncertainty = options_.reset_std;
      gates_[g] = makeTracker(seed, replay.front().t);
      for (const PositionMeasurement& r : replay) {
        if (keep_history)
          gates_[g]->updateGateUngated(0, r);
        else
          gates_[g]->updateGates({r});
      }
      rejected_[g] = 0;
      ++resets_;
    }
  }
  for (std::size_t g = 0; g < gates_.size(); ++g) {  // the histories this frame changed
    const std::deque<PositionMeasurement>& history = history_[g];
    if (best[g] < 0 || history.empty()) continue;
    history_mean_[g] = meanPosition(history);
  }
  return assignment;
}

void GateTracks::updateObstacles(const std::vector<ObstacleMeasurement>& detections) {
  // Patterned obstacles: the nearest detection within obstacle_max_offset of the pattern's
  // prediction updates the offset; the rest go to the WorldTracker.
  const double max_offset = options_.tracker.obstacle_max_offset;
  std::vector<ObstacleMeasurement> learnt;
  std::vector<int> best(prior_.obstacles.size(), -1);
  std::vector<double> best_distance(prior_.obstacles.size(), max_offset);
  for (std::size_t d = 0; d < detections.size(); ++d) {
    bool patterned = false;
    const PositionMeasurement& c = detections[d].center;
    for (std::size_t k = 0; k < prior_.obstacles.size(); ++k) {
      if (!obstacle_offset_[k].enabled) continue;
      const Eigen::Vector3d predicted =
          prior_.obstacles[k].motion->position(c.t) + obstacle_offset_[k].value;
      const double dist = (predicted - c.position_world).norm();
      if (dist < max_offset) patterned = true;
      if (dist < best_distance[k]) best[k] = static_cast<int>(d), best_distance[k] = dist;
    }
    if (!patterned) learnt.push_back(detections[d]);
  }
  for (std::size_t k = 0; k < prior_.obstacles.size(); ++k)
    if (best[k] >= 0)
      updateOffset(prior_.obstacles[k].motion, detections[best[k]].center, &obstacle_offset_[k],
                   &obstacle_rejected_[k]);
  if (obstacles_ && !learnt.empty()) obstacles_->updateObstacles(learnt);
}

void GateTracks::updateOffset(const core::TimeFunctionPtr& pattern, const PositionMeasurement& m,
                              Offset* offset, int* rejected) {
  Offset& o = *offset;
  o.covariance += Eigen::Matrix3d::Identity() * options_.offset_psd * std::max(0.0, m.t - o.time);
  o.time = m.t;
  const Eigen::Vector3d innovation = m.position_world - (pattern->position(m.t) + o.value);
  const Eigen::Matrix3d S = o.covariance + m.covariance_world;
  if (innovation.dot(S.ldlt().solve(innovation)) > kOffsetGate) {
    if (options_.reset_after > 0 && ++*rejected >= options_.reset_after) {
      o.value = m.position_world - pattern->position(m.t);
      o.covariance = Eigen::Matrix3d::Identity() * options_.reset_std * options_.reset_std;
      *rejected = 0;
      ++resets_;
    }
    return;
  }
  *rejected = 0;
  const Eigen::Matrix3d K = o.covariance * S.inverse();
  o.value += K * innovation;
  o.covariance = (Eigen::Matrix3d::Identity() - K) * o.covariance;
}

core::TimeFunctionPtr GateTracks::gatePrediction(int gate) const {
  if (offset_[gate].enabled)
    return std::make_shared<core::OffsetMotion>(prior_.gates[gate].motion, offset_[gate].value);
  core::TimeFunctionPtr prediction = gates_[gate]->gatePrediction(0);
  auto uncertain = std::dynamic_pointer_cast<const UncertainPrediction>(prediction);
  if (!uncertain) return prediction;
  if (options_.bound_moving_gate_predictions && !history_[gate].empty()) {
    uncertain = std::make_shared<BoundedPrediction>(std::move(uncertain), history_mean_[gate],
                                                    motionReach(gate));
  }
  // The map's word bounds every track: no detection farther than associationRadius from the
  // published centre is taken, so no prediction goes farther either (a constant-velocity
  // track pulled by false detections ran 9 m from G2 and back through G1, fault soak seed 67).
  if (!options_.bound_to_prior_map) return uncertain;
  return std::make_shared<BoundedPrediction>(std::move(uncertain), prior_.gates[gate].center,
                                             associationRadius(gate));
}

double GateTracks::motionReach(std::size_t gate) const {
  return 2.0 * prior_.gates[gate].motion_bound->max_excursion + options_.bound_margin;
}

double GateTracks::associationRadius(std::size_t gate) const {
  const core::Gate& prior = prior_.gates[gate];
  const double excursion = prior.motion_bound ? prior.motion_bound->max_excursion : 0.0;
  return options_.association_prior_scale * prior.prior_uncertainty + excursion +
         options_.association_margin;
}

bool GateTracks::learntMovingGate(int gate) const {
  const core::Gate& prior = prior_.gates[gate];
  return !options_.prior_motion && prior.motion_bound && prior.motion_bound->max_speed > 0.0 &&
         prior.motion_bound->max_excursion > 0.0;
}

double GateTracks::gatePositionStd(int gate, double t) const {
  if (std::isnan(first_detection_.at(gate))) return prior_.gates[gate].prior_uncertainty;
  Eigen::Matrix3d covariance;
  if (offset_[gate].enabled) {
    // The offset is a random walk of offset_psd since its last update.
    const double dt = std::max(0.0, t - offset_[gate].time);
    covariance = offset_[gate].covariance + options_.offset_psd * dt * Eigen::Matrix3d::Identity();
  } else {
    Eigen::Vector3d mean;
    gates_[gate]->gateTracker(0).predictPosition(t, &mean, &covariance);
  }
  const double largest =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvalues().maxCoeff();
  return std::isfinite(largest) ? std::sqrt(std::max(0.0, largest))
                                : std::numeric_limits<double>::infinity();
}

GateMotionStatus GateTracks::gateMotionStatus(int gate) const {
  GateMotionStatus status;
  status.first_detection = first_detection_.at(gate);
  status.last_detection = last_detection_.at(gate);
  status.observed_since = observed_since_.at(gate);
  status.moving = learntMovingGate(gate);
  if (!status.moving) return status;
  const core::MotionBound& bound = *prior_.gates[gate].motion_bound;
  status.travel_time = 2.0 * bound.max_excursion / bound.max_speed;
  status.max_speed = bound.max_speed;
  const MotionTracker& tracker = gates_[gate]->gateTracker(0);
  const double max_chi_square = tracker.options().max_consistent_chi_square;
  for (int i = 0; i < tracker.numFilters(); ++i) {
    const auto* periodic = dynamic_cast<const PeriodicWindowFilter*>(&tracker.filter(i));
    if (periodic && periodic->turningPointObserved() &&
        periodic->windowChiSquarePerDof() <= max_chi_square) {
      status.identified = true;
      break;
    }
  }
  return status;
}

core::Track GateTracks::predictedTrack(double t) const {
  core::Track track = prior_;
  for (std::size_t i = 0; i < track.gates.size(); ++i)
    track.gates[i].motion = gatePrediction(static_cast<int>(i));
  if (!obstacles_) return track;
  track.obstacles = obstacles_->predictedTrack().obstacles;
  const bool one_to_one = track.obstacles.size() == prior_.obstacles.size();
  if (one_to_one)
    for (std::size_t k = 0; k < prior_.obstacles.size(); ++k)
      if (obstacle_offset_[k].enabled)
        track.obstacles[k].motion = std::make_shared<core::OffsetMotion>(prior_.obstacles[k].motion,
                                                                         obstacle_offset_[k].value);
  const double sigmas = options_.obstacle_sigmas;
  if (sigmas > 0.0 && static_cast<int>(track.obstacles.size()) == obstacles_->numObstacles()) {
    for (int i = 0; i < obstacles_->numObstacles(); ++i) {
      if (one_to_one && obstacle_offset_[i].enabled) continue;
      Eigen::Vector3d mean;
      Eigen::Matrix3d covariance;
      obstacles_->obstacleTracker(i).predictPosition(t + options_.obstacle_sigma_lookahead, &mean,
                                                     &covariance);
      const double std_max = std::sqrt(std::max(
          0.0,
          Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvalues().maxCoeff()));
      const double grow = std::min(options_.obstacle_max_inflation, sigmas * std_max);
      if (std::isfinite(grow)) track.obstacles[i].semi_axes.array() += grow;
    }
  }
  return track;
}

}  // namespace racer::estimation
