#include "racer/link/sitl.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "racer/core/status.h"
#include "racer/link/flight_link.h"

namespace racer::link {
namespace {

std::string fixed(double v, int digits = 3) { return core::formatFixed(v, digits); }

sim::QuadrotorState startState(const core::Track& track, const core::QuadrotorParams& q) {
  sim::QuadrotorState initial;
  initial.p_world = track.start_position;
  initial.thrust = q.mass * q.gravity;
  return initial;
}

SimVehicleOptions vehicleOptions(const SitlOptions& o) {
  SimVehicleOptions v = o.vehicle;
  v.sim = o.sim.quadrotor;
  v.sim.wind.seed = o.sim.seed * 7919u + 13u;  // as harness::ClosedLoop
  return v;
}

}  // namespace

void FrameChannel::publish(datasets::DepthImage image) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (closed_) return;
    if (slot_) ++replaced_;
    slot_ = std::move(image);
    ++published_;
  }
  ready_.notify_all();
}

void FrameChannel::close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
  }
  ready_.notify_all();
}

datasets::LiveDevice::Grab FrameChannel::grab(double timeout_s, datasets::DepthImage* image) {
  std::unique_lock<std::mutex> lock(mutex_);
  const bool woke = ready_.wait_for(lock, std::chrono::duration<double>(timeout_s),
                                    [&] { return slot_.has_value() || closed_; });
  if (slot_) {
    *image = std::move(*slot_);
    slot_.reset();
    return Grab::kFrame;
  }
  return woke && closed_ ? Grab::kEnd : Grab::kTimeout;
}

std::int64_t FrameChannel::published() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return published_;
}

std::int64_t FrameChannel::replaced() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return replaced_;
}

bool SitlOptions::isValid(std::string* why) const {
  std::string inner;
  if (!sim.isValid(&inner)) return core::fail(why, "sim." + inner);
  if (!scoring.isValid(&inner)) return core::fail(why, "scoring." + inner);
  if (!vehicle.isValid(&inner)) return core::fail(why, "vehicle." + inner);
  if (link_wait_ms < 0 || link_wait_ms > 10) return core::fail(why, "link_wait_ms: must be 0..10");
  return true;
}

SitlVehicle::SitlVehicle(core::Track track, const core::QuadrotorParams& quadrotor,
                         const core::PinholeCamera& camera, SitlOptions options,
                         Transport& transport, FrameChannel& frames)
    : track_(std::move(track)),
      quadrotor_(quadrotor),
      camera_(camera),
      options_(std::move(options)),
      transport_(transport),
      frames_(frames),
      world_(track_),
      vehicle_(transport_, quadrotor_, vehicleOptions(options_), startState(track_, quadrotor_),
               0.0),
      checker_(quadrotor_, options_.sim.quadrotor, startState(track_, quadrotor_), 0.0),
      scoring_(track_, options_.scoring.crossing_zone) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("sitl options: " + why);
  if (track_.gates.empty() || track_.sequence.empty())
    throw std::invalid_argument("track: needs gates and a sequence");
  checker_.setTrack(&track_);
  if (options_.sim.odometry.enabled) {
    // Seeded as harness::ClosedLoop's, observed on the vehicle's time (sim time).
    odometry_error_ = std::make_unique<sim::OdometryErrorModel>(
        options_.sim.odometry, 0x51ED270B27ull * (options_.sim.seed + 1ull), quadrotor_.mass,
        quadrotor_.gravity);
    vehicle_.setOdometryModel([this](const OdometrySample& truth) {
      const double t = vehicle_.sim().time();
      odometry_error_->observe(t, vehicle_.sim().state());
      const core::QuadrotorState x = odometry_error_->estimate(t);
      OdometrySample s = truth;
      s.p_world = x.p_world;
      s.v_world = x.v_world;
      s.world_q_body = x.world_q_body;
      s.omega_body = x.omega_body;
      return s;
    });
  }
  harness::RunSummary& s = result_.summary;
  s.gates_total = static_cast<int>(track_.sequence.size());
  s.min_obstacle_clearance = std::numeric_limits<double>::infinity();
}

SitlVehicle::~SitlVehicle() { stop(); }

void SitlVehicle::start() {
  t0_steady_ = SteadyClock().now();
  vehicle_thread_ = std::thread([this] { vehicleLoop(); });
  camera_thread_ = std::thread([this] { cameraLoop(); });
}

