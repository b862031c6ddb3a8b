#include "racer/link/offboard_client.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "racer/link/frames.h"

namespace racer::link {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr std::size_t kReceiveChunk = 2048;
constexpr int kMaxReadsPerPoll = 256;  // bounded: a flooding peer cannot stall the caller

std::string formatSeconds(double s) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3f", s);
  return buffer;
}

}  // namespace

ThrustMap::ThrustMap(const core::QuadrotorParams& params, double hover_throttle)
    : hover_thrust_(params.mass * params.gravity),
      hover_throttle_(hover_throttle > 0.0 ? hover_throttle
                                           : params.mass * params.gravity / params.thrust_max) {}

double ThrustMap::throttleFromThrust(double thrust_n) const {
  return std::clamp(hover_throttle_ * thrust_n / hover_thrust_, 0.0, 1.0);
}

double ThrustMap::thrustFromThrottle(double throttle) const {
  return std::clamp(throttle, 0.0, 1.0) * hover_thrust_ / hover_throttle_;
}

bool OffboardClientOptions::isValid(std::string* why) const {
  auto fail = [&](const char* reason) {
    if (why) *why = reason;
    return false;
  };
  if (system_id == 0) return fail("system_id: must be 1..255");
  if (!(heartbeat_period > 0.0)) return fail("heartbeat_period: must be > 0 s");
  if (!(odometry_timeout > 0.0)) return fail("odometry_timeout: must be > 0 s");
  if (!(heartbeat_timeout > 0.0)) return fail("heartbeat_timeout: must be > 0 s");
  if (!(odometry_jump_bound > 0.0)) return fail("odometry_jump_bound: must be > 0 m");
  if (hover_throttle > 1.0) return fail("hover_throttle: must be <= 1 (or <= 0 to derive it)");
  return true;
}

bool odometryFromMessage(const Odometry& m, OdometrySample* sample) {
  if (m.frame_id != kMavFrameLocalNed && m.frame_id != kMavFrameLocalFrd) return false;
  OdometrySample s;
  s.source = OdometrySample::Source::kOdometry;
  s.time_usec = m.time_usec;
  s.p_world = worldFromNed(Eigen::Vector3d(m.x, m.y, m.z));
  const Eigen::Quaterniond ned_q_frd(m.q[0], m.q[1], m.q[2], m.q[3]);
  if (!(ned_q_frd.norm() > 0.5)) return false;  // NaN or zero quaternion: unusable
  s.world_q_body = worldQFluFromNedQFrd(ned_q_frd);
  const Eigen::Vector3d v(m.vx, m.vy, m.vz);
  if (m.child_frame_id == kMavFrameBodyFrd)
    s.v_world = s.world_q_body * fluFromFrd(v);
  else if (m.child_frame_id == kMavFrameLocalNed || m.child_frame_id == kMavFrameLocalFrd)
    s.v_world = worldFromNed(v);
  else
    return false;
  s.omega_body = fluFromFrd(Eigen::Vector3d(m.rollspeed, m.pitchspeed, m.yawspeed));
  s.reset_counter = m.reset_counter;
  *sample = s;
  return true;
}

Odometry messageFromOdometry(const OdometrySample& s) {
  Odometry m;
  m.time_usec = s.time_usec;
  const Eigen::Vector3d p_ned = nedFromWorld(s.p_world);
  m.x = static_cast<float>(p_ned.x());
  m.y = static_cast<float>(p_ned.y());
  m.z = static_cast<float>(p_ned.z());
  const Eigen::Quaterniond q = nedQFrdFromWorldQFlu(s.world_q_body);
  m.q = {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
         static_cast<float>(q.z())};
  const Eigen::Vector3d v_frd = frdFromFlu(s.world_q_body.conjugate() * s.v_world);
  m.vx = static_cast<float>(v_frd.x());
  m.vy = static_cast<float>(v_frd.y());
  m.vz = static_cast<float>(v_frd.z());
  const Eigen::Vector3d w_frd = frdFromFlu(s.omega_body);
  m.rollspeed = static_cast<float>(w_frd.x());
  m.pitchspeed = static_cast<float>(w_frd.y());
  m.yawspeed = static_cast<float>(w_frd.z());
  // Unknown covariances: NaN in the first element (MAVLink convention).
  m.pose_covariance.fill(0.0f);
  m.velocity_covariance.fill(0.0f);
  m.pose_covariance[0] = std::numeric_limits<float>::quiet_NaN();
  m.velocity_covariance[0] = std::numeric_limits<float>::quiet_NaN();
  m.frame_id = kMavFrameLocalNed;
  m.child_frame_id = kMavFrameBodyFrd;
  m.reset_counter = s.reset_counter;
  return m;
}

