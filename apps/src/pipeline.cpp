#include "racer/apps/pipeline.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <fstream>
#include <iomanip>
#include <limits>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <sstream>
#include <stdexcept>

#include "racer/apps/plot.h"
#include "racer/apps/replay_pipeline.h"
#include "racer/planning/track_problem.h"

namespace racer::apps {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

bool fail(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return false;
}

using LocalPlanner = planning::Replanner;

// Gate-frame axes: normal n, horizontal in-plane h = normalise(e_z x n), vertical w = n x h.
void gateAxes(const core::Gate& gate, Eigen::Vector3d* n, Eigen::Vector3d* h, Eigen::Vector3d* w) {
  *n = gate.normal();
  Eigen::Vector3d hh = Eigen::Vector3d::UnitZ().cross(*n);
  if (hh.norm() < 1e-9) hh = Eigen::Vector3d::UnitY();
  *h = hh.normalized();
  *w = n->cross(*h);
}


bool insideOpening(const core::Gate& gate, const Eigen::Vector3d& offset) {
  Eigen::Vector3d n, h, w;
  gateAxes(gate, &n, &h, &w);
  if (gate.shape == core::GateShape::kRing) return offset.norm() < gate.openingRadius();
  return std::abs(offset.dot(h)) < 0.5 * gate.size.x() &&
         std::abs(offset.dot(w)) < 0.5 * gate.size.y();
}

double wrapAngle(double a) { return std::atan2(std::sin(a), std::cos(a)); }

// MPC reference for a plan with the heading looking ahead along it: yaw(t) is the direction of
// p(t + lookahead) - p(t) in the horizontal plane, so the forward camera sees where the drone
// is going (the planner leaves the heading free: RacingOptions::yaw_free_body_rate). The yaw
// rate is its central difference. Past the plan's end: constant velocity from its end state.
control::ReferenceFunction headingReference(const core::QuadrotorParams& quadrotor,
                                            std::shared_ptr<const core::PiecewisePolynomial> plan,
                                            double lookahead, double fallback_yaw) {
  const auto flat = std::make_shared<control::FlatReference>(quadrotor);
  auto position = [plan](double t) {
    const double end = plan->endTime();
    if (t <= end) return Eigen::Vector3d(plan->position(std::max(t, plan->startTime())));
    return Eigen::Vector3d(plan->position(end) + plan->velocity(end) * (t - end));
  };
  auto heading = [position, lookahead, fallback_yaw](double t) {
    const Eigen::Vector3d d = position(t + lookahead) - position(t);
    return d.head<2>().norm() > 0.05 ? std::atan2(d.y(), d.x()) : fallback_yaw;
  };
  return [flat, plan, position, heading](double t) {
    const double end = plan->endTime();
    const double h = 0.01;  // s, central difference of the heading
    const double yaw = heading(t);
    const double yaw_rate = wrapAngle(heading(t + h) - heading(t - h)) / (2.0 * h);
    if (t > end) {
      return flat->evaluate(position(t), plan->velocity(end), Eigen::Vector3d::Zero(),
                            Eigen::Vector3d::Zero(), yaw, 0.0);
    }
    const double tc = std::max(t, plan->startTime());
    return flat->evaluate(plan->position(tc), plan->velocity(tc), plan->acceleration(tc),
                          plan->jerk(tc), yaw, yaw_rate);
  };
}

// Gate tracking with the association done here: each detection goes to the gate of the same
// shape whose current prediction is nearest (one detection per gate and frame, the nearest),
// and every gate has its own WorldTracker (seeded from the prior map), whose chi-square gate
// still rejects detections far from its prediction. WorldTracker's joint association by
// Mahalanobis distance alone let a converged gate's detection update the wide-prior track of
// the next gate 10 m away. Obstacles use one WorldTracker.
class GateTrackers {
 public:
  GateTrackers(const core::Track& prior, const estimation::WorldTrackerOptions& options,
               int reset_after, double reset_std, bool prior_motion)
      : prior_(prior), options_(options), reset_after_(reset_after), reset_std_(reset_std) {
    for (const core::Gate& gate : prior.gates) {
      gates_.push_back(makeTracker(gate, 0.0));
      // Prior motion pattern with an estimated constant offset (see ClosedLoopOptions).
      offset_.push_back(
          {prior_motion && gate.isMoving(), Eigen::Vector3d::Zero(),
           Eigen::Matrix3d::Identity() * std::pow(std::max(gate.prior_uncertainty, 0.05), 2), 0.0});
    }
    rejected_.assign(gates_.size(), 0);
    recent_.resize(gates_.size());
    for (const core::Obstacle& obstacle : prior.obstacles)
      obstacle_offset_.push_back({prior_motion && obstacle.motion &&
                                      !dynamic_cast<const core::StaticMotion*>(obstacle.motion.get()),
                                  Eigen::Vector3d::Zero(),
                                  Eigen::Matrix3d::Identity() * kObstaclePriorStd * kObstaclePriorStd,
                                  0.0});
    obstacle_rejected_.assign(prior.obstacles.size(), 0);
    if (!prior.obstacles.empty()) {
      core::Track obstacles = prior;
      obstacles.gates = {prior.gates.front()};  // unused
      obstacles.sequence = {0};
      obstacles_ = std::make_unique<estimation::WorldTracker>(obstacles, options, 0.0);
    }
  }
  int resets() const { return resets_; }

