#include "racer/harness/closed_loop.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <iomanip>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>

#include "racer/runtime/gate_progress.h"
#include "racer/runtime/sources.h"
#include "racer/sim/world.h"

namespace racer::harness {
namespace {

using core::formatFixed;

// The pose estimate the flight software gets in simulation. Today the simulator's state: the
// place where an odometry error model plugs in.
// The drone's pose estimate: the true state through the odometry error model (drift, noise,
// latency); with the model disabled, the true state itself (an ablation).
class SimulatedOdometry final : public runtime::OdometrySource {
 public:
  SimulatedOdometry(const sim::QuadrotorSim& quad, const sim::OdometryErrorOptions& options,
                    std::uint64_t seed, const core::QuadrotorParams& quadrotor)
      : quad_(quad), model_(options, seed, quadrotor.mass, quadrotor.gravity) {}
  /// Feeds the simulator's state at t (once per simulator step, before estimate(t)).
  void observe(double t) { model_.observe(t, quad_.state()); }
  std::optional<core::QuadrotorState> estimate(double t) override { return model_.estimate(t); }
  const sim::OdometryErrorModel& model() const { return model_; }

 private:
  const sim::QuadrotorSim& quad_;
  sim::OdometryErrorModel model_;
};

// The simulated quadrotor's command input: held between controller updates.
class HeldCommand final : public runtime::CommandSink {
 public:
  explicit HeldCommand(const core::ThrustRateCommand& initial) : command_(initial) {}
  void send(double, const core::ThrustRateCommand& command) override { command_ = command; }
  const core::ThrustRateCommand& command() const { return command_; }

 private:
  core::ThrustRateCommand command_;
};

// Detections on their way to the pipeline (detection latency on the simulated clock).
struct PendingBatch {
  double available = 0.0;
  runtime::MeasurementBatch batch;
};

}  // namespace

bool SimOptions::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!positive(camera_rate)) return core::fail(why, "camera_rate: must be > 0");
  if (!positive(mpc_rate)) return core::fail(why, "mpc_rate: must be > 0");
  if (!non_negative(detection_latency)) return core::fail(why, "detection_latency: must be >= 0");
  if (!non_negative(planning_latency)) return core::fail(why, "planning_latency: must be >= 0");
  if (!non_negative(extra_detection_latency))
    return core::fail(why, "extra_detection_latency: must be >= 0");
  if (!(drop_frames >= 0.0 && drop_frames < 1.0))
    return core::fail(why, "drop_frames: must be in [0, 1)");
  if (!positive(timeout)) return core::fail(why, "timeout: must be > 0");
  if (!non_negative(log_rate)) return core::fail(why, "log_rate: must be >= 0");
  if (threads < 1) return core::fail(why, "threads: must be >= 1");
  std::string inner;
  if (!quadrotor.isValid(&inner)) return core::fail(why, "quadrotor." + inner);
  if (!render.isValid(&inner)) return core::fail(why, "render." + inner);
  if (!odometry.isValid(&inner)) return core::fail(why, "odometry." + inner);
  if (1.0 / mpc_rate < quadrotor.step)
    return core::fail(why, "mpc_rate: the MPC period must be at least one simulator step");
  return true;
}

bool ScoringOptions::isValid(std::string* why) const {
  if (!(std::isfinite(crossing_zone) && crossing_zone > 0.0))
    return core::fail(why, "crossing_zone: must be > 0");
  if (!(std::isfinite(finish_radius) && finish_radius > 0.0))
    return core::fail(why, "finish_radius: must be > 0");
  if (prediction_horizons.size() > 16) return core::fail(why, "prediction_horizons: at most 16");
  for (double h : prediction_horizons)
    if (!(std::isfinite(h) && h > 0.0 && h <= 60.0))
      return core::fail(why, "prediction_horizons: each must be in (0, 60] s");
  if (!(std::isfinite(obstacle_match_distance) && obstacle_match_distance > 0.0))
    return core::fail(why, "obstacle_match_distance: must be > 0");
  return true;
}