const char* toString(FailsafeReason reason) {
  switch (reason) {
    case FailsafeReason::kNone:
      return "none";
    case FailsafeReason::kOdometryStale:
      return "odometry_stale";
    case FailsafeReason::kHeartbeatLost:
      return "heartbeat_lost";
    case FailsafeReason::kOdometryJump:
      return "odometry_jump";
  }
  return "unknown";
}

OffboardClient::OffboardClient(Transport& transport, const core::QuadrotorParams& params,
                               const OffboardClientOptions& options)
    : transport_(transport), options_(options), thrust_map_(params, options.hover_throttle) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("OffboardClientOptions." + why);
  if (!params.isValid(&why)) throw std::invalid_argument("QuadrotorParams." + why);
  target_system_ = options.target_system;
}

std::uint32_t OffboardClient::bootMs(double now_s) const {
  const double since = t_start_ ? now_s - *t_start_ : 0.0;
  return static_cast<std::uint32_t>(std::max(0.0, since) * 1000.0);
}

int OffboardClient::poll(double now_s, int wait_ms) {
  if (!t_start_) t_start_ = now_s;
  std::uint8_t buffer[kReceiveChunk];
  int handled = 0;
  for (int i = 0; i < kMaxReadsPerPoll; ++i) {
    const long n = transport_.receive(buffer, sizeof buffer, i == 0 ? wait_ms : 0);
    if (n <= 0) break;
    frames_.clear();
    parser_.push(buffer, static_cast<std::size_t>(n), &frames_);
    if (transport_.packetized()) parser_.endOfPacket(&frames_);
    for (const Frame& frame : frames_) {
      handle(frame, now_s);
      ++handled;
    }
  }
  if (!last_heartbeat_sent_ || now_s - *last_heartbeat_sent_ >= options_.heartbeat_period) {
    Heartbeat hb;
    hb.type = kMavTypeOnboardController;
    hb.autopilot = kMavAutopilotInvalid;  // not an autopilot
    hb.system_status = kMavStateActive;
    // Heartbeats go out even before the autopilot is known (UDP: once a peer is known).
    if (sendMessage(hb)) {
      ++stats_.heartbeats_sent;
      last_heartbeat_sent_ = now_s;
    }
  }
  return handled;
}

void OffboardClient::handle(const Frame& frame, double now_s) {
  if (frame.msgid == Heartbeat::kId) {
    Heartbeat hb;
    decodeMessage(frame, &hb);
    // Only an autopilot's heartbeat counts (not GCS or other companions).
    if (hb.autopilot == kMavAutopilotInvalid) return;
    if (target_system_ == 0 && frame.compid == options_.target_component)
      target_system_ = frame.sysid;
    if (frame.sysid != target_system_ || frame.compid != options_.target_component) {
      ++stats_.foreign_frames;
      return;
    }
    autopilot_heartbeat_ = hb;
    if (last_heartbeat_received_) heartbeat_interval_ = now_s - *last_heartbeat_received_;
    last_heartbeat_received_ = now_s;
    ++stats_.heartbeats_received;
    return;
  }
  if (target_system_ == 0 || frame.sysid != target_system_) {
    ++stats_.foreign_frames;
    return;
  }
  switch (frame.msgid) {
    case Odometry::kId: {
      Odometry m;
      decodeMessage(frame, &m);
      OdometrySample sample;
      if (odometryFromMessage(m, &sample)) {
        sample.t_receive = now_s;
        have_odometry_message_ = true;
        acceptOdometry(sample);
      }
      break;
    }
    case AttitudeQuaternion::kId: {
      AttitudeQuaternion m;
      decodeMessage(frame, &m);
      attitude_ = std::make_pair(now_s, m);
      break;
    }
    case LocalPositionNed::kId: {
      if (have_odometry_message_ || !attitude_ ||
          now_s - attitude_->first > options_.odometry_timeout)
        break;
      LocalPositionNed m;
      decodeMessage(frame, &m);
      const AttitudeQuaternion& a = attitude_->second;
      const Eigen::Quaterniond ned_q_frd(a.q1, a.q2, a.q3, a.q4);
      if (!(ned_q_frd.norm() > 0.5)) break;
      OdometrySample s;
      s.source = OdometrySample::Source::kLocalPositionAttitude;
      s.t_receive = now_s;
      s.time_usec = static_cast<std::uint64_t>(m.time_boot_ms) * 1000u;
      s.p_world = worldFromNed(Eigen::Vector3d(m.x, m.y, m.z));
      s.v_world = worldFromNed(Eigen::Vector3d(m.vx, m.vy, m.vz));
      s.world_q_body = worldQFluFromNedQFrd(ned_q_frd);
      s.omega_body = fluFromFrd(Eigen::Vector3d(a.rollspeed, a.pitchspeed, a.yawspeed));
      s.reset_counter = odometry_ ? odometry_->reset_counter : 0;
      acceptOdometry(s);
      break;
    }
    case CommandAck::kId: {
      CommandAck m;
      decodeMessage(frame, &m);
      acks_[m.command] = m;
      ack_times_[m.command] = now_s;
      break;
    }
    default:
      break;
  }
}

