#include "racer/link/flight_link.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <exception>
#include <stdexcept>
#include <thread>

#include "racer/core/status.h"

namespace racer::link {
namespace {

std::string fixed(double v, int digits = 3) {
  char buffer[48];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, v);
  return buffer;
}

// A constant-position plan from t0 (the MPC holds p_world): after an odometry jump and
// without a map. Degree-5 coefficients like the planner's pieces (constant term only).
// Hold a point from t0: a brake from rest (runtime::brakeToHover) is just the hold.
std::shared_ptr<const core::PiecewisePolynomial> holdPlan(const Eigen::Vector3d& p_world,
                                                          double t0) {
  constexpr double kUnusedDeceleration = 1.0;  // m/s^2; nothing to brake from rest
  return runtime::brakeToHover(p_world, Eigen::Vector3d::Zero(), t0, kUnusedDeceleration);
}

bool accepted(const std::optional<CommandAck>& ack) {
  return ack && ack->result == kMavResultAccepted;
}

// A device whose stream ends once `stop` is set (the frame loop ends with the session).
class StoppableDevice final : public datasets::LiveDevice {
 public:
  StoppableDevice(datasets::LiveDevice& device, const std::atomic<bool>& stop)
      : device_(device), stop_(stop) {}
  Grab grab(double timeout_s, datasets::DepthImage* image) override {
    if (stop_.load()) return Grab::kEnd;
    const Grab got = device_.grab(timeout_s, image);
    return stop_.load() ? Grab::kEnd : got;
  }
  const core::PinholeCamera& camera() const override { return device_.camera(); }
  std::string name() const override { return device_.name(); }
  std::int64_t driverDrops() const override { return device_.driverDrops(); }
  bool scheduled() const override { return device_.scheduled(); }

 private:
  datasets::LiveDevice& device_;
  const std::atomic<bool>& stop_;
};

}  // namespace

double steadySeconds(datasets::LiveClock::time_point time) {
  return std::chrono::duration<double>(time.time_since_epoch()).count();
}

double SteadyClock::now() const { return steadySeconds(datasets::LiveClock::now()); }

std::optional<core::QuadrotorState> MavlinkOdometry::estimate(double t) {
  const std::optional<OdometrySample>& s = client_.latestOdometry();
  if (!s || client_.odometryAge(t) > max_age_) return std::nullopt;
  // Propagated over its age (at 200 Hz, up to 5 ms plus receive slices and scheduling) at
  // constant velocity and body rate, so the MPC starts from now rather than from the arrival.
  const double age = std::clamp(client_.odometryAge(t), 0.0, max_age_);
  core::QuadrotorState x;
  x.p_world = s->p_world + s->v_world * age;
  x.v_world = s->v_world;
  const Eigen::Vector3d rotation = s->omega_body * age;
  const double angle = rotation.norm();
  x.world_q_body =
      angle > 0.0
          ? (s->world_q_body * Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation / angle)))
                .normalized()
          : s->world_q_body;
  x.omega_body = s->omega_body;
  return x;
}

void MavlinkCommandSink::send(double t, const core::ThrustRateCommand& command) {
  if (client_.sendBodyRateThrust(command.body_rate, command.thrust, t)) {
    ++sent_;
    send_times_.push_back(t);
  } else {
    ++failed_;
  }
}

bool FlightOptions::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  constexpr double kMinSetpointRate = 50.0;  // Hz: PX4 offboard needs a steady stream (> 2 Hz)
  if (!(std::isfinite(control_rate) && control_rate >= kMinSetpointRate))
    return core::fail(why, "control_rate: must be >= 50 Hz");
  if (!(std::isfinite(offboard_after) && offboard_after >= 0.0))
    return core::fail(why, "offboard_after: must be >= 0 s");
  if (!positive(command_retry)) return core::fail(why, "command_retry: must be > 0 s");
  if (!positive(start_timeout)) return core::fail(why, "start_timeout: must be > 0 s");
  if (!positive(timeout)) return core::fail(why, "timeout: must be > 0 s");
  if (!positive(finish_radius)) return core::fail(why, "finish_radius: must be > 0 m");
  if (!positive(history)) return core::fail(why, "history: must be > 0 s");
  if (!positive(max_pose_gap)) return core::fail(why, "max_pose_gap: must be > 0 s");
  std::string inner;
  if (!link.isValid(&inner)) return core::fail(why, "link." + inner);
  if (!controller.isValid(&inner)) return core::fail(why, "controller." + inner);
  if (!pipeline.isValid(&inner)) return core::fail(why, "pipeline." + inner);
  return true;
}