bool ClosedLoopOptions::isValid(std::string* why) const {
  std::string inner;
  if (!sim.isValid(&inner)) return core::fail(why, "sim." + inner);
  if (!scoring.isValid(&inner)) return core::fail(why, "scoring." + inner);
  if (!pipeline.isValid(&inner)) return core::fail(why, "pipeline." + inner);
  if (!controller.isValid(&inner)) return core::fail(why, "controller." + inner);
  return true;
}

core::Track priorMap(const core::Track& truth, std::uint32_t seed, bool prior_motion) {
  core::Track prior = truth;
  prior.gates = sim::World(truth).priorMap(seed);
  if (prior_motion) return prior;
  // What an organiser publishes: that a gate or obstacle moves and bounds on its speed and
  // excursion, not the pattern (type, axis, period, phase).
  for (std::size_t i = 0; i < prior.gates.size(); ++i) {
    core::Gate& gate = prior.gates[i];
    if (truth.gates[i].isMoving())
      gate.motion_bound = core::sampleMotionBound(*truth.gates[i].motion, truth.gates[i].center);
    gate.motion = std::make_shared<core::StaticMotion>(gate.center);
  }
  for (std::size_t k = 0; k < prior.obstacles.size(); ++k) {
    core::Obstacle& obstacle = prior.obstacles[k];
    if (obstacle.isMoving())
      obstacle.motion_bound = core::sampleMotionBound(*obstacle.motion, obstacle.center);
    obstacle.motion = std::make_shared<core::StaticMotion>(obstacle.center);
  }
  return prior;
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

namespace {

// One run: the simulated world, the flight software and the scoring, advanced step by step.
class Flight {
 public:
  Flight(const core::Track& track, const core::QuadrotorParams& quadrotor,
         const core::PinholeCamera& camera, const ClosedLoopOptions& options,
         const ClosedLoop::FrameObserver& observer,
         const std::function<void(const std::string&)>& progress, bool verbose)
      : track_(track),
        quadrotor_(quadrotor),
        camera_(camera),
        faults_(options.sim.fault_mix ? drawFaultMix(options.sim.seed) : FaultProfile{}),
        o_(withFaults(options.sim, faults_)),
        options_(options),
        observer_(observer),
        progress_(progress),
        world_(track),
        prior_(priorMap(track, o_.seed, options.pipeline.tracking.prior_motion)),
        pipeline_(o_.known_gates ? track : prior_, quadrotor, camera, pipelineOptions(),
                  withPlannerFailures(
                      runtime::simulatedExecutor(o_.planning_latency, o_.measured_latency),
                      faults_.planner_failure_rate, faults_.stream_seed)),
        quad_(quadrotor, quadrotorOptions(), initialState(), 0.0),
        controller_(quadrotor, options.controller),
        depth_camera_(camera, o_.render),
        drop_rng_(0x9E3779B97F4A7C15ull ^ (static_cast<std::uint64_t>(o_.seed) << 20)),
        scoring_(track, options.scoring.crossing_zone),
        actuators_(hoverCommand()),
        odometry_(quad_, odometryOptions(o_), 0x51ED270B27ull * (o_.seed + 1ull), quadrotor),
        objects_(movingObjects(track)),
        scorer_(objectIds(track, objects_), options.scoring.prediction_horizons),
        fault_rng_(faults_.stream_seed ^ 0xC1A7E5ull) {
    quad_.setTrack(&track_);
    pipeline_.setLog(progress_, verbose);
    S_.gates_total = static_cast<int>(track_.sequence.size());
    S_.faults = faults_;
    S_.min_obstacle_clearance = std::numeric_limits<double>::infinity();
    for (const core::Gate& g : prior_.gates) S_.prior_gate_centers.push_back(g.center);
  }

  RunSummary run() {
    const core::Stopwatch wall;
    planning::BoundaryState start = planning::BoundaryState::Zero();
    start.col(0) = track_.start_position;
    start.col(1) = track_.start_velocity;
    pipeline_.planGlobal(start, 0.0);
    say(std::string("flying ") + (track_.name.empty() ? "track" : track_.name) + ": " +
        std::to_string(S_.gates_total) + " gates, seed " + std::to_string(o_.seed) +
        (o_.known_gates ? ", known gates (ablation)" : ", perception on"));
    const double dt = quad_.options().step;
    const long max_steps = static_cast<long>(std::min(o_.timeout / dt, 1e12));
    long step = 0;
    for (; step <= max_steps; ++step) {
      if (!advance(step, dt)) break;
    }
    // Detections still on their way when the run ended reach the tracks (final estimates).
    for (const PendingBatch& p : pending_) integrate(p.batch);
    S_.sim_time = std::min(step, max_steps) * dt;
    if (!finished_ && S_.failure.empty())
      S_.failure = "timeout after " + formatFixed(o_.timeout, 1) + " s";
    S_.completed = finished_ && S_.failure.empty() && S_.gates_passed == S_.gates_total;
    summarise();
    S_.wall_s = wall.ms() / 1000.0;
    say(std::string(S_.completed ? "completed" : "FAILED: " + S_.failure) + ", lap " +
        formatFixed(S_.lap_time) + " s, " + std::to_string(S_.gates_passed) + "/" +
        std::to_string(S_.gates_total) + " gates, " + std::to_string(S_.replans) + " replans (" +
        std::to_string(S_.replans_rejected) + " rejected), wall " + formatFixed(S_.wall_s, 1) +
        " s");
    return std::move(S_);
  }

 private:
  static SimOptions withFaults(SimOptions sim, const FaultProfile& f) {
    if (!sim.fault_mix) return sim;
    sim.drop_frames = f.drop_frames;
    sim.extra_detection_latency = f.extra_detection_latency;
    sim.odometry.jump_time = f.jump_time;
    sim.odometry.jump_offset = f.jump_offset;
    return sim;
  }
  runtime::PipelineOptions pipelineOptions() const {
    runtime::PipelineOptions p = options_.pipeline;
    p.threads = o_.threads;
    p.plan_ahead = o_.planning_latency;
    p.track_map = !o_.known_gates;
    return p;
  }
  // Known gates hand the planner the true map in the world frame, and nothing is seen that
  // could correct a drift: that ablation flies on the true state.
  static sim::OdometryErrorOptions odometryOptions(const SimOptions& sim) {
    sim::OdometryErrorOptions o = sim.odometry;
    if (sim.known_gates) o.enabled = false;
    return o;
  }
  sim::QuadrotorSimOptions quadrotorOptions() const {
    sim::QuadrotorSimOptions q = o_.quadrotor;
    q.wind.seed = o_.seed * 7919u + 13u;
    return q;
  }
  core::QuadrotorState initialState() const {
    core::QuadrotorState initial;
    initial.p_world = track_.start_position;
    initial.v_world = track_.start_velocity;
    initial.thrust = quadrotor_.mass * quadrotor_.gravity;
    return initial;
  }
  core::ThrustRateCommand hoverCommand() const {
    core::ThrustRateCommand hover;
    hover.thrust = quadrotor_.mass * quadrotor_.gravity;
    return hover;
  }
  void say(const std::string& line) const {
    if (progress_) progress_(line);
  }

  // One simulator step from t = step dt; false when the run ends.
  bool advance(long step, double dt) {
    const double t = step * dt;
    clock_.set(t);
    odometry_.observe(t);
    if (!o_.known_gates) {
      while (frame_index_ / o_.camera_rate <= t + 1e-12) {
        captureFrame(t);
        ++frame_index_;
      }
      while (!pending_.empty() && pending_.front().available <= t + 1e-12) {
        integrate(pending_.front().batch);
        recordPredictions(t, pending_.front().batch);
        pending_.pop_front();
      }
    }
    scorer_.score(t, [&](int object) { return trueInOdometry(object, t); });
    const core::QuadrotorState estimate = *odometry_.estimate(clock_.now());
    if (pipeline_.update(t, estimate)) {
      controller_.setPlan(pipeline_.plan(), runtime::yawOf(estimate.world_q_body));
      recordPlan(t);
    }
    const long steps_per_mpc = std::max(1L, std::lround(1.0 / (o_.mpc_rate * dt)));
    if (step % steps_per_mpc == 0) {
      double ms = 0.0;
      actuators_.send(t, controller_.command(t, estimate, &ms));
      if (controller_.hasPlan()) mpc_ms_.push_back(ms);
    }
    const long steps_per_log =
        o_.log_rate > 0 ? std::max(1L, std::lround(1.0 / (o_.log_rate * dt))) : 0;
    if (steps_per_log > 0 && step % steps_per_log == 0) logRow(t);
    quad_.step(actuators_.command());
    return score((step + 1) * dt);
  }

  void captureFrame(double t) {
    ++S_.frames;
    if (o_.drop_frames > 0.0 && unit_(drop_rng_) < o_.drop_frames) {
      ++S_.frames_dropped;
      return;
    }
    const Eigen::Isometry3d world_T_truth = quad_.state().worldTBody();  // renders at the truth
    sim::RenderOptions render = o_.render;
    render.seed =
        (static_cast<std::uint64_t>(o_.seed) << 32) ^ static_cast<std::uint64_t>(frame_index_);
    render.threads = o_.threads;
    depth_camera_.setOptions(render);
    sim::DepthImage image;
    const core::Stopwatch render_watch;
    depth_camera_.render(world_.scene(t), sim::worldTCamera(world_T_truth, camera_), &image);
    render_ms_.push_back(render_watch.ms());
    // Perception places detections with the pose estimate, never the truth.
    const Eigen::Isometry3d world_T_body = odometry_.estimate(t)->worldTBody();
    PendingBatch p;
    p.batch = pipeline_.perceive({image.width, image.height, image.depth.data(), t}, world_T_body);
    if (faults_.false_gate_rate > 0.0 && unit_(fault_rng_) < faults_.false_gate_rate)
      p.batch.gates.push_back(falseGateDetection(fault_rng_, t, world_T_body, camera_,
                                                 options_.pipeline.perception.detection_noise));
    if (observer_) observer_(image, t, world_T_truth, p.batch);
    const double latency =
        (o_.measured_latency ? p.batch.detect_ms / 1000.0 : o_.detection_latency) +
        o_.extra_detection_latency;
    p.available = std::max(last_available_, t + latency);  // consumed in capture order
    last_available_ = p.available;
    pending_.push_back(std::move(p));
  }

  // Moving gates and obstacles of the truth, in that order (the objects whose predictions are
  // scored): gate index (>= 0) or -(obstacle index + 1).
  static std::vector<int> movingObjects(const core::Track& track) {
    std::vector<int> objects;
    for (std::size_t g = 0; g < track.gates.size(); ++g)
      if (track.gates[g].isMoving()) objects.push_back(static_cast<int>(g));
    for (std::size_t k = 0; k < track.obstacles.size(); ++k)
      if (track.obstacles[k].isMoving()) objects.push_back(-static_cast<int>(k) - 1);
    return objects;
  }
  static std::vector<std::string> objectIds(const core::Track& track,
                                            const std::vector<int>& objects) {
    std::vector<std::string> ids;
    for (int index : objects)
      ids.push_back(index >= 0 ? track.gates[index].id : track.obstacles[-index - 1].id);
    return ids;
  }
  Eigen::Vector3d trueInOdometry(int object, double t) const {
    const int index = objects_[object];
    const Eigen::Vector3d p_world =
        index >= 0 ? world_.gateCenter(index, t) : track_.obstacles[-index - 1].motion->position(t);
    return odometry_.model().toOdometryFrame(p_world);
  }
  // After a batch reached the tracks at t: the predictions of the moving objects it detected.
  void recordPredictions(double t, const runtime::MeasurementBatch& batch) {
    core::Track estimated;
    bool have_estimate = false;
    for (std::size_t object = 0; object < objects_.size(); ++object) {
      const int index = objects_[object];
      if (index >= 0) {
        if (std::find(last_assignment_.begin(), last_assignment_.end(), index) !=
            last_assignment_.end())
          scorer_.record(t, static_cast<int>(object), pipeline_.gatePrediction(index));
        continue;
      }
      const int k = -index - 1;
      const Eigen::Vector3d p_odom = trueInOdometry(static_cast<int>(object), batch.t);
      bool seen = false;
      for (const estimation::ObstacleMeasurement& m : batch.obstacles)
        seen = seen ||
               (m.center.position_world - p_odom).norm() < options_.scoring.obstacle_match_distance;
      if (!seen) continue;
      if (!have_estimate) estimated = pipeline_.estimatedTrack(t), have_estimate = true;
      if (k < static_cast<int>(estimated.obstacles.size()))
        scorer_.record(t, static_cast<int>(object), estimated.obstacles[k].motion);
    }
  }

  void integrate(const runtime::MeasurementBatch& batch) {
    last_assignment_ = pipeline_.integrate(batch);
    last_capture_ = batch.t;
    for (std::size_t i = 0; i < batch.gates_world.size(); ++i)
      if (batch.gate_used[i])
        S_.detections.push_back(
            {batch.t, batch.gates_world[i].center, batch.gates_world[i].radius});
  }

  void recordPlan(double t) {
    constexpr int kPlanSamples = 40;
    const core::PiecewisePolynomial& plan = *pipeline_.plan();
    PlanRecord record;
    record.t = t;
    const double t0 = std::max(t, plan.startTime()), t1 = std::max(t0, plan.endTime());
    for (int k = 0; k <= kPlanSamples; ++k)
      record.points.push_back(plan.position(t0 + (t1 - t0) * k / kPlanSamples));
    S_.plans.push_back(std::move(record));
  }

  void logRow(double t) {
    const core::QuadrotorState& st = quad_.state();
    LogRow row;
    row.t = t;
    row.p_world = st.p_world;
    row.v_world = st.v_world;
    row.world_q_body = st.world_q_body;
    row.p_ref_world =
        pipeline_.plan() ? Eigen::Vector3d(pipeline_.plan()->position(t)) : st.p_world;
    row.command = actuators_.command();
    row.next_gate = scoring_.next();
    if (!scoring_.sequenceDone()) {
      const int gi = track_.sequence[scoring_.next()];
      row.next_gate_true = world_.gateCenter(gi, t);
      row.next_gate_estimate = pipeline_.gatePrediction(gi)->position(t);
    }
    S_.log.push_back(row);
  }

  // Scoring on the truth after the step to t1; false when the run ends.
  bool score(double t1) {
    const core::QuadrotorState& st = quad_.state();
    const Eigen::Vector3d& p = st.p_world;
    if (!p.allFinite() || !st.v_world.allFinite() || !std::isfinite(actuators_.command().thrust)) {
      S_.failure = "non-finite state at t=" + formatFixed(t1, 3);
      return false;
    }
    S_.max_speed = std::max(S_.max_speed, st.v_world.norm());
    for (const core::Obstacle& ob : track_.obstacles) {
      const double e = ob.ellipsoidValue(t1, p);
      S_.min_obstacle_clearance = std::min(
          S_.min_obstacle_clearance, (std::sqrt(std::max(e, 0.0)) - 1.0) * ob.semi_axes.minCoeff());
    }
    if (!quad_.collisions().empty()) {
      S_.collisions = quad_.collisions();
      const sim::Collision& c = S_.collisions.front();
      S_.failure = std::string("collision with ") + sim::toString(c.kind) +
                   (c.index >= 0 ? " " + std::to_string(c.index) : "") +
                   " at t=" + formatFixed(c.t, 3);
      say(S_.failure);
      return false;
    }
    if (!pipeline_.safeStop().empty()) {
      // Stopping: the run ends once the drone is at rest (or after kStopTimeout) without a
      // collision.
      constexpr double kRestSpeed = 0.3, kStopTimeout = 5.0;  // m/s, s
      if (safe_stop_t_ < 0.0) safe_stop_t_ = t1;
      if (st.v_world.norm() < kRestSpeed || t1 - safe_stop_t_ > kStopTimeout) {
        S_.failure = pipeline_.safeStop();
        S_.safe_stop = true;
        return false;
      }
    }
    if (scoring_.sequenceDone()) {
      if (track_.finish_position &&
          (p - *track_.finish_position).norm() < options_.scoring.finish_radius) {
        finished_ = true;
        S_.lap_time = t1;
        say("t=" + formatFixed(t1) + " finish reached");
        return false;
      }
      return true;
    }
    const int seq = scoring_.next();
    const core::Gate& gate = track_.sequenceGate(seq);
    const auto event = scoring_.update(t1, p, world_.gateCenter(track_.sequence[seq], t1));
    if (!event) return true;
    GateCrossing crossing;
    crossing.sequence_index = seq;
    crossing.gate_id = gate.id;
    crossing.t = event->t;
    crossing.error = event->offset.norm();
    crossing.inside = runtime::insideOpening(gate, event->offset);
    S_.crossings.push_back(crossing);
    if (!crossing.inside) {
      S_.failure = "missed gate " + gate.id + " (sequence " + std::to_string(seq) + ") by " +
                   formatFixed(crossing.error) + " m";
      say("t=" + formatFixed(crossing.t) + " " + S_.failure);
      return false;
    }
    ++S_.gates_passed;
    say("t=" + formatFixed(crossing.t) + " gate " + std::to_string(seq + 1) + "/" +
        std::to_string(S_.gates_total) + " " + gate.id + " passed, error " +
        formatFixed(crossing.error, 3) + " m, speed " + formatFixed(st.v_world.norm(), 1) + " m/s");
    if (scoring_.sequenceDone() && !track_.finish_position) {
      finished_ = true;
      S_.lap_time = crossing.t;
      return false;
    }
    return true;
  }

  void summarise() {
    const runtime::PipelineStats& ps = pipeline_.stats();
    S_.replan_ms = core::TimingStats::of(ps.replan_ms);
    S_.detect_ms = core::TimingStats::of(ps.detect_ms);
    S_.render_ms = core::TimingStats::of(render_ms_);
    S_.mpc_ms = core::TimingStats::of(mpc_ms_);
    S_.replans = ps.replans;
    S_.replans_rejected = ps.replans_rejected;
    S_.replans_kept_previous = ps.replans_kept_previous;
    S_.replans_rescued = ps.replans_rescued;
    S_.reject_reasons = ps.reject_reasons;
    S_.topologies_tried = ps.topologies_tried;
    S_.global_plan_ms = ps.global_plan_ms;
    S_.global_lap = ps.global_lap;
    S_.global_usable = ps.global_usable;
    S_.global_reference = ps.global_reference;
    S_.track_resets = pipeline_.tracks() ? pipeline_.tracks()->resets() : 0;
    S_.prediction_errors = scorer_.results();
    S_.odometry_drift = odometry_.model().positionDrift();
    S_.odometry_yaw_drift = odometry_.model().yawDrift();
    S_.distance_flown = odometry_.model().distanceFlown();
    S_.final_estimate_time = std::max(last_capture_, 0.0);
    for (std::size_t g = 0; g < track_.gates.size(); ++g)
      S_.final_gate_estimates.push_back(
          pipeline_.gatePrediction(static_cast<int>(g))->position(S_.final_estimate_time));
  }

  const core::Track& track_;
  const core::QuadrotorParams& quadrotor_;
  const core::PinholeCamera& camera_;
  const FaultProfile faults_;
  const SimOptions o_;  // options.sim with the faults applied
  const ClosedLoopOptions& options_;
  const ClosedLoop::FrameObserver& observer_;
  const std::function<void(const std::string&)>& progress_;
  const sim::World world_;
  const core::Track prior_;  // what the drone is given
  runtime::Pipeline pipeline_;
  sim::QuadrotorSim quad_;
  runtime::Controller controller_;
  sim::DepthCamera depth_camera_;
  std::mt19937_64 drop_rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
  runtime::GateProgress scoring_;
  HeldCommand actuators_;
  SimulatedOdometry odometry_;
  const std::vector<int> objects_;  // scorer object -> gate index or -(obstacle index + 1)
  PredictionScorer scorer_;
  std::vector<int> last_assignment_;  // gate of each measurement of the last integrated batch
  runtime::SimulatedClock clock_;
  RunSummary S_;
  std::vector<double> render_ms_, mpc_ms_;
  std::deque<PendingBatch> pending_;
  double last_available_ = 0.0, last_capture_ = -1.0;
  long frame_index_ = 0;
  bool finished_ = false;
  std::mt19937_64 fault_rng_;  // false detections
  double safe_stop_t_ = -1.0;
};

}  // namespace

RunSummary ClosedLoop::run(const std::function<void(const std::string&)>& progress,
                           bool verbose) const {
  Flight flight(track_, quadrotor_, camera_, options_, frame_observer_, progress, verbose);
  return flight.run();
}

}  // namespace racer::harness