void SitlVehicle::stop() {
  stop_ = true;
  snapshot_ready_.notify_all();
  if (vehicle_thread_.joinable()) vehicle_thread_.join();
  if (camera_thread_.joinable()) camera_thread_.join();
  frames_.close();
}

void SitlVehicle::vehicleLoop() {
  const SteadyClock clock;
  const core::Stopwatch wall;
  const double log_period = options_.sim.log_rate > 0 ? 1.0 / options_.sim.log_rate : 0.0;
  double previous = clock.now();
  while (!stop_.load()) {
    vehicle_.update(clock.now() - t0_steady_, options_.link_wait_ms);
    const double now = clock.now();
    if (result_.raced && !finished_) result_.loop_gap_ms.push_back((now - previous) * 1e3);
    previous = now;
    const sim::QuadrotorState& state = vehicle_.sim().state();
    if (odometry_error_) odometry_error_->observe(vehicle_.sim().time(), state);
    if (!result_.raced && vehicle_.armed() && vehicle_.offboard()) {
      result_.raced = true;
      result_.race_start = t0_steady_ + vehicle_.sim().time();
    }
    if (!result_.raced || finished_) continue;
    const double t_world = t0_steady_ + vehicle_.sim().time() - result_.race_start;
    latest_t_world_ = t_world;
    const double period = 1.0 / options_.sim.camera_rate;
    if (t_world >= next_capture_ * period - 1e-12) {
      const long due = static_cast<long>(std::floor(t_world / period + 1e-9));
      captures_missed_ += std::max(0L, due - next_capture_);
      unqueued_.push_back({due, t_world, result_.race_start + t_world, state});
      next_capture_ = due + 1;
    }
    if (!unqueued_.empty()) {
      // Never wait for the camera thread (below us in priority: preempted while holding the
      // lock it would stall the vehicle and its odometry); the next iteration queues instead.
      std::unique_lock<std::mutex> lock(snapshot_mutex_, std::try_to_lock);
      if (lock.owns_lock()) {
        captures_.insert(captures_.end(), unqueued_.begin(), unqueued_.end());
        unqueued_.clear();
        lock.unlock();
        snapshot_ready_.notify_all();
      }
    }
    if (log_period > 0.0 && t_world >= log_index_ * log_period) {
      logRow(t_world, state);
      log_index_ = static_cast<long>(std::floor(t_world / log_period)) + 1;
    }
    if (!vehicle_.offboard() || !vehicle_.armed()) {
      endLap(now, "the vehicle left offboard at t=" + fixed(t_world));
      continue;
    }
    if (!score(t_world, state)) endLap(now, result_.summary.failure);
    if (t_world > options_.sim.timeout && !finished_)
      endLap(now, "timeout after " + fixed(options_.sim.timeout, 1) + " s");
  }
  result_.summary.wall_s = wall.ms() / 1000.0;
  if (odometry_error_) {
    result_.summary.odometry_drift = odometry_error_->positionDrift();
    result_.summary.odometry_yaw_drift = odometry_error_->yawDrift();
    result_.summary.distance_flown = odometry_error_->distanceFlown();
  }
  result_.vehicle = vehicle_.stats();
}

void SitlVehicle::endLap(double now_steady, const std::string& failure) {
  if (finished_) return;
  finished_ = true;
  harness::RunSummary& s = result_.summary;
  if (s.failure.empty()) s.failure = failure;
  s.completed = s.failure.empty() && s.gates_passed == s.gates_total;
  s.sim_time = now_steady - result_.race_start;
  lap_ended_at_ = now_steady;
  lap_ended_ = true;
}

void SitlVehicle::logRow(double t_world, const sim::QuadrotorState& state) {
  harness::LogRow row;
  row.t = t_world;
  row.p_world = state.p_world;
  row.v_world = state.v_world;
  row.world_q_body = state.world_q_body;
  row.p_ref_world = state.p_world;  // the flight side's reference is merged in by the caller
  if (vehicle_.setpoint()) row.command = *vehicle_.setpoint();
  row.next_gate = scoring_.next();
  if (!scoring_.sequenceDone())
    row.next_gate_true = world_.gateCenter(track_.sequence[scoring_.next()], t_world);
  result_.summary.log.push_back(row);
}