const char* toString(FlightPhase phase) {
  switch (phase) {
    case FlightPhase::kConnecting:
      return "connecting";
    case FlightPhase::kStarting:
      return "starting";
    case FlightPhase::kRacing:
      return "racing";
    case FlightPhase::kFinished:
      return "finished";
    case FlightPhase::kFailsafe:
      return "failsafe";
    case FlightPhase::kTimeout:
      return "timeout";
  }
  return "unknown";
}

FlightSession::FlightSession(Transport& transport, const core::QuadrotorParams& quadrotor,
                             const core::PinholeCamera& camera, std::optional<core::Track> map,
                             FlightOptions options, const runtime::ExecutorFactory& make_executor)
    : quadrotor_(quadrotor),
      options_(std::move(options)),
      client_(transport, quadrotor_, options_.link),
      odometry_(client_, options_.link.odometry_timeout),
      sink_(client_),
      controller_(quadrotor_, options_.controller),
      map_(std::move(map)) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("flight options: " + why);
  if (map_ && (map_->gates.empty() || map_->sequence.empty())) map_.reset();
  if (map_)
    pipeline_ = std::make_unique<runtime::Pipeline>(*map_, quadrotor_, camera, options_.pipeline,
                                                    make_executor);
  else
    perception_ = std::make_unique<runtime::PerceptionStage>(camera, core::Track{},
                                                             options_.pipeline.perception);
}

FlightSession::~FlightSession() = default;

void FlightSession::setLog(std::function<void(const std::string&)> log, bool verbose) {
  log_ = std::move(log);
  verbose_ = verbose;
  if (pipeline_) pipeline_->setLog(log_, verbose);
}

void FlightSession::say(const std::string& line) const {
  if (log_) log_(line);
}

bool FlightSession::ended() const {
  const FlightPhase p = phase_.load();
  return p == FlightPhase::kFinished || p == FlightPhase::kFailsafe || p == FlightPhase::kTimeout;
}

void FlightSession::poll(double now, int wait_ms) {
  client_.poll(now, wait_ms);
  recordOdometry();
}

void FlightSession::recordOdometry() {
  const std::optional<OdometrySample>& s = client_.latestOdometry();
  if (!s || s->t_receive <= last_history_t_) return;
  last_history_t_ = s->t_receive;
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  world_T_body.linear() = s->world_q_body.normalized().toRotationMatrix();
  world_T_body.translation() = s->p_world;
  unrecorded_.emplace_back(s->t_receive, world_T_body);
  // Never wait for the frame thread (it runs at a lower priority and may be preempted while
  // holding the lock: the control loop would wait with it); the samples go in next time.
  std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return;
  for (const auto& sample : unrecorded_) history_.push_back(sample);
  unrecorded_.clear();
  while (!history_.empty() && history_.front().first < s->t_receive - options_.history)
    history_.pop_front();
}

std::optional<Eigen::Isometry3d> FlightSession::poseAt(double t) const {
  // Caller holds mutex_. Linear in position, slerp in attitude between the bracketing samples.
  if (history_.empty()) return std::nullopt;
  const auto after = std::lower_bound(
      history_.begin(), history_.end(), t,
      [](const std::pair<double, Eigen::Isometry3d>& s, double value) { return s.first < value; });
  if (after == history_.end()) {
    const auto& last = history_.back();
    if (t - last.first > options_.max_pose_gap) return std::nullopt;
    return last.second;
  }
  if (after == history_.begin()) {
    if (after->first - t > options_.max_pose_gap) return std::nullopt;
    return after->second;
  }
  const auto before = std::prev(after);
  const double span = after->first - before->first;
  if (span > 2.0 * options_.max_pose_gap) return std::nullopt;
  const double a = span > 0.0 ? (t - before->first) / span : 0.0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = (1.0 - a) * before->second.translation() + a * after->second.translation();
  const Eigen::Quaterniond q0(before->second.linear()), q1(after->second.linear());
  T.linear() = q0.slerp(a, q1).toRotationMatrix();
  return T;
}

