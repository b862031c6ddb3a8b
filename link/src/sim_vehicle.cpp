#include "racer/link/sim_vehicle.h"

#include <cmath>
#include <stdexcept>

#include "racer/link/frames.h"

namespace racer::link {
namespace {
constexpr std::size_t kReceiveChunk = 2048;
constexpr int kMaxReadsPerUpdate = 256;
}  // namespace

bool SimVehicleOptions::isValid(std::string* why) const {
  auto fail = [&](const char* reason) {
    if (why) *why = reason;
    return false;
  };
  if (system_id == 0) return fail("system_id: must be 1..255");
  if (!(odometry_rate > 0.0)) return fail("odometry_rate: must be > 0 Hz");
  if (!(heartbeat_period > 0.0)) return fail("heartbeat_period: must be > 0 s");
  if (!(setpoint_timeout > 0.0)) return fail("setpoint_timeout: must be > 0 s");
  if (hover_throttle > 1.0) return fail("hover_throttle: must be <= 1 (or <= 0 to derive it)");
  if (!(attitude_gain > 0.0)) return fail("attitude_gain: must be > 0 1/s");
  return sim.isValid(why);
}

SimVehicle::SimVehicle(Transport& transport, const core::QuadrotorParams& params,
                       const SimVehicleOptions& options, const sim::QuadrotorState& initial,
                       double t0)
    : transport_(transport),
      options_(options),
      thrust_map_(params, options.hover_throttle),
      sim_(params, options.sim, initial, t0),
      t0_(t0) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("SimVehicleOptions." + why);
}

template <typename Message>
bool SimVehicle::sendMessage(const Message& message) {
  std::vector<std::uint8_t> bytes;
  encodeMessage(message, seq_, options_.system_id, options_.component_id, &bytes);
  if (!transport_.send(bytes.data(), bytes.size())) return false;  // e.g. no UDP peer yet
  ++seq_;
  return true;
}

void SimVehicle::acknowledge(std::uint16_t command, std::uint8_t result, const Frame& request) {
  CommandAck ack;
  ack.command = command;
  ack.result = result;
  ack.target_system = request.sysid;
  ack.target_component = request.compid;
  if (sendMessage(ack)) ++stats_.acks_sent;
}

void SimVehicle::handle(const Frame& frame, double now_s) {
  if (frame.msgid == SetAttitudeTarget::kId) {
    SetAttitudeTarget m;
    decodeMessage(frame, &m);
    if (m.target_system != options_.system_id) return;
    sim::QuadrotorCommand command;
    command.body_rate =
        fluFromFrd(Eigen::Vector3d(m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate));
    command.thrust = thrust_map_.thrustFromThrottle(m.thrust);
    attitude_target_.reset();
    if ((m.type_mask & kAttitudeTargetIgnoreRates) == kAttitudeTargetIgnoreRates &&
        !(m.type_mask & kAttitudeTargetIgnoreAttitude)) {
      const Eigen::Quaterniond ned_q_frd(m.q[0], m.q[1], m.q[2], m.q[3]);
      if (ned_q_frd.norm() > 0.5) attitude_target_ = worldQFluFromNedQFrd(ned_q_frd);
      command.body_rate.setZero();
    }
    setpoint_ = command;
    last_setpoint_time_ = now_s;
    ++stats_.setpoints_received;
  } else if (frame.msgid == CommandLong::kId) {
    CommandLong m;
    decodeMessage(frame, &m);
    if (m.target_system != options_.system_id) return;
    ++stats_.commands_received;
    if (m.command == kMavCmdComponentArmDisarm) {
      armed_ = m.param[0] > 0.5f;
      if (!armed_) offboard_ = false;
      acknowledge(m.command, kMavResultAccepted, frame);
    } else if (m.command == kMavCmdDoSetMode) {
      const bool wants_offboard =
          (static_cast<int>(m.param[0]) & kMavModeFlagCustomModeEnabled) &&
          static_cast<std::uint32_t>(m.param[1]) == kPx4CustomMainModeOffboard;
      const bool streaming =
          last_setpoint_time_ && now_s - *last_setpoint_time_ <= options_.setpoint_timeout;
      if (!wants_offboard) {
        offboard_ = false;  // any other mode: the ideal position hold
        acknowledge(m.command, kMavResultAccepted, frame);
      } else if (!streaming) {
        // PX4 refuses offboard until setpoints stream.
        acknowledge(m.command, kMavResultTemporarilyRejected, frame);
      } else {
        offboard_ = true;
        acknowledge(m.command, kMavResultAccepted, frame);
      }
    } else if (m.command == kMavCmdNavLand) {
      offboard_ = false;  // the ideal hold stands in for the landing
      ++stats_.land_requests;
      acknowledge(m.command, kMavResultAccepted, frame);
    } else {
      acknowledge(m.command, kMavResultUnsupported, frame);
    }
  }
}