void OffboardClient::acceptOdometry(OdometrySample sample) {
  if (odometry_) {
    // Constant-velocity prediction over the autopilot's own time stamps (the receive times
    // carry the link jitter); fall back to receive times when the stamps do not advance.
    double dt =
        (static_cast<double>(sample.time_usec) - static_cast<double>(odometry_->time_usec)) * 1e-6;
    if (!(dt > 0.0) || dt > 1.0) dt = sample.t_receive - odometry_->t_receive;
    const Eigen::Vector3d predicted = odometry_->p_world + odometry_->v_world * dt;
    const double distance = (sample.p_world - predicted).norm();
    if (distance > options_.odometry_jump_bound ||
        sample.reset_counter != odometry_->reset_counter) {
      jump_latched_ = true;
      jump_distance_ = distance;
      ++stats_.odometry_jumps;
    }
  }
  odometry_ = sample;
  ++stats_.odometry_received;
}

double OffboardClient::odometryAge(double now_s) const {
  return odometry_ ? now_s - odometry_->t_receive : kInfinity;
}

double OffboardClient::heartbeatAge(double now_s) const {
  return last_heartbeat_received_ ? now_s - *last_heartbeat_received_ : kInfinity;
}

bool OffboardClient::autopilotArmed() const {
  return autopilot_heartbeat_ && (autopilot_heartbeat_->base_mode & kMavModeFlagSafetyArmed);
}

bool OffboardClient::autopilotOffboard() const {
  return autopilot_heartbeat_ &&
         (autopilot_heartbeat_->base_mode & kMavModeFlagCustomModeEnabled) &&
         ((autopilot_heartbeat_->custom_mode >> 16) & 0xFF) == kPx4CustomMainModeOffboard;
}

std::optional<double> OffboardClient::lastAckTime(std::uint16_t command) const {
  auto it = ack_times_.find(command);
  if (it == ack_times_.end()) return std::nullopt;
  return it->second;
}

std::optional<CommandAck> OffboardClient::lastAck(std::uint16_t command) const {
  auto it = acks_.find(command);
  if (it == acks_.end()) return std::nullopt;
  return it->second;
}

FailsafeStatus OffboardClient::checkFailsafe(double now_s) const {
  FailsafeStatus status;
  if (jump_latched_) {
    status.reason = FailsafeReason::kOdometryJump;
    status.message = "odometry jumped " + formatSeconds(jump_distance_) +
                     " m from its prediction (bound " +
                     formatSeconds(options_.odometry_jump_bound) + " m) or the estimator reset";
    return status;
  }
  const double heartbeat_age = heartbeatAge(now_s);
  if (heartbeat_age > options_.heartbeat_timeout) {
    status.reason = FailsafeReason::kHeartbeatLost;
    status.message = std::isinf(heartbeat_age)
                         ? "no autopilot heartbeat received"
                         : "no autopilot heartbeat for " + formatSeconds(heartbeat_age) + " s (> " +
                               formatSeconds(options_.heartbeat_timeout) + " s)";
    // Heartbeats that came regularly but slower than the timeout: a configuration problem.
    constexpr double kRegularFraction = 0.9;
    if (heartbeat_interval_ > kRegularFraction * options_.heartbeat_timeout)
      status.message += "; the autopilot sent HEARTBEAT every " +
                        formatSeconds(heartbeat_interval_) +
                        " s: stream it faster (PX4: mavlink stream -s HEARTBEAT -r 4) or raise "
                        "the heartbeat timeout";
    return status;
  }
  const double odometry_age = odometryAge(now_s);
  if (odometry_age > options_.odometry_timeout) {
    status.reason = FailsafeReason::kOdometryStale;
    status.message = std::isinf(odometry_age)
                         ? "no odometry received"
                         : "odometry " + formatSeconds(odometry_age) + " s old (> " +
                               formatSeconds(options_.odometry_timeout) + " s)";
    return status;
  }
  return status;
}