  /// Detections of one frame (all taken at time t) with their shapes.
  void updateGates(const std::vector<estimation::PositionMeasurement>& detections,
                   const std::vector<core::GateShape>& shapes, double t) {
    std::vector<int> best(gates_.size(), -1);
    std::vector<double> best_distance(gates_.size(), 0.0);
    for (std::size_t d = 0; d < detections.size(); ++d) {
      int nearest = -1;
      double nearest_distance = std::numeric_limits<double>::infinity();
      for (std::size_t g = 0; g < gates_.size(); ++g) {
        if (prior_.gates[g].shape != shapes[d]) continue;
        const double dist = (gatePrediction(g)->position(t) - detections[d].position_world).norm();
        if (dist < nearest_distance) nearest = static_cast<int>(g), nearest_distance = dist;
      }
      if (nearest < 0) continue;
      if (best[nearest] < 0 || nearest_distance < best_distance[nearest])
        best[nearest] = static_cast<int>(d), best_distance[nearest] = nearest_distance;
    }
    for (std::size_t g = 0; g < gates_.size(); ++g) {
      if (best[g] < 0) continue;
      const estimation::PositionMeasurement& m = detections[best[g]];
      std::deque<estimation::PositionMeasurement>& recent = recent_[g];
      recent.push_back(m);
      while (recent.size() > static_cast<std::size_t>(std::max(reset_after_, 1)) + 2)
        recent.pop_front();
      if (offset_[g].enabled) {
        updateOffset(g, m);
        continue;
      }
      if (gates_[g]->updateGates({m}).front() >= 0) {
        rejected_[g] = 0;
        continue;
      }
      // Track reset: a gate whose filter rejects reset_after consecutive detections that are
      // nearest to it has lost lock (a wrong motion model drifted away): restart it at the
      // latest detection and replay the recent ones.
      if (reset_after_ > 0 && ++rejected_[g] >= reset_after_) {
        core::Gate seed = prior_.gates[g];
        seed.center = m.position_world;
        seed.motion = std::make_shared<core::StaticMotion>(m.position_world);
        seed.prior_uncertainty = reset_std_;
        gates_[g] = makeTracker(seed, recent.front().t);
        for (const estimation::PositionMeasurement& r : recent) gates_[g]->updateGates({r});
        rejected_[g] = 0;
        ++resets_;
      }
    }
  }
  void updateObstacles(const std::vector<estimation::ObstacleMeasurement>& detections,
                       double max_offset) {
    // Obstacles with a prior motion pattern: the nearest detection (within max_offset of the
    // pattern's prediction) updates the offset; the rest go to the WorldTracker.
    std::vector<estimation::ObstacleMeasurement> learnt;
    std::vector<int> best(prior_.obstacles.size(), -1);
    std::vector<double> best_distance(prior_.obstacles.size(), max_offset);
    for (std::size_t d = 0; d < detections.size(); ++d) {
      bool patterned = false;
      for (std::size_t k = 0; k < prior_.obstacles.size(); ++k) {
        if (!obstacle_offset_[k].enabled) continue;
        const Eigen::Vector3d predicted =
            prior_.obstacles[k].motion->position(detections[d].center.t) +
            obstacle_offset_[k].value;
        const double dist = (predicted - detections[d].center.position_world).norm();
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
  static constexpr double kObstaclePriorStd = 0.5;  // m, offset prior of patterned obstacles

  core::TimeFunctionPtr gatePrediction(int gate) const {
    if (offset_[gate].enabled)
      return std::make_shared<sim::OffsetMotion>(prior_.gates[gate].motion, offset_[gate].value);
    return gates_[gate]->gatePrediction(0);
  }
  /// The prior map with predicted gate motions and tracked obstacles at time t. Obstacle
  /// semi-axes grow by sigmas x the largest std of the predicted centre `lookahead` s after t
  /// (capped at max_inflation): a learnt motion seen for a second is uncertain, and the
  /// planner should keep away from where the obstacle may be, not only where it is expected.
  core::Track predictedTrack(double t, double sigmas, double lookahead,
                             double max_inflation) const {
    core::Track track = prior_;
    for (std::size_t i = 0; i < track.gates.size(); ++i) track.gates[i].motion = gatePrediction(i);
    if (!obstacles_) return track;
    track.obstacles = obstacles_->predictedTrack().obstacles;
    const bool one_to_one = track.obstacles.size() == prior_.obstacles.size();
    if (one_to_one)
      for (std::size_t k = 0; k < prior_.obstacles.size(); ++k)
        if (obstacle_offset_[k].enabled)
          track.obstacles[k].motion = std::make_shared<sim::OffsetMotion>(
              prior_.obstacles[k].motion, obstacle_offset_[k].value);
    if (sigmas > 0.0 && static_cast<int>(track.obstacles.size()) == obstacles_->numObstacles()) {
      for (int i = 0; i < obstacles_->numObstacles(); ++i) {
        if (one_to_one && obstacle_offset_[i].enabled) continue;
        Eigen::Vector3d mean;
        Eigen::Matrix3d covariance;
        obstacles_->obstacleTracker(i).predictPosition(t + lookahead, &mean, &covariance);
        const double std_max =
            std::sqrt(std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance)
                                        .eigenvalues()
                                        .maxCoeff()));
        const double grow = std::min(max_inflation, sigmas * std_max);
        if (std::isfinite(grow)) track.obstacles[i].semi_axes.array() += grow;
      }
    }
    return track;
  }

 private:
  // Kalman filter of a constant offset between the prior motion and the detections (random
  // walk of kOffsetPsd), chi-square gated like WorldTracker (3 dof, 99.7 %), reset after
  // reset_after_ consecutive rejections.
  struct Offset;
  void updateOffset(int g, const estimation::PositionMeasurement& m) {
    updateOffset(prior_.gates[g].motion, m, &offset_[g], &rejected_[g]);
  }
  void updateOffset(const core::TimeFunctionPtr& pattern, const estimation::PositionMeasurement& m,
                    Offset* offset, int* rejected) {
    constexpr double kOffsetPsd = 0.01;  // m^2/s
    constexpr double kGate = 14.16;      // chi-square 3 dof, p = 0.997
    Offset& o = *offset;
    o.covariance += Eigen::Matrix3d::Identity() * kOffsetPsd * std::max(0.0, m.t - o.time);
    o.time = m.t;
    const Eigen::Vector3d predicted = pattern->position(m.t) + o.value;
    const Eigen::Vector3d innovation = m.position_world - predicted;
    const Eigen::Matrix3d S = o.covariance + m.covariance_world;
    if (innovation.dot(S.ldlt().solve(innovation)) > kGate) {
      if (reset_after_ > 0 && ++*rejected >= reset_after_) {
        o.value = m.position_world - pattern->position(m.t);
        o.covariance = Eigen::Matrix3d::Identity() * reset_std_ * reset_std_;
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

  struct Offset {
    bool enabled = false;
    Eigen::Vector3d value = Eigen::Vector3d::Zero();
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
    double time = 0.0;
  };
  std::vector<Offset> offset_;
  std::vector<Offset> obstacle_offset_;  // per prior obstacle (enabled: motion pattern known)
  std::vector<int> obstacle_rejected_;

  std::unique_ptr<estimation::WorldTracker> makeTracker(const core::Gate& gate, double t0) const {
    core::Track one = prior_;
    one.gates = {gate};
    one.sequence = {0};
    one.obstacles.clear();
    return std::make_unique<estimation::WorldTracker>(one, options_, t0);
  }

  core::Track prior_;
  estimation::WorldTrackerOptions options_;
  int reset_after_;
  double reset_std_;
  int resets_ = 0;
  std::vector<std::unique_ptr<estimation::WorldTracker>> gates_;
  std::vector<int> rejected_;
  std::vector<std::deque<estimation::PositionMeasurement>> recent_;
  std::unique_ptr<estimation::WorldTracker> obstacles_;
};

struct PendingDetections {
  double available = 0.0;  // simulated time at which the tracker gets them
  double capture = 0.0;
  std::vector<estimation::PositionMeasurement> gates;
  std::vector<core::GateShape> shapes;
  std::vector<estimation::ObstacleMeasurement> obstacles;
};

struct PendingPlan {
  double available = 0.0;
  std::shared_ptr<const core::PiecewisePolynomial> trajectory;
};

// What the last accepted plan assumed about a gate: where its prediction put the gate at the
// planned crossing time.
struct PlannedGate {
  int sequence_index = 0;
  double time = 0.0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

}  // namespace

ClosedLoopOptions::ClosedLoopOptions() {
  // The MPC's hard input box is the quadrotor's limits; the planner plans inside them
  // (RacingOptions::limit_margin). Competition parameters of the paper (Table "Parameters of
  // Planning"): N = 2, M = 4 are the Replanner/RacingOptions defaults.
  replanner.horizon = 2;
}

bool ClosedLoopOptions::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!positive(camera_rate)) return fail(why, "camera_rate: must be > 0");
  if (!positive(mpc_rate)) return fail(why, "mpc_rate: must be > 0");
  if (!positive(replan_rate)) return fail(why, "replan_rate: must be > 0");
  if (!positive(replan_gate_shift)) return fail(why, "replan_gate_shift: must be > 0");
  if (!non_negative(freeze_before_gate)) return fail(why, "freeze_before_gate: must be >= 0");
  if (!non_negative(detection_latency)) return fail(why, "detection_latency: must be >= 0");
  if (!non_negative(planning_latency)) return fail(why, "planning_latency: must be >= 0");
  if (!non_negative(extra_detection_latency))
    return fail(why, "extra_detection_latency: must be >= 0");
  if (!(drop_frames >= 0.0 && drop_frames < 1.0))
    return fail(why, "drop_frames: must be in [0, 1)");
  if (!positive(timeout)) return fail(why, "timeout: must be > 0");
  if (!positive(crossing_zone)) return fail(why, "crossing_zone: must be > 0");
  if (!positive(finish_radius)) return fail(why, "finish_radius: must be > 0");
  if (!positive(replan_from_state_distance))
    return fail(why, "replan_from_state_distance: must be > 0");
  if (!non_negative(log_rate)) return fail(why, "log_rate: must be >= 0");
  if (!non_negative(speed_limit)) return fail(why, "speed_limit: must be >= 0");
  if (!non_negative(ground_clearance)) return fail(why, "ground_clearance: must be >= 0");
  if (!positive(heading_lookahead)) return fail(why, "heading_lookahead: must be > 0");
  if (threads < 1) return fail(why, "threads: must be >= 1");
  if (track_reset_after < 0) return fail(why, "track_reset_after: must be >= 0");
  if (!positive(track_reset_std)) return fail(why, "track_reset_std: must be > 0");
  if (!positive(duplicate_distance)) return fail(why, "duplicate_distance: must be > 0");
  if (!non_negative(max_detour_ratio)) return fail(why, "max_detour_ratio: must be >= 0");
  if (!positive(detour_min_speed)) return fail(why, "detour_min_speed: must be > 0");
  if (!(keep_clearance >= 0.0)) return fail(why, "keep_clearance: must be >= 0");
  if (!non_negative(obstacle_sigmas)) return fail(why, "obstacle_sigmas: must be >= 0");
  if (!non_negative(obstacle_sigma_lookahead))
    return fail(why, "obstacle_sigma_lookahead: must be >= 0");
  if (!non_negative(obstacle_max_inflation))
    return fail(why, "obstacle_max_inflation: must be >= 0");
  if (!positive(keep_gate_error)) return fail(why, "keep_gate_error: must be > 0");
  if (!non_negative(keep_better_plan)) return fail(why, "keep_better_plan: must be >= 0");
  if (!positive(gate_radius_tolerance)) return fail(why, "gate_radius_tolerance: must be > 0");
  if (!(sim.step > 0.0) || 1.0 / mpc_rate < sim.step)
    return fail(why, "mpc_rate: the MPC period must be at least one simulator step");
  std::string inner;
  if (!replanner.isValid(&inner)) return fail(why, "replanner." + inner);
  if (!global.isValid(&inner)) return fail(why, "global." + inner);
  if (!mpc.isValid(&inner)) return fail(why, "mpc." + inner);
  if (!sim.isValid(&inner)) return fail(why, "sim." + inner);
  if (!render.isValid(&inner)) return fail(why, "render." + inner);
  if (!detector.isValid(&inner)) return fail(why, "detector." + inner);
  if (!tracker.isValid(&inner)) return fail(why, "tracker." + inner);
  if (!detection_noise.isValid(&inner)) return fail(why, "detection_noise." + inner);
  return true;
}

TimingStats TimingStats::of(std::vector<double> values) {
  TimingStats s;
  s.count = static_cast<int>(values.size());
  if (values.empty()) return s;
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  s.median = n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
  const std::size_t i95 = static_cast<std::size_t>(std::ceil(0.95 * n)) - 1;
  s.p95 = values[std::min(i95, n - 1)];
  s.max = values.back();
  return s;
}

ClosedLoop::ClosedLoop(core::Track track, core::QuadrotorParams quadrotor,
                       core::PinholeCamera camera, ClosedLoopOptions options)
    : track_(std::move(track)),
      quadrotor_(std::move(quadrotor)),
      camera_(std::move(camera)),
      options_(std::move(options)) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("closed loop options: " + why);
  if (!quadrotor_.isValid(&why)) throw std::invalid_argument("quadrotor: " + why);
  if (!camera_.isValid(&why)) throw std::invalid_argument("camera: " + why);
  if (track_.gates.empty() || track_.sequence.empty())
    throw std::invalid_argument("track: needs gates and a sequence");
}

ClosedLoopSummary ClosedLoop::run(const std::function<void(const std::string&)>& progress) const {
  const auto wall_start = Clock::now();
  const ClosedLoopOptions& o = options_;
  auto say = [&](const std::string& line) {
    if (progress) progress(line);
  };
  auto fmt = [](double v, int digits = 2) {
    std::ostringstream s;
    s << std::fixed << std::setprecision(digits) << v;
    return s.str();
  };

  ClosedLoopSummary S;
  const int num_sequence = static_cast<int>(track_.sequence.size());
  S.gates_total = num_sequence;
  S.min_obstacle_clearance = std::numeric_limits<double>::infinity();

  // --- prior map: gates shifted within prior_uncertainty (seeded). With prior_motion the
  // motion patterns of moving gates and obstacles are prior knowledge and only their offset is
  // tracked; otherwise obstacles are known only by where they are at rest (the WorldTracker
  // learns their motion).
  sim::World world(track_);
  core::Track prior = track_;
  prior.gates = world.priorMap(o.seed);
  if (!o.prior_motion)
    for (core::Obstacle& obstacle : prior.obstacles)
      obstacle.motion = std::make_shared<core::StaticMotion>(obstacle.center);
  for (const core::Gate& g : prior.gates) S.prior_gate_centers.push_back(g.center);
  const core::Track& plan_map = o.known_gates ? track_ : prior;

  // --- global reference over all gates of the map (paper §IV-E "Global Planning").
  std::vector<double> global_gate_times;
  planning::BoundaryState start = planning::BoundaryState::Zero();
  start.col(0) = track_.start_position;
  start.col(1) = track_.start_velocity;
  {
    planning::RacingProblem problem =
        planning::trackProblem(plan_map, start, 0.0, 0, num_sequence + 1, true);
    planning::RacingOptions global_options = o.global;
    if (o.ground_clearance > 0.0) global_options.floor_height = o.ground_clearance;
    if (o.speed_limit > 0.0) global_options.speed_max = o.speed_limit;
    const planning::RacingOptimizer optimizer(quadrotor_, global_options);
    const auto t0 = Clock::now();
    planning::RacingResult global = optimizer.solve(problem);
    S.global_plan_ms = msSince(t0);
    S.global_usable = global.summary.usable;
    S.global_lap = global.summary.total_time;
    S.global_reference = global.trajectory;
    global_gate_times = global.summary.gate_times;
    say("global reference: " + std::string(planning::toString(global.summary.termination)) +
        (global.summary.usable ? ", usable" : ", NOT usable (" + global.summary.message + ")") +
        ", lap " + fmt(global.summary.total_time) + " s, " + fmt(S.global_plan_ms, 0) + " ms");
  }
  planning::ReplannerOptions replanner_options = o.replanner;
  replanner_options.threads = std::min(replanner_options.threads, o.threads);
  // Topologies are paths around the track's obstacles, never around the ground.
  if (track_.obstacles.empty()) replanner_options.topologies = false;
  if (o.stop_at_horizon) replanner_options.racing.free_tail = false;
  if (o.speed_limit > 0.0) replanner_options.racing.speed_max = o.speed_limit;
  if (o.ground_clearance > 0.0) replanner_options.racing.floor_height = o.ground_clearance;
  if (o.obstacle_margin > 0.0) replanner_options.racing.obstacle_margin = o.obstacle_margin;
  // Recreated (forgetting its last plan, so that the next warm start comes from the global
  // reference) whenever a plan it accepted is not flown.
  auto replanner = std::make_unique<LocalPlanner>(quadrotor_, replanner_options);
  // Warm starts of the replans come from the global reference (its gate_times are one per
  // target: sequence positions, then the finish).
  if (!S.global_reference.empty() && S.global_reference.endTime() > 0.0)
    replanner->setReference(S.global_reference, global_gate_times);
  auto forgetLastPlan = [&]() {
    replanner = std::make_unique<LocalPlanner>(quadrotor_, replanner_options);
    if (!S.global_reference.empty() && S.global_reference.endTime() > 0.0)
      replanner->setReference(S.global_reference, global_gate_times);
  };

  // --- modules
  sim::QuadrotorSimOptions sim_options = o.sim;
  sim_options.wind.seed = o.seed * 7919u + 13u;
  sim::QuadrotorState initial;
  initial.p_world = track_.start_position;
  initial.v_world = track_.start_velocity;
  initial.thrust = quadrotor_.mass * quadrotor_.gravity;
  sim::QuadrotorSim quad(quadrotor_, sim_options, initial, 0.0);
  quad.setTrack(&track_);
  control::Mpc mpc(quadrotor_, o.mpc);
  sim::DepthCamera depth_camera(camera_, o.render);
  perception::GateDetector detector(o.detector);
  GateTrackers tracker(prior, o.tracker, o.track_reset_after, o.track_reset_std, o.prior_motion);
  std::mt19937_64 drop_rng(0x9E3779B97F4A7C15ull ^ (static_cast<std::uint64_t>(o.seed) << 20));
  std::uniform_real_distribution<double> unit(0.0, 1.0);

  std::vector<double> replan_ms, detect_ms, render_ms, mpc_ms;
  std::deque<PendingDetections> pending_detections;
  std::optional<PendingPlan> pending_plan;
  std::shared_ptr<const core::PiecewisePolynomial> active;
  std::vector<PlannedGate> planned_gates;
  std::vector<double> planned_time(num_sequence + 1, std::numeric_limits<double>::quiet_NaN());
  double last_detection_available = 0.0;

  const double dt = sim_options.step;
  const long steps_per_mpc = std::max(1L, std::lround(1.0 / (o.mpc_rate * dt)));
  const long max_steps = std::lround(o.timeout / dt);
  const long steps_per_log =
      o.log_rate > 0 ? std::max(1L, std::lround(1.0 / (o.log_rate * dt))) : 0;
  long frame_index = 0;
  double next_replan = 0.0;
  bool replan_triggered = true;

  int next_gate = 0;  // sequence index of the next gate to cross
  bool have_prev_side = false;
  double prev_side = 0.0;
  Eigen::Vector3d prev_p = track_.start_position, prev_c = Eigen::Vector3d::Zero();
  bool finished = false;
  sim::QuadrotorCommand command;
  command.thrust = quadrotor_.mass * quadrotor_.gravity;

  auto currentYaw = [&]() {
    const Eigen::Vector3d x = quad.state().world_q_body * Eigen::Vector3d::UnitX();
    return std::atan2(x.y(), x.x());
  };
  auto estimatedTrack = [&](double t) {
    return o.known_gates ? track_
                         : tracker.predictedTrack(t, o.obstacle_sigmas, o.obstacle_sigma_lookahead,
                                                  o.obstacle_max_inflation);
  };

  std::function<void(double, bool, bool)> replan = [&](double t, bool triggered, bool retry) {
    if (finished) return;
    if (next_gate >= num_sequence && !track_.finish_position) return;
    const double t_next = planned_time[std::min(next_gate, num_sequence)];
    if (active && std::isfinite(t_next) && t_next > t && t_next - t < o.freeze_before_gate) return;
    const double ts = t + o.planning_latency;
    const sim::QuadrotorState& st = quad.state();
    planning::BoundaryState x0;
    // The plan in flight at time tau; past its end, constant velocity from its end state (the
    // polynomial's own extrapolation diverges).
    auto planState = [&](double tau) {
      planning::BoundaryState x = planning::BoundaryState::Zero();
      const double end = active->endTime();
      if (tau <= end) {
        x << active->position(tau), active->velocity(tau), active->acceleration(tau);
      } else {
        x.col(1) = active->velocity(end);
        x.col(0) = active->position(end) + x.col(1) * (tau - end);
      }
      return x;
    };
    if (active && (planState(t).col(0) - st.p_world).norm() < o.replan_from_state_distance) {
      x0 = planState(ts);  // continue the plan in flight (continuous MPC reference)
    } else {
      x0.col(0) = st.p_world + st.v_world * (ts - t);
      x0.col(1) = st.v_world;
      x0.col(2) = active ? Eigen::Vector3d(planState(ts).col(2)) : Eigen::Vector3d::Zero();
    }
    const core::Track estimate = estimatedTrack(t);
    const planning::RacingProblem problem =
        planning::trackProblem(estimate, x0, ts, next_gate, o.replanner.horizon, true);
    if (problem.gates.empty()) return;
    planning::ReplanInput input;
    input.state = x0;
    input.time = ts;
    input.gates = problem.gates;
    input.obstacles = problem.obstacles;
    input.next_sequence_index = next_gate;
    const auto t0 = Clock::now();
    const planning::ReplanOutcome outcome = replanner->replan(input);
    const double ms = msSince(t0);
    replan_ms.push_back(outcome.compute_ms > 0.0 ? outcome.compute_ms : ms);
    ++S.replans;
    S.topologies_tried += static_cast<int>(outcome.candidates.size());
    if (!outcome.accepted) {
      ++S.replans_rejected;
      const std::string reason =
          "t=" + fmt(t) + " gate " + std::to_string(next_gate) + ": " +
          (outcome.reason.empty() ? outcome.best.summary.message : outcome.reason);
      if (S.reject_reasons.size() < 200) S.reject_reasons.push_back(reason);
      say("replan rejected: " + reason);
      return;
    }
    // The rules below keep the plan in flight instead of a slower or detouring new one, but
    // only while the plan in flight is still good on the current estimates: clear of every
    // predicted obstacle (semi-axes + keep_clearance) until it ends, and through the next
    // gate's current prediction within keep_gate_error.
    const bool in_flight_still_good = [&]() {
      if (!active) return false;
      const double end = active->endTime();
      constexpr int kChecks = 60;
      for (int k = 0; k <= kChecks; ++k) {
        const double tau = ts + (end - ts) * k / kChecks;
        const Eigen::Vector3d p = active->position(tau);
        for (const core::Obstacle& ob : estimate.obstacles)
          if (sim::obstacleEllipsoidValue(ob, tau, p, o.keep_clearance) < 1.0) return false;
      }
      for (const PlannedGate& g : planned_gates) {
        if (g.sequence_index != next_gate) continue;
        const core::Gate& gate = estimate.gates[estimate.sequence[g.sequence_index]];
        if ((gate.motion->position(g.time) - active->position(g.time)).norm() > o.keep_gate_error)
          return false;
      }
      return true;
    }();
    // Periodic replans that arrive later than the plan in flight at the farthest gate both
    // cover are not flown (the optimiser can fall into a slower local minimum); replans
    // triggered by moved gate estimates always are.
    const std::vector<double>& new_times = outcome.best.summary.gate_times;
    if (!triggered && in_flight_still_good && o.keep_better_plan > 0.0) {
      for (int j = static_cast<int>(std::min(new_times.size(), input.gates.size())) - 1; j >= 0;
           --j) {
        const int seq = next_gate + j;
        if (seq > num_sequence || !std::isfinite(planned_time[seq])) continue;
        if (new_times[j] > planned_time[seq] + o.keep_better_plan) {
          ++S.replans_kept_previous;
          if (o.verbose)
            say("t=" + fmt(t) + " kept the plan in flight (new one slower: " + fmt(new_times[j]) +
                " > " + fmt(planned_time[seq]) + ")");
          if (o.forget_unflown_plans) {
            forgetLastPlan();
            if (retry) replan(t, triggered, false);
          }
          return;
        }
        break;
      }
    }
    // A plan that reaches the next gate much later than flying straight at the current speed
    // would take is a detour (a loop found by the optimiser around a moving target); keep the
    // plan in flight instead.
    if (in_flight_still_good && o.max_detour_ratio > 0.0 && !new_times.empty()) {
      const double distance = (input.gates[0].center->position(new_times[0]) - x0.col(0)).norm();
      const double straight = distance / std::max(x0.col(1).norm(), o.detour_min_speed);
      if (new_times[0] - ts > std::max(o.max_detour_ratio * straight, straight + 1.0)) {
        ++S.replans_kept_previous;
        if (o.verbose)
          say("t=" + fmt(t) + " kept the plan in flight (detour: " + fmt(new_times[0] - ts) +
              " s to the next gate, straight " + fmt(straight) + " s)");
        if (o.forget_unflown_plans) {
          forgetLastPlan();
          if (retry) replan(t, triggered, false);
        }
        return;
      }
    }
    if (o.verbose) {
      std::string times;
      for (double g : outcome.best.summary.gate_times) times += " " + fmt(g);
      say("t=" + fmt(t) + " plan from gate " + std::to_string(next_gate) + " (" + outcome.reason +
          ", " + fmt(outcome.compute_ms, 1) + " ms): v0 " + fmt(x0.col(1).norm(), 1) +
          " m/s, gate times" + times);
    }
    PendingPlan plan;
    plan.available = t + (o.measured_latency ? ms / 1000.0 : o.planning_latency);
    plan.trajectory = std::make_shared<core::PiecewisePolynomial>(replanner->trajectory());
    pending_plan = plan;
    planned_gates.clear();
    const std::vector<double>& times = outcome.best.summary.gate_times;
    for (std::size_t j = 0; j < times.size() && j < input.gates.size(); ++j) {
      const int seq = next_gate + static_cast<int>(j);
      if (seq <= num_sequence) planned_time[seq] = times[j];
      if (seq < num_sequence)
        planned_gates.push_back({seq, times[j], input.gates[j].center->position(times[j])});
    }
  };

  auto detectFrame = [&](double t) {
    ++S.frames;
    if (o.drop_frames > 0.0 && unit(drop_rng) < o.drop_frames) {
      ++S.frames_dropped;
      return;
    }
    const sim::QuadrotorState& st = quad.state();
    Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
    world_T_body.linear() = st.world_q_body.normalized().toRotationMatrix();
    world_T_body.translation() = st.p_world;
    const Eigen::Isometry3d world_T_camera = sim::worldTCamera(world_T_body, camera_);
    sim::RenderOptions render = o.render;
    render.seed =
        (static_cast<std::uint64_t>(o.seed) << 32) ^ static_cast<std::uint64_t>(frame_index);
    render.threads = o.threads;
    depth_camera.setOptions(render);
    sim::DepthImage image;
    const auto r0 = Clock::now();
    depth_camera.render(world.scene(t), world_T_camera, &image);
    render_ms.push_back(msSince(r0));
    if (frame_observer_) frame_observer_(t, image, world_T_body);
    const perception::DepthFrame frame{image.width, image.height, image.depth.data()};
    const auto d0 = Clock::now();
    const perception::FrameDetections det = detector.detect(frame, camera_, &world_T_camera);
    const double ms = msSince(d0);
    detect_ms.push_back(ms);
    PendingDetections pending;
    pending.capture = t;
    const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
    DetectionFilterOptions filter;
    filter.gate_radius_tolerance = o.gate_radius_tolerance;
    filter.duplicate_distance = o.duplicate_distance;
    FilteredGates gates = filterGateDetections(det.gates, track_, world_T_body, camera_, t, filter,
                                               o.detection_noise);
    pending.gates = std::move(gates.measurements);
    pending.shapes = std::move(gates.shapes);
    for (const perception::ObstacleDetection& ob : det.obstacles) {
      estimation::ObstacleMeasurement m;
      m.center = estimation::cameraToWorldMeasurement(camera_T_world * ob.center, t, world_T_body,
                                                      camera_.body_T_camera, o.detection_noise);
      m.semi_axes = ob.extent.cwiseMax(0.05);
      pending.obstacles.push_back(m);
    }
    const double latency =
        (o.measured_latency ? ms / 1000.0 : o.detection_latency) + o.extra_detection_latency;
    // Results are consumed in capture order.
    pending.available = std::max(last_detection_available, t + latency);
    last_detection_available = pending.available;
    pending_detections.push_back(std::move(pending));
  };

  auto consumeDetections = [&](double t) {
    while (!pending_detections.empty() && pending_detections.front().available <= t + 1e-12) {
      const PendingDetections& d = pending_detections.front();
      tracker.updateGates(d.gates, d.shapes, d.capture);
      tracker.updateObstacles(d.obstacles, o.tracker.obstacle_max_offset);
      pending_detections.pop_front();
      for (const PlannedGate& g : planned_gates) {
        if (g.sequence_index < next_gate) continue;
        const Eigen::Vector3d now =
            tracker.gatePrediction(track_.sequence[g.sequence_index])->position(g.time);
        if ((now - g.position).norm() > o.replan_gate_shift) replan_triggered = true;
      }
    }
  };

  say(std::string("flying ") + (track_.name.empty() ? "track" : track_.name) + ": " +
      std::to_string(num_sequence) + " gates, seed " + std::to_string(o.seed) +
      (o.known_gates ? ", known gates" : ", perception on"));

  long step = 0;
  for (; step <= max_steps; ++step) {
    const double t = step * dt;
    // Perception at camera_rate (frame k at k / camera_rate).
    if (!o.known_gates) {
      while (frame_index / o.camera_rate <= t + 1e-12) {
        detectFrame(t);
        ++frame_index;
      }
      consumeDetections(t);
    }
    // Plans become effective after their latency.
    if (pending_plan && pending_plan->available <= t + 1e-12) {
      active = pending_plan->trajectory;
      mpc.setReference(headingReference(quadrotor_, active, o.heading_lookahead, currentYaw()));
      pending_plan.reset();
    }
    if (replan_triggered || t >= next_replan - 1e-12) {
      const bool triggered = replan_triggered;
      replan_triggered = false;
      next_replan = t + 1.0 / o.replan_rate;
      replan(t, triggered, true);
      if (!active && pending_plan && pending_plan->available <= t + 1e-12) {
        active = pending_plan->trajectory;
        mpc.setReference(headingReference(quadrotor_, active, o.heading_lookahead, currentYaw()));
        pending_plan.reset();
      }
    }
    // Control.
    if (step % steps_per_mpc == 0) {
      const sim::QuadrotorState& st = quad.state();
      if (active) {
        control::ModelState x0;
        x0.p_world = st.p_world;
        x0.v_world = st.v_world;
        x0.world_q_body = st.world_q_body;
        control::ModelInput u;
        const control::MpcSummary ms = mpc.solve(t, x0, &u);
        mpc_ms.push_back(ms.solve_time_ms);
        command.thrust = u.thrust;
        command.body_rate = u.body_rate;
      } else {
        // Hover until the first plan arrives.
        command.thrust = quadrotor_.mass * quadrotor_.gravity;
        command.body_rate = -2.0 * st.omega_body;
      }
    }
    if (steps_per_log > 0 && step % steps_per_log == 0) {
      const sim::QuadrotorState& st = quad.state();
      LogRow row;
      row.t = t;
      row.p = st.p_world;
      row.v = st.v_world;
      row.q = st.world_q_body;
      row.p_ref = active ? active->position(t) : st.p_world;
      row.thrust_cmd = command.thrust;
      row.rate_cmd = command.body_rate;
      row.next_gate = next_gate;
      if (next_gate < num_sequence) {
        const int gi = track_.sequence[next_gate];
        row.next_gate_true = world.gateCenter(gi, t);
        row.next_gate_estimate =
            o.known_gates ? row.next_gate_true : tracker.gatePrediction(gi)->position(t);
      }
      S.log.push_back(row);
    }

    quad.step(command);
    const double t1 = (step + 1) * dt;
    const sim::QuadrotorState& st = quad.state();
    const Eigen::Vector3d& p = st.p_world;
    if (!p.allFinite() || !st.v_world.allFinite() || !std::isfinite(command.thrust)) {
      S.failure = "non-finite state at t=" + fmt(t1, 3);
      break;
    }
    S.max_speed = std::max(S.max_speed, st.v_world.norm());
    for (const core::Obstacle& ob : track_.obstacles) {
      const double e = sim::obstacleEllipsoidValue(ob, t1, p, 0.0);
      S.min_obstacle_clearance = std::min(
          S.min_obstacle_clearance, (std::sqrt(std::max(e, 0.0)) - 1.0) * ob.semi_axes.minCoeff());
    }
    if (!quad.collisions().empty()) {
      S.collisions = quad.collisions();
      const sim::Collision& c = S.collisions.front();
      S.failure = std::string("collision with ") + sim::toString(c.kind) +
                  (c.index >= 0 ? " " + std::to_string(c.index) : "") + " at t=" + fmt(c.t, 3);
      say(S.failure);
      break;
    }
    // Gate passage: sign change of n . (p - c(t)) for the next gate, near the gate.
    if (next_gate < num_sequence) {
      const core::Gate& gate = track_.sequenceGate(next_gate);
      const Eigen::Vector3d c = world.gateCenter(track_.sequence[next_gate], t1);
      const double side = gate.normal().dot(p - c);
      if (have_prev_side && prev_side < 0.0 && side >= 0.0) {
        const double a = -prev_side / (side - prev_side);
        const Eigen::Vector3d offset = (prev_p + a * (p - prev_p)) - (prev_c + a * (c - prev_c));
        if (offset.norm() < o.crossing_zone * gate.extent()) {
          GateCrossing crossing;
          crossing.sequence_index = next_gate;
          crossing.gate_id = gate.id;
          crossing.t = t + a * dt;
          crossing.error = offset.norm();
          crossing.inside = insideOpening(gate, offset);
          S.crossings.push_back(crossing);
          if (crossing.inside) {
            ++S.gates_passed;
          } else {
            S.failure = "missed gate " + gate.id + " (sequence " + std::to_string(next_gate) +
                        ") by " + fmt(crossing.error) + " m";
            say("t=" + fmt(crossing.t) + " " + S.failure);
            break;
          }
          say("t=" + fmt(crossing.t) + " gate " + std::to_string(next_gate + 1) + "/" +
              std::to_string(num_sequence) + " " + gate.id +
              (crossing.inside ? " passed" : " MISSED") + ", error " + fmt(crossing.error, 3) +
              " m, speed " + fmt(st.v_world.norm(), 1) + " m/s");
          ++next_gate;
          have_prev_side = false;
          replan_triggered = true;
          if (next_gate == num_sequence && !track_.finish_position) {
            finished = true;
            S.lap_time = crossing.t;
            break;
          }
          prev_p = p;
          continue;
        }
      }
      prev_side = side;
      prev_c = c;
      have_prev_side = true;
    } else if (track_.finish_position) {
      if ((p - *track_.finish_position).norm() < o.finish_radius) {
        finished = true;
        S.lap_time = t1;
        say("t=" + fmt(t1) + " finish reached");
        break;
      }
    }
    prev_p = p;
  }

  S.sim_time = std::min(step, max_steps) * dt;
  if (!finished && S.failure.empty()) S.failure = "timeout after " + fmt(o.timeout, 1) + " s";
  S.completed = finished && S.failure.empty() && S.gates_passed == num_sequence;
  S.replan_ms = TimingStats::of(replan_ms);
  S.detect_ms = TimingStats::of(detect_ms);
  S.render_ms = TimingStats::of(render_ms);
  S.mpc_ms = TimingStats::of(mpc_ms);
  S.track_resets = tracker.resets();
  S.wall_s = msSince(wall_start) / 1000.0;
  say(std::string(S.completed ? "completed" : "FAILED: " + S.failure) + ", lap " + fmt(S.lap_time) +
      " s, " + std::to_string(S.gates_passed) + "/" + std::to_string(num_sequence) + " gates, " +
      std::to_string(S.replans) + " replans (" + std::to_string(S.replans_rejected) +
      " rejected), wall " + fmt(S.wall_s, 1) + " s");
  return S;
}

// ------------------------------------------------------------------------------------------
// Outputs

void writeLogCsv(const ClosedLoopSummary& summary, const std::string& file) {
  std::ofstream out(file);
  if (!out) throw std::runtime_error(file + ": cannot write");
  out << "t,px,py,pz,vx,vy,vz,qw,qx,qy,qz,ref_px,ref_py,ref_pz,cmd_thrust,cmd_wx,cmd_wy,cmd_wz,"
         "next_gate,gate_est_x,gate_est_y,gate_est_z,gate_true_x,gate_true_y,gate_true_z\n";
  out << std::setprecision(6);
  for (const LogRow& r : summary.log) {
    out << r.t << ',' << r.p.x() << ',' << r.p.y() << ',' << r.p.z() << ',' << r.v.x() << ','
        << r.v.y() << ',' << r.v.z() << ',' << r.q.w() << ',' << r.q.x() << ',' << r.q.y() << ','
        << r.q.z() << ',' << r.p_ref.x() << ',' << r.p_ref.y() << ',' << r.p_ref.z() << ','
        << r.thrust_cmd << ',' << r.rate_cmd.x() << ',' << r.rate_cmd.y() << ',' << r.rate_cmd.z()
        << ',' << r.next_gate << ',' << r.next_gate_estimate.x() << ',' << r.next_gate_estimate.y()
        << ',' << r.next_gate_estimate.z() << ',' << r.next_gate_true.x() << ','
        << r.next_gate_true.y() << ',' << r.next_gate_true.z() << '\n';
  }
}

namespace {
// Jet colour map for s in [0, 1] (blue -> cyan -> yellow -> red), BGR.
cv::Scalar jet(double s) {
  s = std::clamp(s, 0.0, 1.0);
  const double r = std::clamp(1.5 - std::abs(4.0 * s - 3.0), 0.0, 1.0);
  const double g = std::clamp(1.5 - std::abs(4.0 * s - 2.0), 0.0, 1.0);
  const double b = std::clamp(1.5 - std::abs(4.0 * s - 1.0), 0.0, 1.0);
  return cv::Scalar(255 * b, 255 * g, 255 * r);
}
}  // namespace

bool writePlot(const ClosedLoopSummary& summary, const core::Track& track,
               const std::string& file) {
  const int width = 1000, top_height = 900, speed_height = 260;
  cv::Mat image(top_height + speed_height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  // Bounds of everything drawn in the top view.
  Eigen::AlignedBox2d box;
  box.extend(track.start_position.head<2>());
  if (track.finish_position) box.extend(track.finish_position->head<2>());
  for (const core::Gate& g : track.gates) box.extend(g.center.head<2>());
  for (const core::Obstacle& ob : track.obstacles) box.extend(ob.center.head<2>());
  for (const LogRow& r : summary.log) box.extend(r.p.head<2>());
  const double margin = 3.0;
  const Eigen::Vector2d lo = box.min() - Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d span = box.sizes() + Eigen::Vector2d::Constant(2 * margin);
  const double scale = std::min((width - 20) / span.x(), (top_height - 40) / span.y());
  auto px = [&](const Eigen::Vector3d& p) {
    return cv::Point(static_cast<int>(10 + (p.x() - lo.x()) * scale),
                     static_cast<int>(top_height - 10 - (p.y() - lo.y()) * scale));
  };
  // Obstacles: their paths over 10 s and the ellipse at rest.
  for (const core::Obstacle& ob : track.obstacles) {
    std::vector<cv::Point> path;
    for (int k = 0; k <= 200; ++k) path.push_back(px(ob.motion->position(0.05 * k)));
    cv::polylines(image, path, false, cv::Scalar(180, 180, 250), 1, cv::LINE_AA);
    cv::ellipse(image, px(ob.center),
                cv::Size(static_cast<int>(ob.semi_axes.x() * scale),
                         static_cast<int>(ob.semi_axes.y() * scale)),
                -ob.rpy_deg.z(), 0, 360, cv::Scalar(60, 60, 220), cv::FILLED, cv::LINE_AA);
  }
  // Global reference (grey) and the flown reference (green).
  if (!summary.global_reference.empty()) {
    std::vector<cv::Point> path;
    for (const Eigen::Vector3d& p : summary.global_reference.sample(600)) path.push_back(px(p));
    cv::polylines(image, path, false, cv::Scalar(170, 170, 170), 1, cv::LINE_AA);
  }
  {
    std::vector<cv::Point> path;
    for (const LogRow& r : summary.log) path.push_back(px(r.p_ref));
    if (path.size() > 1) cv::polylines(image, path, false, cv::Scalar(0, 160, 0), 1, cv::LINE_AA);
  }
  // Gates: true (black bar across the opening, motion path) and prior (orange cross).
  for (std::size_t i = 0; i < track.gates.size(); ++i) {
    const core::Gate& g = track.gates[i];
    drawGateTopView(&image, g, px);
    if (i < summary.prior_gate_centers.size())
      cv::drawMarker(image, px(summary.prior_gate_centers[i]), cv::Scalar(0, 140, 255),
                     cv::MARKER_TILTED_CROSS, 10, 2);
  }
  // Flown path coloured by speed.
  const double vmax = std::max(1.0, summary.max_speed);
  for (std::size_t k = 1; k < summary.log.size(); ++k)
    cv::line(image, px(summary.log[k - 1].p), px(summary.log[k].p),
             jet(summary.log[k].v.norm() / vmax), 2, cv::LINE_AA);
  cv::circle(image, px(track.start_position), 5, cv::Scalar(0, 150, 0), cv::FILLED);
  if (track.finish_position)
    cv::circle(image, px(*track.finish_position), 5, cv::Scalar(0, 0, 200), cv::FILLED);
  std::ostringstream title;
  title << std::fixed << std::setprecision(2) << (summary.completed ? "completed" : "FAILED")
        << "  lap " << summary.lap_time << " s  gates " << summary.gates_passed << "/"
        << summary.gates_total << "  max speed " << summary.max_speed << " m/s  (colour: speed 0.."
        << vmax << ")";
  cv::putText(image, title.str(), cv::Point(10, 22), cv::FONT_HERSHEY_SIMPLEX, 0.55,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  // Speed over time.
  const int y0 = top_height + 10, y1 = top_height + speed_height - 25;
  const double tmax = summary.log.empty() ? 1.0 : std::max(1.0, summary.log.back().t);
  cv::rectangle(image, cv::Point(50, y0), cv::Point(width - 10, y1), cv::Scalar(0, 0, 0), 1);
  auto sp = [&](double t, double v) {
    return cv::Point(static_cast<int>(50 + t / tmax * (width - 60)),
                     static_cast<int>(y1 - v / vmax * (y1 - y0)));
  };
  for (std::size_t k = 1; k < summary.log.size(); ++k)
    cv::line(image, sp(summary.log[k - 1].t, summary.log[k - 1].v.norm()),
             sp(summary.log[k].t, summary.log[k].v.norm()), cv::Scalar(200, 60, 0), 1, cv::LINE_AA);
  for (const GateCrossing& c : summary.crossings)
    cv::line(image, sp(c.t, 0), sp(c.t, vmax), cv::Scalar(200, 200, 200), 1);
  std::ostringstream axes;
  axes << std::fixed << std::setprecision(1) << "speed (0.." << vmax << " m/s) over t (0.." << tmax
       << " s); grey lines: gate crossings";
  cv::putText(image, axes.str(), cv::Point(50, top_height + speed_height - 6),
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  try {
    return cv::imwrite(file, image);
  } catch (const cv::Exception&) {
    return false;
  }
}

}  // namespace racer::apps