// Scoring on the truth as harness::ClosedLoop does; false when the lap ends (sets the result).
bool SitlVehicle::score(double t, const sim::QuadrotorState& st) {
  harness::RunSummary& S = result_.summary;
  const Eigen::Vector3d& p = st.p_world;
  if (!p.allFinite() || !st.v_world.allFinite()) {
    S.failure = "non-finite state at t=" + fixed(t);
    return false;
  }
  S.max_speed = std::max(S.max_speed, st.v_world.norm());
  for (const core::Obstacle& ob : track_.obstacles) {
    const double e = ob.ellipsoidValue(t, p);
    S.min_obstacle_clearance = std::min(
        S.min_obstacle_clearance, (std::sqrt(std::max(e, 0.0)) - 1.0) * ob.semi_axes.minCoeff());
  }
  checker_.setState(st, t);
  const std::vector<sim::Collision> contacts = checker_.checkCollisions();
  if (!contacts.empty()) {
    S.collisions = contacts;
    const sim::Collision& c = contacts.front();
    S.failure = std::string("collision with ") + sim::toString(c.kind) +
                (c.index >= 0 ? " " + std::to_string(c.index) : "") + " at t=" + fixed(t);
    return false;
  }
  if (scoring_.sequenceDone()) {
    if (track_.finish_position &&
        (p - *track_.finish_position).norm() < options_.scoring.finish_radius) {
      S.lap_time = t;
      return false;
    }
    return true;
  }
  const int seq = scoring_.next();
  const core::Gate& gate = track_.sequenceGate(seq);
  const auto event = scoring_.update(t, p, world_.gateCenter(track_.sequence[seq], t));
  if (!event) return true;
  harness::GateCrossing crossing;
  crossing.sequence_index = seq;
  crossing.gate_id = gate.id;
  crossing.t = event->t;
  crossing.error = event->offset.norm();
  crossing.inside = runtime::insideOpening(gate, event->offset);
  S.crossings.push_back(crossing);
  if (!crossing.inside) {
    S.failure = "missed gate " + gate.id + " (sequence " + std::to_string(seq) + ") by " +
                fixed(crossing.error) + " m";
    return false;
  }
  ++S.gates_passed;
  if (scoring_.sequenceDone() && !track_.finish_position) {
    S.lap_time = crossing.t;
    return false;
  }
  return true;
}

void SitlVehicle::cameraLoop() {
  // The renderer is the part that may fall behind (frames then arrive late or, past
  // kMaxFrameLag, are dropped and counted): at the compute threads' priority, below the vehicle
  // and flight threads, so that it does not starve the link. Render workers inherit it.
  (void)lowerThreadPriority(kComputeNice);
  sim::DepthCamera depth_camera(camera_, options_.sim.render);
  sim::DepthImage image;
  while (!stop_.load()) {
    Snapshot shot;
    {
      std::unique_lock<std::mutex> lock(snapshot_mutex_);
      snapshot_ready_.wait_for(lock, std::chrono::milliseconds(50),
                               [&] { return stop_.load() || !captures_.empty(); });
      if (stop_.load()) break;
      if (captures_.empty()) continue;
      shot = captures_.front();
      captures_.pop_front();
    }
    if (lap_ended_.load()) break;
    if (latest_t_world_.load() - shot.t_world > kMaxFrameLag) {
      ++result_.frames_late;  // a camera that cannot keep up
      continue;
    }
    sim::RenderOptions render = options_.sim.render;
    render.seed = (static_cast<std::uint64_t>(options_.sim.seed) << 32) ^
                  static_cast<std::uint64_t>(shot.index);  // as harness::ClosedLoop
    render.threads = options_.sim.threads;
    depth_camera.setOptions(render);
    const core::Stopwatch watch;
    depth_camera.render(world_.scene(shot.t_world),
                        sim::worldTCamera(shot.state.worldTBody(), camera_), &image);
    render_ms_.push_back(watch.ms());
    datasets::DepthImage out;
    out.t = shot.t_steady;  // capture time on the flight side's clock
    out.depth_m = cv::Mat(image.height, image.width, CV_32FC1);
    std::memcpy(out.depth_m.ptr<float>(), image.depth.data(), image.depth.size() * sizeof(float));
    out.origin = "sitl frame " + std::to_string(shot.index);
    frames_.publish(std::move(out));
    ++result_.frames_rendered;
  }
}

SitlResult SitlVehicle::result() const {
  SitlResult r = result_;
  r.frames_late += captures_missed_.load();
  r.summary.render_ms = core::TimingStats::of(render_ms_);
  r.summary.frames = static_cast<int>(r.frames_rendered + r.frames_late);
  r.frames_replaced = frames_.replaced();
  return r;
}

}  // namespace racer::link