void SimVehicle::update(double now_s, int wait_ms) {
  std::uint8_t buffer[kReceiveChunk];
  for (int i = 0; i < kMaxReadsPerUpdate; ++i) {
    const long n = transport_.receive(buffer, sizeof buffer, i == 0 ? wait_ms : 0);
    if (n <= 0) break;
    frames_.clear();
    parser_.push(buffer, static_cast<std::size_t>(n), &frames_);
    if (transport_.packetized()) parser_.endOfPacket(&frames_);
    for (const Frame& frame : frames_) handle(frame, now_s);
  }
  // Offboard loss: PX4 leaves offboard when setpoints stop.
  if (offboard_ &&
      (!last_setpoint_time_ || now_s - *last_setpoint_time_ > options_.setpoint_timeout))
    offboard_ = false;

  const double dt = now_s - sim_.time();
  if (dt > 0.0) {
    if (armed_ && offboard_ && setpoint_) {
      const int steps = static_cast<int>(std::floor(dt / sim_.options().step + 1e-9));
      for (int i = 0; i < steps; ++i) {
        sim::QuadrotorCommand command = *setpoint_;
        if (attitude_target_) {
          // Attitude loop: rate = gain * rotation vector of the error (body frame; Eigen's
          // angle is in [0, pi], the shorter way round).
          const Eigen::AngleAxisd error(sim_.state().world_q_body.conjugate() * *attitude_target_);
          command.body_rate = options_.attitude_gain * error.angle() * error.axis();
        }
        sim_.step(command);
      }
    } else {
      // Ideal hold: keep pose, zero motion, thrust at hover for a smooth offboard entry.
      sim::QuadrotorState held = sim_.state();
      held.v_world.setZero();
      held.omega_body.setZero();
      held.thrust = thrust_map_.hoverThrust();
      sim_.setState(held, now_s);
    }
  }

  if (!heartbeat_silent_ &&
      (!last_heartbeat_ || now_s - *last_heartbeat_ >= options_.heartbeat_period)) {
    Heartbeat hb;
    hb.type = kMavTypeQuadrotor;
    hb.autopilot = kMavAutopilotPx4;
    hb.base_mode = kMavModeFlagCustomModeEnabled | (armed_ ? kMavModeFlagSafetyArmed : 0);
    // PX4 custom_mode: main mode in bits 16..23 (OFFBOARD 6; POSITION 3 for the hold).
    constexpr std::uint32_t kPx4CustomMainModePosition = 3;
    hb.custom_mode = (offboard_ ? kPx4CustomMainModeOffboard : kPx4CustomMainModePosition) << 16;
    hb.system_status = armed_ ? kMavStateActive : kMavStateStandby;
    if (sendMessage(hb)) {
      // On a fixed 1 / heartbeat_period grid (as an autopilot's timer), unless one was missed.
      last_heartbeat_ =
          last_heartbeat_ && now_s - *last_heartbeat_ < 2.0 * options_.heartbeat_period
              ? *last_heartbeat_ + options_.heartbeat_period
              : now_s;
      ++stats_.heartbeats_sent;
    }
  }
  if (!odometry_silent_ &&
      (!last_odometry_ || now_s - *last_odometry_ >= 1.0 / options_.odometry_rate - 1e-9)) {
    OdometrySample s;
    const sim::QuadrotorState& x = sim_.state();
    s.time_usec = static_cast<std::uint64_t>(std::llround((now_s - t0_) * 1e6));
    s.p_world = x.p_world;
    s.v_world = x.v_world;
    s.world_q_body = x.world_q_body;
    s.omega_body = x.omega_body;
    if (odometry_model_) s = odometry_model_(s);
    if (sendMessage(messageFromOdometry(s))) {
      // On a fixed grid of 1 / odometry_rate (callers step in coarse increments), unless a
      // whole period was missed.
      const double period = 1.0 / options_.odometry_rate;
      last_odometry_ = last_odometry_ && now_s - *last_odometry_ < 2.0 * period
                           ? *last_odometry_ + period
                           : now_s;
      ++stats_.odometry_sent;
    }
  }
}

SimVehicleStats SimVehicle::stats() const {
  SimVehicleStats s = stats_;
  s.parser = parser_.stats();
  return s;
}

}  // namespace racer::link