bool OffboardClient::sendFrame(const std::vector<std::uint8_t>& bytes) {
  if (transport_.send(bytes.data(), bytes.size())) return true;
  ++stats_.send_failures;
  return false;
}

template <typename Message>
bool OffboardClient::sendMessage(const Message& message) {
  std::vector<std::uint8_t> bytes;
  encodeMessage(message, seq_, options_.system_id, options_.component_id, &bytes);
  if (!sendFrame(bytes)) return false;
  ++seq_;  // only frames that left count: the peer's gap counter stays honest
  return true;
}

template <typename Fill>
bool OffboardClient::sendAttitudeTarget(std::uint8_t type_mask, double thrust_n, double now_s,
                                        Fill set) {
  if (!autopilotKnown()) return false;
  SetAttitudeTarget m;
  m.time_boot_ms = bootMs(now_s);
  m.target_system = target_system_;
  m.target_component = options_.target_component;
  m.type_mask = type_mask;
  set(&m);
  m.thrust = static_cast<float>(thrust_map_.throttleFromThrust(thrust_n));
  if (!sendMessage(m)) return false;
  ++stats_.setpoints_sent;
  return true;
}

bool OffboardClient::sendBodyRateThrust(const Eigen::Vector3d& omega_body, double thrust_n,
                                        double now_s) {
  const Eigen::Vector3d omega_frd = frdFromFlu(omega_body);
  return sendAttitudeTarget(kAttitudeTargetIgnoreAttitude, thrust_n, now_s,
                            [&](SetAttitudeTarget* m) {
                              m->body_roll_rate = static_cast<float>(omega_frd.x());
                              m->body_pitch_rate = static_cast<float>(omega_frd.y());
                              m->body_yaw_rate = static_cast<float>(omega_frd.z());
                            });
}

bool OffboardClient::sendAttitudeThrust(const Eigen::Quaterniond& world_q_body, double thrust_n,
                                        double now_s) {
  const Eigen::Quaterniond q = nedQFrdFromWorldQFlu(world_q_body);
  return sendAttitudeTarget(kAttitudeTargetIgnoreRates, thrust_n, now_s, [&](SetAttitudeTarget* m) {
    m->q = {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
            static_cast<float>(q.z())};
  });
}

bool OffboardClient::requestLand(double now_s) {
  (void)now_s;
  if (!autopilotKnown()) return false;
  CommandLong m;
  m.command = kMavCmdNavLand;
  m.target_system = target_system_;
  m.target_component = options_.target_component;
  if (!sendMessage(m)) return false;
  ++stats_.commands_sent;
  return true;
}

bool OffboardClient::requestArm(bool arm, double now_s) {
  if (!autopilotKnown()) return false;
  CommandLong m;
  m.command = kMavCmdComponentArmDisarm;
  m.target_system = target_system_;
  m.target_component = options_.target_component;
  m.param[0] = arm ? 1.0f : 0.0f;
  if (!sendMessage(m)) return false;
  ++stats_.commands_sent;
  return true;
}

bool OffboardClient::requestOffboard(double now_s) {
  if (!autopilotKnown()) return false;
  CommandLong m;
  m.command = kMavCmdDoSetMode;
  m.target_system = target_system_;
  m.target_component = options_.target_component;
  m.param[0] = static_cast<float>(kMavModeFlagCustomModeEnabled);
  m.param[1] = static_cast<float>(kPx4CustomMainModeOffboard);
  if (!sendMessage(m)) return false;
  ++stats_.commands_sent;
  return true;
}

OffboardClientStats OffboardClient::stats() const {
  OffboardClientStats s = stats_;
  s.parser = parser_.stats();
  return s;
}

}  // namespace racer::link
