#include "racer/harness/closed_loop.h"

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

std::string fmt(double v, int digits = 2) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

// The pose estimate the flight software gets in simulation. Today the simulator's state: the
// place where an odometry error model plugs in.
class SimulatedOdometry final : public runtime::OdometrySource {
 public:
  explicit SimulatedOdometry(const sim::QuadrotorSim& quad) : quad_(quad) {}
  std::optional<core::QuadrotorState> estimate(double) override { return quad_.state(); }

 private:
  const sim::QuadrotorSim& quad_;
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
  if (1.0 / mpc_rate < quadrotor.step)
    return core::fail(why, "mpc_rate: the MPC period must be at least one simulator step");
  return true;
}

bool ScoringOptions::isValid(std::string* why) const {
  if (!(std::isfinite(crossing_zone) && crossing_zone > 0.0))
    return core::fail(why, "crossing_zone: must be > 0");
  if (!(std::isfinite(finish_radius) && finish_radius > 0.0))
    return core::fail(why, "finish_radius: must be > 0");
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
  if (!prior_motion)
    for (core::Obstacle& obstacle : prior.obstacles)
      obstacle.motion = std::make_shared<core::StaticMotion>(obstacle.center);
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

RunSummary ClosedLoop::run(const std::function<void(const std::string&)>& progress,
                           bool verbose) const {
  const core::Stopwatch wall;
  const SimOptions& o = options_.sim;
  auto say = [&](const std::string& line) {
    if (progress) progress(line);
  };
  RunSummary S;
  const int num_sequence = static_cast<int>(track_.sequence.size());
  S.gates_total = num_sequence;
  S.min_obstacle_clearance = std::numeric_limits<double>::infinity();

  // --- what the drone is given: the prior map (or, in the ablation, the truth).
  const sim::World world(track_);
  const core::Track prior = priorMap(track_, o.seed, options_.pipeline.tracking.prior_motion);
  for (const core::Gate& g : prior.gates) S.prior_gate_centers.push_back(g.center);
  runtime::PipelineOptions pipeline_options = options_.pipeline;
  pipeline_options.threads = o.threads;
  pipeline_options.plan_ahead = o.planning_latency;
  pipeline_options.track_map = !o.known_gates;
  runtime::Pipeline pipeline(o.known_gates ? track_ : prior, quadrotor_, camera_, pipeline_options,
                             runtime::simulatedExecutor(o.planning_latency, o.measured_latency));
  pipeline.setLog(say, verbose);
  planning::BoundaryState start = planning::BoundaryState::Zero();
  start.col(0) = track_.start_position;
  start.col(1) = track_.start_velocity;
  pipeline.planGlobal(start, 0.0);

  // --- the simulated world
  sim::QuadrotorSimOptions sim_options = o.quadrotor;
  sim_options.wind.seed = o.seed * 7919u + 13u;
  core::QuadrotorState initial;
  initial.p_world = track_.start_position;
  initial.v_world = track_.start_velocity;
  initial.thrust = quadrotor_.mass * quadrotor_.gravity;
  sim::QuadrotorSim quad(quadrotor_, sim_options, initial, 0.0);
  quad.setTrack(&track_);
  runtime::Controller controller(quadrotor_, options_.controller);
  sim::DepthCamera depth_camera(camera_, o.render);
  std::mt19937_64 drop_rng(0x9E3779B97F4A7C15ull ^ (static_cast<std::uint64_t>(o.seed) << 20));
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  runtime::GateProgress scoring(track_, options_.scoring.crossing_zone);

  std::vector<double> render_ms, mpc_ms;
  std::deque<PendingBatch> pending;
  double last_available = 0.0;
  double last_capture = -1.0;
  const double dt = sim_options.step;
  const long steps_per_mpc = std::max(1L, std::lround(1.0 / (o.mpc_rate * dt)));
  const long max_steps = static_cast<long>(std::min(o.timeout / dt, 1e12));
  const long steps_per_log =
      o.log_rate > 0 ? std::max(1L, std::lround(1.0 / (o.log_rate * dt))) : 0;
  long frame_index = 0;
  bool finished = false;
  core::ThrustRateCommand hover;
  hover.thrust = quadrotor_.mass * quadrotor_.gravity;
  HeldCommand actuators(hover);
  SimulatedOdometry odometry(quad);
  runtime::SimulatedClock clock;

  auto integrateBatch = [&](const runtime::MeasurementBatch& batch) {
    pipeline.integrate(batch);
    last_capture = batch.t;
  };
  auto captureFrame = [&](double t) {
    ++S.frames;
    if (o.drop_frames > 0.0 && unit(drop_rng) < o.drop_frames) {
      ++S.frames_dropped;
      return;
    }
    const Eigen::Isometry3d world_T_truth = quad.state().worldTBody();  // renders at the truth
    sim::RenderOptions render = o.render;
    render.seed =
        (static_cast<std::uint64_t>(o.seed) << 32) ^ static_cast<std::uint64_t>(frame_index);
    render.threads = o.threads;
    depth_camera.setOptions(render);
    sim::DepthImage image;
    const core::Stopwatch render_watch;
    depth_camera.render(world.scene(t), sim::worldTCamera(world_T_truth, camera_), &image);
    render_ms.push_back(render_watch.ms());
    // Perception places detections with the pose estimate, never the truth.
    const Eigen::Isometry3d world_T_body = odometry.estimate(t)->worldTBody();
    PendingBatch p;
    p.batch = pipeline.perceive({image.width, image.height, image.depth.data(), t}, world_T_body);
    if (frame_observer_) frame_observer_(image, t, world_T_truth, p.batch);
    const double latency = (o.measured_latency ? p.batch.detect_ms / 1000.0 : o.detection_latency) +
                           o.extra_detection_latency;
    p.available = std::max(last_available, t + latency);  // consumed in capture order
    last_available = p.available;
    pending.push_back(std::move(p));
  };

  say(std::string("flying ") + (track_.name.empty() ? "track" : track_.name) + ": " +
      std::to_string(num_sequence) + " gates, seed " + std::to_string(o.seed) +
      (o.known_gates ? ", known gates" : ", perception on"));

  long step = 0;
  for (; step <= max_steps; ++step) {
    const double t = step * dt;
    clock.set(t);
    if (!o.known_gates) {
      while (frame_index / o.camera_rate <= t + 1e-12) {
        captureFrame(t);
        ++frame_index;
      }
      while (!pending.empty() && pending.front().available <= t + 1e-12) {
        integrateBatch(pending.front().batch);
        pending.pop_front();
      }
    }
    const core::QuadrotorState estimate = *odometry.estimate(clock.now());
    if (pipeline.update(t, estimate))
      controller.setPlan(pipeline.plan(), runtime::yawOf(estimate.world_q_body));
    if (step % steps_per_mpc == 0) {
      double ms = 0.0;
      actuators.send(t, controller.command(t, estimate, &ms));
      if (controller.hasPlan()) mpc_ms.push_back(ms);
    }
    const core::ThrustRateCommand& command = actuators.command();
    if (steps_per_log > 0 && step % steps_per_log == 0) {
      const sim::QuadrotorState& st = quad.state();
      LogRow row;
      row.t = t;
      row.p_world = st.p_world;
      row.v_world = st.v_world;
      row.world_q_body = st.world_q_body;
      row.p_ref_world =
          pipeline.plan() ? Eigen::Vector3d(pipeline.plan()->position(t)) : st.p_world;
      row.command = command;
      row.next_gate = scoring.next();
      if (scoring.next() < num_sequence) {
        const int gi = track_.sequence[scoring.next()];
        row.next_gate_true = world.gateCenter(gi, t);
        row.next_gate_estimate = pipeline.gatePrediction(gi)->position(t);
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
      const double e = ob.ellipsoidValue(t1, p);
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
    // Scoring on the truth: passage of the next gate's plane.
    if (!scoring.sequenceDone()) {
      const int seq = scoring.next();
      const core::Gate& gate = track_.sequenceGate(seq);
      const auto event = scoring.update(t1, p, world.gateCenter(track_.sequence[seq], t1));
      if (!event) continue;
      GateCrossing crossing;
      crossing.sequence_index = seq;
      crossing.gate_id = gate.id;
      crossing.t = event->t;
      crossing.error = event->offset.norm();
      crossing.inside = runtime::insideOpening(gate, event->offset);
      S.crossings.push_back(crossing);
      if (!crossing.inside) {
        S.failure = "missed gate " + gate.id + " (sequence " + std::to_string(seq) + ") by " +
                    fmt(crossing.error) + " m";
        say("t=" + fmt(crossing.t) + " " + S.failure);
        break;
      }
      ++S.gates_passed;
      say("t=" + fmt(crossing.t) + " gate " + std::to_string(seq + 1) + "/" +
          std::to_string(num_sequence) + " " + gate.id + " passed, error " +
          fmt(crossing.error, 3) + " m, speed " + fmt(st.v_world.norm(), 1) + " m/s");
      if (scoring.sequenceDone() && !track_.finish_position) {
        finished = true;
        S.lap_time = crossing.t;
        break;
      }
    } else if (track_.finish_position &&
               (p - *track_.finish_position).norm() < options_.scoring.finish_radius) {
      finished = true;
      S.lap_time = t1;
      say("t=" + fmt(t1) + " finish reached");
      break;
    }
  }
  // Detections still on their way when the run ended reach the tracks (final estimates).
  for (const PendingBatch& p : pending) integrateBatch(p.batch);

  S.sim_time = std::min(step, max_steps) * dt;
  if (!finished && S.failure.empty()) S.failure = "timeout after " + fmt(o.timeout, 1) + " s";
  S.completed = finished && S.failure.empty() && S.gates_passed == num_sequence;
  const runtime::PipelineStats& ps = pipeline.stats();
  S.replan_ms = core::TimingStats::of(ps.replan_ms);
  S.detect_ms = core::TimingStats::of(ps.detect_ms);
  S.render_ms = core::TimingStats::of(render_ms);
  S.mpc_ms = core::TimingStats::of(mpc_ms);
  S.replans = ps.replans;
  S.replans_rejected = ps.replans_rejected;
  S.replans_kept_previous = ps.replans_kept_previous;
  S.reject_reasons = ps.reject_reasons;
  S.topologies_tried = ps.topologies_tried;
  S.global_plan_ms = ps.global_plan_ms;
  S.global_lap = ps.global_lap;
  S.global_usable = ps.global_usable;
  S.global_reference = ps.global_reference;
  S.track_resets = pipeline.tracks() ? pipeline.tracks()->resets() : 0;
  S.final_estimate_time = std::max(last_capture, 0.0);
  for (std::size_t g = 0; g < track_.gates.size(); ++g)
    S.final_gate_estimates.push_back(
        pipeline.gatePrediction(static_cast<int>(g))->position(S.final_estimate_time));
  S.wall_s = wall.ms() / 1000.0;
  say(std::string(S.completed ? "completed" : "FAILED: " + S.failure) + ", lap " + fmt(S.lap_time) +
      " s, " + std::to_string(S.gates_passed) + "/" + std::to_string(num_sequence) + " gates, " +
      std::to_string(S.replans) + " replans (" + std::to_string(S.replans_rejected) +
      " rejected), wall " + fmt(S.wall_s, 1) + " s");
  return S;
}

}  // namespace racer::harness