void FlightSession::perceive(const core::DepthImageView& frame) {
  std::lock_guard<std::mutex> perceiving(perceive_mutex_);
  if (ended()) return;
  if (!racing_.load() || frame.t < race_start_.load()) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++result_.frames_before_start;
    return;
  }
  std::optional<Eigen::Isometry3d> world_T_body;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    world_T_body = poseAt(frame.t);
    if (!world_T_body) {
      ++result_.frames_without_pose;
      return;
    }
  }
  core::DepthImageView view = frame;
  view.t = frame.t - race_start_.load();  // race time, the pipeline's clock
  runtime::MeasurementBatch batch = pipeline_ ? pipeline_->perceive(view, *world_T_body)
                                              : perception_->process(view, *world_T_body);
  std::lock_guard<std::mutex> lock(mutex_);
  ++result_.frames_perceived;
  pending_.push_back(std::move(batch));
}

FlightPhase FlightSession::tick(double now) {
  if (ended()) return phase_.load();
  if (!t_begin_) t_begin_ = now;
  last_tick_ = now;
  switch (phase_.load()) {
    case FlightPhase::kConnecting:
      connect(now);
      break;
    case FlightPhase::kStarting:
      start(now);
      break;
    case FlightPhase::kRacing:
      race(now);
      break;
    default:
      break;
  }
  return phase_.load();
}

void FlightSession::connect(double now) {
  const bool heard =
      client_.autopilotKnown() && client_.heartbeatAge(now) <= options_.link.heartbeat_timeout;
  const std::optional<core::QuadrotorState> estimate = odometry_.estimate(now);
  if (!heard || !estimate) {
    if (now - *t_begin_ > options_.start_timeout) {
      FailsafeStatus status = client_.checkFailsafe(now);
      end(now, FlightPhase::kFailsafe,
          "not connected within " + fixed(options_.start_timeout, 1) +
              " s: " + (status.message.empty() ? "no usable odometry" : status.message));
    }
    return;
  }
  start_p_ = estimate->p_world;
  say("connected to system " + std::to_string(client_.targetSystem()) + " over the link, at " +
      fixed(start_p_.x(), 2) + " " + fixed(start_p_.y(), 2) + " " + fixed(start_p_.z(), 2));
  if (pipeline_) {
    // The global reference before any setpoint streams (it may take a while); race time 0.
    planning::BoundaryState start = planning::BoundaryState::Zero();
    start.col(0) = start_p_;
    pipeline_->planGlobal(start, 0.0);
  }
  phase_ = FlightPhase::kStarting;
}

