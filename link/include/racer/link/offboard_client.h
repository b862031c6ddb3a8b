#pragma once
// Link-level offboard client for a PX4-style autopilot: tracks the autopilot heartbeat and the
// latest odometry (with its age), sends our own HEARTBEAT at 1 Hz, body-rate + thrust
// setpoints (SET_ATTITUDE_TARGET), arm and offboard-mode commands only when asked, and checks
// failsafes. It owns no thread and reads no clock: every call takes the caller's monotonic time
// `now_s` (seconds), so it runs deterministically in tests on simulated time.

#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "racer/core/quadrotor.h"
#include "racer/link/mavlink.h"
#include "racer/link/messages.h"
#include "racer/link/transport.h"

namespace racer::link {

/// Collective thrust (N) <-> normalised throttle in [0, 1] (SET_ATTITUDE_TARGET.thrust), linear:
///   throttle = hover_throttle * thrust / (mass * gravity).
/// The default hover throttle mass * gravity / thrust_max makes throttle = thrust / thrust_max,
/// which is right when the autopilot maps normalised thrust linearly to force up to thrust_max
/// (PX4: THR_MDL_FAC calibrated). On a real vehicle set hover_throttle to the measured hover
/// throttle (PX4 MPC_THR_HOVER once the hover-thrust estimator has converged).
class ThrustMap {
 public:
  /// hover_throttle <= 0 derives it from params (mass * gravity / thrust_max).
  explicit ThrustMap(const core::QuadrotorParams& params, double hover_throttle = -1.0);
  double throttleFromThrust(double thrust_n) const;  ///< clamped to [0, 1]
  double thrustFromThrottle(double throttle) const;  ///< throttle clamped to [0, 1] first
  double hoverThrottle() const { return hover_throttle_; }
  double hoverThrust() const { return hover_thrust_; }

 private:
  double hover_thrust_;    ///< N, mass * gravity
  double hover_throttle_;  ///< normalised throttle that produces hover_thrust_
};

/// s: the default heartbeat timeout. The failsafe must fire within 1 s of the last autopilot
/// HEARTBEAT; it is detected at the first control tick after the timeout (10 ms at 100 Hz, plus
/// the 1 ms receive slice), so 0.95 s leaves 39 ms for scheduling. A timeout below 1 s needs
/// heartbeats faster than 1 Hz: the simulated vehicle sends 4 Hz; on PX4 (1 Hz by default)
/// stream HEARTBEAT at 4 Hz on the offboard instance, or raise the timeout (then the failsafe
/// fires that much later).
constexpr double kHeartbeatTimeout = 0.95;

struct OffboardClientOptions {
  std::uint8_t system_id = 1;         ///< ours: a companion computer shares the vehicle's system id
  std::uint8_t component_id = 191;    ///< MAV_COMP_ID_ONBOARD_COMPUTER
  std::uint8_t target_system = 0;     ///< autopilot system id; 0 learns it from its HEARTBEAT
  std::uint8_t target_component = 1;  ///< MAV_COMP_ID_AUTOPILOT1
  double heartbeat_period = 1.0;      ///< s, our HEARTBEAT period (MAVLink: 1 Hz)
  double odometry_timeout = 0.1;      ///< s, odometry older than this is a failsafe
  /// s, no autopilot HEARTBEAT for this long is a failsafe (see kHeartbeatTimeout)
  double heartbeat_timeout = kHeartbeatTimeout;
  /// m: a new odometry farther than this from the constant-velocity prediction of the previous
  /// one (or an estimator reset_counter change) is an odometry jump.
  double odometry_jump_bound = 1.0;
  double hover_throttle = -1.0;  ///< see ThrustMap; <= 0 derives it from the quadrotor params

  bool isValid(std::string* why) const;
};

/// Odometry in racer conventions (world z-up, body FLU).
struct OdometrySample {
  enum class Source { kOdometry, kLocalPositionAttitude };
  Source source = Source::kOdometry;
  double t_receive = 0.0;       ///< s, caller clock when it arrived
  std::uint64_t time_usec = 0;  ///< autopilot time stamp (LOCAL_POSITION_NED: ms * 1000)
  Eigen::Vector3d p_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_world = Eigen::Vector3d::Zero();
  Eigen::Quaterniond world_q_body = Eigen::Quaterniond::Identity();
  Eigen::Vector3d omega_body = Eigen::Vector3d::Zero();  ///< rad/s, FLU
  std::uint8_t reset_counter = 0;
};

/// Converts an ODOMETRY message (frame_id LOCAL_NED or LOCAL_FRD; velocity in BODY_FRD or in the
/// local frame as child_frame_id says) to racer conventions. False for other frame ids.
bool odometryFromMessage(const Odometry& message, OdometrySample* sample);
/// The inverse for a simulated vehicle: frame_id LOCAL_NED, child BODY_FRD (body velocity).
Odometry messageFromOdometry(const OdometrySample& sample);

enum class FailsafeReason { kNone, kOdometryStale, kHeartbeatLost, kOdometryJump };
const char* toString(FailsafeReason reason);

struct FailsafeStatus {
  FailsafeReason reason = FailsafeReason::kNone;
  std::string message;  ///< one line, e.g. "odometry 0.134 s old (> 0.100 s)"
};

struct OffboardClientStats {
  ParserStats parser;
  std::uint64_t heartbeats_received = 0;
  std::uint64_t odometry_received = 0;
  std::uint64_t odometry_jumps = 0;
  std::uint64_t foreign_frames = 0;  ///< frames from systems other than the target
  std::uint64_t heartbeats_sent = 0;
  std::uint64_t setpoints_sent = 0;
  std::uint64_t commands_sent = 0;
  std::uint64_t send_failures = 0;
};

class OffboardClient {
 public:
  /// Throws std::invalid_argument for invalid options or params. `transport` must outlive this.
  OffboardClient(Transport& transport, const core::QuadrotorParams& params,
                 const OffboardClientOptions& options = {});

