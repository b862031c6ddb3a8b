#pragma once
// MAVLink common-dialect messages used by the offboard link, with the wire layout of the
// specification: base fields sorted by type size (largest first, stable), extension fields
// appended afterwards in declaration order. Values are in the wire conventions (NED / FRD);
// racer/link/frames.h converts them. Each message has kId, kCrcExtra, kMinLength (base fields)
// and kMaxLength (with extensions), serialize() to kMaxLength bytes and a decoder from a Frame.

#include <array>
#include <cstdint>
#include <vector>

#include "racer/link/mavlink.h"

namespace racer::link {

// MAV_TYPE / MAV_AUTOPILOT / MAV_MODE_FLAG / MAV_STATE / MAV_CMD / MAV_RESULT / MAV_FRAME values
// from common.xml / minimal.xml that the link uses.
constexpr std::uint8_t kMavTypeQuadrotor = 2;
constexpr std::uint8_t kMavTypeOnboardController = 18;
constexpr std::uint8_t kMavAutopilotGeneric = 0;
constexpr std::uint8_t kMavAutopilotInvalid = 8;
constexpr std::uint8_t kMavAutopilotPx4 = 12;
constexpr std::uint8_t kMavModeFlagSafetyArmed = 128;
constexpr std::uint8_t kMavModeFlagCustomModeEnabled = 1;
constexpr std::uint8_t kMavStateStandby = 3;
constexpr std::uint8_t kMavStateActive = 4;
constexpr std::uint16_t kMavCmdNavLand = 21;
constexpr std::uint16_t kMavCmdDoSetMode = 176;
constexpr std::uint16_t kMavCmdComponentArmDisarm = 400;
constexpr std::uint8_t kMavResultAccepted = 0;
constexpr std::uint8_t kMavResultTemporarilyRejected = 1;
constexpr std::uint8_t kMavResultDenied = 2;
constexpr std::uint8_t kMavResultUnsupported = 3;
constexpr std::uint8_t kMavFrameLocalNed = 1;
constexpr std::uint8_t kMavFrameBodyFrd = 12;
constexpr std::uint8_t kMavFrameLocalFrd = 20;
/// PX4 custom main mode OFFBOARD (px4_custom_mode.h), passed as param2 of MAV_CMD_DO_SET_MODE
/// with param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; in HEARTBEAT custom_mode it is the byte
/// (custom_mode >> 16) & 0xFF.
constexpr std::uint32_t kPx4CustomMainModeOffboard = 6;
/// SET_ATTITUDE_TARGET type_mask bit: ignore the attitude quaternion (use body rates).
constexpr std::uint8_t kAttitudeTargetIgnoreAttitude = 128;
/// type_mask bits 0..2: ignore the body roll, pitch and yaw rates (fly the quaternion).
constexpr std::uint8_t kAttitudeTargetIgnoreRates = 1 | 2 | 4;

struct Heartbeat {
  static constexpr std::uint32_t kId = 0;
  static constexpr std::uint8_t kCrcExtra = 50;
  static constexpr std::uint8_t kMinLength = 9;
  static constexpr std::uint8_t kMaxLength = 9;
  std::uint32_t custom_mode = 0;
  std::uint8_t type = 0;
  std::uint8_t autopilot = 0;
  std::uint8_t base_mode = 0;
  std::uint8_t system_status = 0;
  std::uint8_t mavlink_version = 3;
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct AttitudeQuaternion {
  static constexpr std::uint32_t kId = 31;
  static constexpr std::uint8_t kCrcExtra = 246;
  static constexpr std::uint8_t kMinLength = 32;
  static constexpr std::uint8_t kMaxLength = 48;
  std::uint32_t time_boot_ms = 0;
  float q1 = 1, q2 = 0, q3 = 0, q4 = 0;               ///< w, x, y, z of local NED <- body FRD
  float rollspeed = 0, pitchspeed = 0, yawspeed = 0;  ///< rad/s, body FRD
  std::array<float, 4> repr_offset_q{};               ///< extension
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct LocalPositionNed {
  static constexpr std::uint32_t kId = 32;
  static constexpr std::uint8_t kCrcExtra = 185;
  static constexpr std::uint8_t kMinLength = 28;
  static constexpr std::uint8_t kMaxLength = 28;
  std::uint32_t time_boot_ms = 0;
  float x = 0, y = 0, z = 0;     ///< m, local NED
  float vx = 0, vy = 0, vz = 0;  ///< m/s, local NED
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct Odometry {
  static constexpr std::uint32_t kId = 331;
  static constexpr std::uint8_t kCrcExtra = 91;
  static constexpr std::uint8_t kMinLength = 230;
  static constexpr std::uint8_t kMaxLength = 233;
  std::uint64_t time_usec = 0;
  float x = 0, y = 0, z = 0;                          ///< m, in frame_id
  std::array<float, 4> q{1, 0, 0, 0};                 ///< w, x, y, z of frame_id <- child_frame_id
  float vx = 0, vy = 0, vz = 0;                       ///< m/s, in child_frame_id
  float rollspeed = 0, pitchspeed = 0, yawspeed = 0;  ///< rad/s, body FRD
  std::array<float, 21> pose_covariance{};  ///< upper triangle; NaN first element = unknown
  std::array<float, 21> velocity_covariance{};
  std::uint8_t frame_id = kMavFrameLocalNed;
  std::uint8_t child_frame_id = kMavFrameBodyFrd;
  std::uint8_t reset_counter = 0;   ///< extension
  std::uint8_t estimator_type = 0;  ///< extension
  std::int8_t quality = 0;          ///< extension, percent (-1 failed, 0 unknown)
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct CommandLong {
  static constexpr std::uint32_t kId = 76;
  static constexpr std::uint8_t kCrcExtra = 152;
  static constexpr std::uint8_t kMinLength = 33;
  static constexpr std::uint8_t kMaxLength = 33;
  std::array<float, 7> param{};
  std::uint16_t command = 0;
  std::uint8_t target_system = 0;
  std::uint8_t target_component = 0;
  std::uint8_t confirmation = 0;
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct CommandAck {
  static constexpr std::uint32_t kId = 77;
  static constexpr std::uint8_t kCrcExtra = 143;
  static constexpr std::uint8_t kMinLength = 3;
  static constexpr std::uint8_t kMaxLength = 10;
  std::uint16_t command = 0;
  std::uint8_t result = 0;
  std::uint8_t progress = 0;          ///< extension
  std::int32_t result_param2 = 0;     ///< extension
  std::uint8_t target_system = 0;     ///< extension
  std::uint8_t target_component = 0;  ///< extension
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct SetAttitudeTarget {
  static constexpr std::uint32_t kId = 82;
  static constexpr std::uint8_t kCrcExtra = 49;
  static constexpr std::uint8_t kMinLength = 39;
  static constexpr std::uint8_t kMaxLength = 51;
  std::uint32_t time_boot_ms = 0;
  std::array<float, 4> q{1, 0, 0, 0};  ///< w, x, y, z of local NED <- body FRD
  float body_roll_rate = 0, body_pitch_rate = 0, body_yaw_rate = 0;  ///< rad/s, FRD
  float thrust = 0;  ///< normalised collective thrust 0..1
  std::uint8_t target_system = 0;
  std::uint8_t target_component = 0;
  std::uint8_t type_mask = 0;
  std::array<float, 3> thrust_body{};  ///< extension
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct SetPositionTargetLocalNed {
  static constexpr std::uint32_t kId = 84;
  static constexpr std::uint8_t kCrcExtra = 143;
  static constexpr std::uint8_t kMinLength = 53;
  static constexpr std::uint8_t kMaxLength = 53;
  std::uint32_t time_boot_ms = 0;
  float x = 0, y = 0, z = 0, vx = 0, vy = 0, vz = 0, afx = 0, afy = 0, afz = 0;
  float yaw = 0, yaw_rate = 0;
  std::uint16_t type_mask = 0;
  std::uint8_t target_system = 0;
  std::uint8_t target_component = 0;
  std::uint8_t coordinate_frame = kMavFrameLocalNed;
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct HighresImu {
  static constexpr std::uint32_t kId = 105;
  static constexpr std::uint8_t kCrcExtra = 93;
  static constexpr std::uint8_t kMinLength = 62;
  static constexpr std::uint8_t kMaxLength = 63;
  std::uint64_t time_usec = 0;
  float xacc = 0, yacc = 0, zacc = 0, xgyro = 0, ygyro = 0, zgyro = 0;  ///< FRD
  float xmag = 0, ymag = 0, zmag = 0;
  float abs_pressure = 0, diff_pressure = 0, pressure_alt = 0, temperature = 0;
  std::uint16_t fields_updated = 0;
  std::uint8_t id = 0;  ///< extension
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

struct Timesync {
  static constexpr std::uint32_t kId = 111;
  static constexpr std::uint8_t kCrcExtra = 34;
  static constexpr std::uint8_t kMinLength = 16;
  static constexpr std::uint8_t kMaxLength = 18;
  std::int64_t tc1 = 0;
  std::int64_t ts1 = 0;
  std::uint8_t target_system = 0;     ///< extension
  std::uint8_t target_component = 0;  ///< extension
  void serialize(std::uint8_t* out) const;
  void deserialize(const std::uint8_t* in);
};

/// Appends one encoded frame of `message` to `out`.
template <typename Message>
void encodeMessage(const Message& message, std::uint8_t seq, std::uint8_t sysid,
                   std::uint8_t compid, std::vector<std::uint8_t>* out) {
  std::array<std::uint8_t, Message::kMaxLength> payload{};
  message.serialize(payload.data());
  encodeFrame(seq, sysid, compid, Message::kId, payload.data(), payload.size(), out);
}

/// Decodes `frame` into `message`; false when the id differs (or the payload is too short).
template <typename Message>
bool decodeMessage(const Frame& frame, Message* message) {
  if (frame.msgid != Message::kId || frame.payload.size() < Message::kMaxLength) return false;
  message->deserialize(frame.payload.data());
  return true;
}

}  // namespace racer::link