void FlightSession::start(double now) {
  const FailsafeStatus status = client_.checkFailsafe(now);
  if (status.reason == FailsafeReason::kOdometryJump) client_.acknowledgeOdometryJump();
  if (status.reason == FailsafeReason::kHeartbeatLost ||
      status.reason == FailsafeReason::kOdometryStale) {
    failsafe(now, std::string(toString(status.reason)) + ": " + status.message);
    return;
  }
  const core::QuadrotorState estimate = *odometry_.estimate(now);
  if (!t_stream_start_) t_stream_start_ = now;
  // The first local replan, from the start state at race time 0, is solved while the hover
  // setpoints stream, and we arm once it is back: it is in force at the first racing tick, as in
  // racer simulate (where it arrives after the planning latency), instead of the vehicle hovering
  // at the start for one wall-clock solve. The pipeline's time stays within plan_ahead of 0 (a
  // simulated executor releases the plan then; no other replan is due before 1 / replan_rate),
  // and after half the start timeout we arm without it.
  const double t_plan = std::min(now - *t_stream_start_, options_.pipeline.plan_ahead);
  if (pipeline_ && pipeline_->update(t_plan, estimate))
    controller_.setPlan(pipeline_->plan(), runtime::yawOf(estimate.world_q_body));
  const bool first_plan_back = !pipeline_ || pipeline_->stats().replans > 0 ||
                               now - *t_stream_start_ >= 0.5 * options_.start_timeout;
  sink_.send(now, controller_.command(0.0, estimate));  // hold the plan's start until the race
  const bool arm_ok = accepted(client_.lastAck(kMavCmdComponentArmDisarm));
  const bool mode_ok = accepted(client_.lastAck(kMavCmdDoSetMode));
  if (options_.arm && first_plan_back && now - *t_stream_start_ >= options_.offboard_after) {
    // Arm first, then offboard (PX4 accepts offboard only while setpoints stream).
    if (!arm_ok) {
      if (!t_arm_request_ || now - *t_arm_request_ >= options_.command_retry) {
        client_.requestArm(true, now);
        t_arm_request_ = now;
      }
    } else if (!mode_ok) {
      if (!t_mode_request_ || now - *t_mode_request_ >= options_.command_retry) {
        client_.requestOffboard(now);
        t_mode_request_ = now;
      }
    }
  }
  const bool started =
      options_.arm ? arm_ok && mode_ok : client_.autopilotArmed() && client_.autopilotOffboard();
  if (started) {
    // Race time 0: when the vehicle's acceptance of offboard arrived (it entered offboard then,
    // less the link's latency), not this tick, which is up to one period later.
    const std::optional<double> accepted_at = client_.lastAckTime(kMavCmdDoSetMode);
    race_start_ = options_.arm && accepted_at ? std::min(*accepted_at, now) : now;
    racing_ = true;
    phase_ = FlightPhase::kRacing;
    say("racing: armed, offboard" + std::string(options_.arm ? " (requested)" : " (by the pilot)"));
    return;
  }
  if (now - *t_stream_start_ > options_.offboard_after + options_.start_timeout)
    end(now, FlightPhase::kFailsafe,
        "vehicle not armed in offboard within " + fixed(options_.start_timeout, 1) + " s" +
            (options_.arm ? "" : " (arm and switch to offboard on the transmitter, or --arm)"));
}

void FlightSession::race(double now) {
  const double t = now - race_start_.load();
  const FailsafeStatus status = client_.checkFailsafe(now);
  if (status.reason == FailsafeReason::kHeartbeatLost ||
      status.reason == FailsafeReason::kOdometryStale) {
    failsafe(now, std::string(toString(status.reason)) + ": " + status.message);
    return;
  }
  const std::optional<core::QuadrotorState> maybe = odometry_.estimate(now);
  if (!maybe) {
    failsafe(now, "odometry_stale: no odometry");
    return;
  }
  const core::QuadrotorState& estimate = *maybe;
  const double yaw = runtime::yawOf(estimate.world_q_body);
  if (status.reason == FailsafeReason::kOdometryJump) {
    // Hover at the new estimate; the next replan starts from it (far from the plan in flight).
    ++result_.odometry_jumps;
    client_.acknowledgeOdometryJump();
    controller_.setPlan(holdPlan(estimate.p_world, t), yaw);
    say("t=" + fixed(t) + " " + status.message + ": hover and replan");
  }
  if (!controller_.hasPlan() && !pipeline_) controller_.setPlan(holdPlan(start_p_, t), yaw);

  std::deque<runtime::MeasurementBatch> batches;
  {
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);  // else next tick
    if (lock.owns_lock()) batches.swap(pending_);
  }
  for (runtime::MeasurementBatch& batch : batches) {
    if (pipeline_) pipeline_->integrate(batch);
    batch.gates.clear(), batch.obstacles.clear();  // kept for the outputs: raw detections
    result_.batches.push_back(std::move(batch));
  }
  if (pipeline_ && pipeline_->update(t, estimate)) {
    controller_.setPlan(pipeline_->plan(), yaw);
    constexpr int kPlanSamples = 40;
    const core::PiecewisePolynomial& plan = *pipeline_->plan();
    FlightPlanRecord record;
    record.t = t;
    const double t0 = std::max(t, plan.startTime()), t1 = std::max(t0, plan.endTime());
    for (int k = 0; k <= kPlanSamples; ++k)
      record.points.push_back(plan.position(t0 + (t1 - t0) * k / kPlanSamples));
    result_.plans.push_back(std::move(record));
  }
  double ms = 0.0;
  const core::ThrustRateCommand command = controller_.command(t, estimate, &ms);
  sink_.send(now, command);
  result_.mpc_ms.push_back(ms);
  const double age = client_.odometryAge(now);
  result_.odometry_age_ms.push_back(age * 1e3);

  FlightLogRow row;
  row.t = t;
  row.estimate = estimate;
  row.command = command;
  row.odometry_age = age;
  row.p_ref_world = estimate.p_world;
  if (pipeline_) {
    if (pipeline_->plan()) row.p_ref_world = pipeline_->plan()->position(t);
    row.next_gate = pipeline_->nextGate();
    if (row.next_gate < static_cast<int>(map_->sequence.size()))
      row.next_gate_estimate =
          pipeline_->gatePrediction(map_->sequence[row.next_gate])->position(t);
  }
  result_.log.push_back(row);

  if (pipeline_ && options_.end_at_finish) {
    if (pipeline_->done()) {
      end(now, FlightPhase::kFinished, "past the last gate");
      return;
    }
    if (pipeline_->nextGate() >= static_cast<int>(map_->sequence.size()) && map_->finish_position &&
        (estimate.p_world - *map_->finish_position).norm() < options_.finish_radius) {
      end(now, FlightPhase::kFinished, "finish reached");
      return;
    }
  } else if (!pipeline_ && t >= options_.timeout) {
    end(now, FlightPhase::kFinished, "held the start position for " + fixed(t, 1) + " s");
    return;
  }
  if (t > options_.timeout)
    end(now, FlightPhase::kTimeout, "timeout after " + fixed(options_.timeout, 1) + " s");
}