  /// Reads every available byte (waiting at most wait_ms for the first chunk), handles the
  /// frames, and sends our HEARTBEAT when due. Returns the number of frames handled.
  int poll(double now_s, int wait_ms = 0);

  /// SET_ATTITUDE_TARGET with body rates (FLU, rad/s -> FRD) and collective thrust (N ->
  /// throttle through the ThrustMap), attitude ignored. False when nothing could be sent (no
  /// autopilot known yet, transport error).
  bool sendBodyRateThrust(const Eigen::Vector3d& omega_body, double thrust_n, double now_s);
  /// SET_ATTITUDE_TARGET with an attitude (world_q_body, FLU -> NED/FRD) and collective thrust,
  /// body rates ignored: the failsafe hover (level attitude, hover thrust) that needs no odometry.
  bool sendAttitudeThrust(const Eigen::Quaterniond& world_q_body, double thrust_n, double now_s);
  /// COMMAND_LONG MAV_CMD_NAV_LAND (21): land where the vehicle is.
  bool requestLand(double now_s);
  /// COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM (400), param1 = 1 arm / 0 disarm.
  bool requestArm(bool arm, double now_s);
  /// COMMAND_LONG MAV_CMD_DO_SET_MODE (176): custom mode, PX4 main mode OFFBOARD.
  bool requestOffboard(double now_s);

  const std::optional<OdometrySample>& latestOdometry() const { return odometry_; }
  /// s since the latest odometry arrived; +inf when none has.
  double odometryAge(double now_s) const;
  /// s since the latest autopilot HEARTBEAT; +inf when none has.
  double heartbeatAge(double now_s) const;
  /// s between the last two autopilot HEARTBEATs; 0 before two arrived.
  double heartbeatInterval() const { return heartbeat_interval_; }
  bool autopilotKnown() const { return target_system_ != 0; }
  std::uint8_t targetSystem() const { return target_system_; }
  const std::optional<Heartbeat>& autopilotHeartbeat() const { return autopilot_heartbeat_; }
  bool autopilotArmed() const;
  bool autopilotOffboard() const;  ///< PX4 custom main mode OFFBOARD in the heartbeat
  /// Latest COMMAND_ACK for a command id.
  std::optional<CommandAck> lastAck(std::uint16_t command) const;
  /// s (caller clock) when the latest COMMAND_ACK for a command id arrived.
  std::optional<double> lastAckTime(std::uint16_t command) const;

  /// First failing check in the order odometry jump, heartbeat lost, odometry stale.
  FailsafeStatus checkFailsafe(double now_s) const;
  /// Clears a latched odometry jump (after the caller hovered and replanned).
  void acknowledgeOdometryJump() { jump_latched_ = false; }

  const ThrustMap& thrustMap() const { return thrust_map_; }
  OffboardClientStats stats() const;
  const OffboardClientOptions& options() const { return options_; }

 private:
  void handle(const Frame& frame, double now_s);
  void acceptOdometry(OdometrySample sample);
  bool sendFrame(const std::vector<std::uint8_t>& bytes);
  template <typename Message>
  bool sendMessage(const Message& message);
  /// Fills the header, mask and normalised thrust of a SET_ATTITUDE_TARGET, sends it and
  /// counts the setpoint; `set` fills the rest (rates or attitude).
  template <typename Fill>
  bool sendAttitudeTarget(std::uint8_t type_mask, double thrust_n, double now_s, Fill set);
  std::uint32_t bootMs(double now_s) const;

  Transport& transport_;
  OffboardClientOptions options_;
  ThrustMap thrust_map_;
  Parser parser_;
  std::vector<Frame> frames_;
  std::uint8_t seq_ = 0;
  std::uint8_t target_system_ = 0;
  std::optional<double> t_start_;
  std::optional<double> last_heartbeat_sent_;
  std::optional<double> last_heartbeat_received_;
  double heartbeat_interval_ = 0.0;
  std::optional<Heartbeat> autopilot_heartbeat_;
  std::optional<OdometrySample> odometry_;
  bool have_odometry_message_ = false;  ///< ODOMETRY seen: ignore the LPN + attitude fallback
  std::optional<std::pair<double, AttitudeQuaternion>> attitude_;  ///< receive time, message
  bool jump_latched_ = false;
  double jump_distance_ = 0.0;
  std::map<std::uint16_t, CommandAck> acks_;
  std::map<std::uint16_t, double> ack_times_;
  OffboardClientStats stats_;
};

}  // namespace racer::link