void FlightSession::failsafe(double now, const std::string& reason) {
  // Hover without odometry: level attitude at the last known heading, hover thrust; then land.
  double yaw = 0.0;
  if (client_.latestOdometry()) yaw = runtime::yawOf(client_.latestOdometry()->world_q_body);
  const Eigen::Quaterniond level(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  result_.failsafe_hover_sent =
      client_.sendAttitudeThrust(level, client_.thrustMap().hoverThrust(), now);
  if (result_.failsafe_hover_sent) result_.setpoint_times.push_back(now);
  end(now, FlightPhase::kFailsafe, reason);
}

void FlightSession::abort(double now, const std::string& reason) {
  if (ended()) return;
  if (phase_.load() == FlightPhase::kStarting || phase_.load() == FlightPhase::kRacing) {
    failsafe(now, reason);
    return;
  }
  end(now, FlightPhase::kFailsafe, reason);
}

void FlightSession::finish(double now, const std::string& reason) {
  if (ended()) return;
  if (phase_.load() != FlightPhase::kRacing) return abort(now, reason);
  end(now, FlightPhase::kFinished, reason);
}

void FlightSession::end(double now, FlightPhase phase, const std::string& reason) {
  if (options_.arm && options_.land_at_end && phase_.load() != FlightPhase::kConnecting)
    result_.land_sent = client_.requestLand(now);
  std::lock_guard<std::mutex> perceiving(perceive_mutex_);  // no detection in progress
  const bool raced = racing_.load();
  racing_ = false;
  result_.reason = reason;
  result_.race_start = raced ? race_start_.load() : 0.0;
  result_.race_time = raced ? now - race_start_.load() : 0.0;
  std::vector<double> times = sink_.sendTimes();
  times.insert(times.end(), result_.setpoint_times.begin(), result_.setpoint_times.end());
  result_.setpoint_times = std::move(times);
  if (pipeline_) {
    result_.pipeline = pipeline_->stats();
    for (std::size_t g = 0; g < map_->gates.size(); ++g)
      result_.final_gate_estimates.push_back(
          pipeline_->gatePrediction(static_cast<int>(g))->position(result_.race_time));
  }
  say(std::string(toString(phase)) + ": " + reason);
  std::lock_guard<std::mutex> lock(mutex_);
  result_.phase = phase;
  phase_ = phase;
}

FlightResult FlightSession::result() const {
  std::lock_guard<std::mutex> lock(mutex_);
  FlightResult r = result_;
  r.link = client_.stats();
  return r;
}

bool lowerThreadPriority(int nice) {
  const auto tid = static_cast<id_t>(syscall(SYS_gettid));
  errno = 0;
  const int current = getpriority(PRIO_PROCESS, tid);
  if (errno != 0) return false;
  return setpriority(PRIO_PROCESS, tid, std::min(current + nice, 19)) == 0;
}

runtime::ExecutorFactory flightExecutor() {
  return [](const core::QuadrotorParams& quadrotor, const planning::ReplannerOptions& options) {
    // Built on a short-lived thread at the lower priority: the worker inherits it.
    std::unique_ptr<runtime::PlanExecutor> executor;
    std::exception_ptr error;
    std::thread([&] {
      try {
        (void)lowerThreadPriority(kComputeNice);  // failure: the default priority
        executor = runtime::threadedExecutor()(quadrotor, options);
      } catch (...) {
        error = std::current_exception();
      }
    }).join();
    if (error) std::rethrow_exception(error);
    return executor;
  };
}

namespace {
constexpr double kStalledTick = 0.05;    // s: a control tick this late means the loop stalled
constexpr double kStallCatchUp = 0.005;  // s: receive slices for the link after a stall
}  // namespace

FlightRun runFlight(FlightSession& session, datasets::LiveDevice* device,
                    const FlightRunOptions& options, const FlightStop& stop) {
  const SteadyClock clock;
  FlightRun run;
  std::atomic<bool> frames_stop{false}, frames_failed{false};
  std::string frame_error;
  std::thread frames;
  if (device) {
    frames = std::thread([&] {
      (void)lowerThreadPriority(kComputeNice);  // perception below the control loop
      try {
        StoppableDevice stoppable(*device, frames_stop);
        datasets::LiveLoopOptions loop;
        loop.grab_timeout = options.grab_timeout;
        run.frames = datasets::runLiveLoop(
            stoppable,
            [&](const datasets::LiveFrame& frame, int) {
              const double t = options.device_stamps_steady
                                   ? frame.image.t
                                   : steadySeconds(frame.captured) - options.frame_latency;
              const cv::Mat& depth = frame.image.depth_m;
              session.perceive({depth.cols, depth.rows, depth.ptr<float>(), t});
            },
            loop);
      } catch (const std::exception& e) {
        frame_error = e.what();
        frames_failed = true;
      }
    });
  }
  const double period = 1.0 / session.options().control_rate;
  double next = clock.now();
  while (!session.ended()) {
    if (stop && stop(clock.now())) {
      session.abort(clock.now(), "stopped");
      break;
    }
    if (frames_failed.load()) {
      session.abort(clock.now(), "camera: " + frame_error);
      break;
    }
    // Read the link until the tick is due, in 1 ms slices (odometry receive times stay
    // within 1 ms of the arrival).
    for (double now = clock.now(); now < next; now = clock.now())
      session.poll(now, std::clamp(static_cast<int>(std::ceil((next - now) * 1e3)), 0, 1));
    double now = clock.now();
    session.poll(now, 0);
    if (session.phase() == FlightPhase::kRacing) run.tick_late_ms.push_back((now - next) * 1e3);
    if (now - next > kStalledTick) {
      // This loop did not run for a while (the machine stalled it: in racer sitl the vehicle's
      // loop with it). An autopilot on its own hardware kept streaming, so its odometry is
      // already here; a vehicle that stalled with us gets a few receive slices to catch up
      // before the failsafes judge the odometry's age.
      const double until = now + kStallCatchUp;
      while (now < until && session.client().odometryAge(now) >
                                session.options().link.odometry_timeout - kStallCatchUp) {
        session.poll(now, 1);
        now = clock.now();
      }
    }
    session.tick(now);
    next += period;
    if (next < now) next = now + period;  // fell behind: no burst of catch-up ticks
  }
  frames_stop = true;
  if (frames.joinable()) frames.join();
  run.result = session.result();
  return run;
}

}  // namespace racer::link
