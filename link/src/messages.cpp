#include "racer/link/messages.h"

#include <cstring>

namespace racer::link {
namespace {

// Little-endian field writer/reader (MAVLink is little-endian on the wire), independent of the
// host byte order.
class Writer {
 public:
  explicit Writer(std::uint8_t* out) : p_(out) {}
  void u8(std::uint8_t v) { *p_++ = v; }
  void i8(std::int8_t v) { u8(static_cast<std::uint8_t>(v)); }
  void u16(std::uint16_t v) { uint(v, 2); }
  void u32(std::uint32_t v) { uint(v, 4); }
  void i32(std::int32_t v) { uint(static_cast<std::uint32_t>(v), 4); }
  void u64(std::uint64_t v) { uint(v, 8); }
  void i64(std::int64_t v) { uint(static_cast<std::uint64_t>(v), 8); }
  void f32(float v) {
    std::uint32_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    u32(bits);
  }
  template <std::size_t N>
  void f32(const std::array<float, N>& v) {
    for (float x : v) f32(x);
  }

 private:
  void uint(std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) *p_++ = static_cast<std::uint8_t>(v >> (8 * i));
  }
  std::uint8_t* p_;
};

class Reader {
 public:
  explicit Reader(const std::uint8_t* in) : p_(in) {}
  std::uint8_t u8() { return *p_++; }
  std::int8_t i8() { return static_cast<std::int8_t>(u8()); }
  std::uint16_t u16() { return static_cast<std::uint16_t>(uint(2)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(uint(4)); }
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  std::uint64_t u64() { return uint(8); }
  std::int64_t i64() { return static_cast<std::int64_t>(uint(8)); }
  float f32() {
    const std::uint32_t bits = u32();
    float v;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  template <std::size_t N>
  void f32(std::array<float, N>* v) {
    for (float& x : *v) x = f32();
  }

 private:
  std::uint64_t uint(int bytes) {
    std::uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= static_cast<std::uint64_t>(*p_++) << (8 * i);
    return v;
  }
  const std::uint8_t* p_;
};

}  // namespace

void Heartbeat::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.u32(custom_mode);
  w.u8(type);
  w.u8(autopilot);
  w.u8(base_mode);
  w.u8(system_status);
  w.u8(mavlink_version);
}
void Heartbeat::deserialize(const std::uint8_t* in) {
  Reader r(in);
  custom_mode = r.u32();
  type = r.u8();
  autopilot = r.u8();
  base_mode = r.u8();
  system_status = r.u8();
  mavlink_version = r.u8();
}

void AttitudeQuaternion::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.u32(time_boot_ms);
  for (float v : {q1, q2, q3, q4, rollspeed, pitchspeed, yawspeed}) w.f32(v);
  w.f32(repr_offset_q);
}
void AttitudeQuaternion::deserialize(const std::uint8_t* in) {
  Reader r(in);
  time_boot_ms = r.u32();
  for (float* v : {&q1, &q2, &q3, &q4, &rollspeed, &pitchspeed, &yawspeed}) *v = r.f32();
  r.f32(&repr_offset_q);
}

void LocalPositionNed::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.u32(time_boot_ms);
  for (float v : {x, y, z, vx, vy, vz}) w.f32(v);
}
void LocalPositionNed::deserialize(const std::uint8_t* in) {
  Reader r(in);
  time_boot_ms = r.u32();
  for (float* v : {&x, &y, &z, &vx, &vy, &vz}) *v = r.f32();
}

void Odometry::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.u64(time_usec);
  for (float v : {x, y, z}) w.f32(v);
  w.f32(q);
  for (float v : {vx, vy, vz, rollspeed, pitchspeed, yawspeed}) w.f32(v);
  w.f32(pose_covariance);
  w.f32(velocity_covariance);
  w.u8(frame_id);
  w.u8(child_frame_id);
  w.u8(reset_counter);
  w.u8(estimator_type);
  w.i8(quality);
}
void Odometry::deserialize(const std::uint8_t* in) {
  Reader r(in);
  time_usec = r.u64();
  for (float* v : {&x, &y, &z}) *v = r.f32();
  r.f32(&q);
  for (float* v : {&vx, &vy, &vz, &rollspeed, &pitchspeed, &yawspeed}) *v = r.f32();
  r.f32(&pose_covariance);
  r.f32(&velocity_covariance);
  frame_id = r.u8();
  child_frame_id = r.u8();
  reset_counter = r.u8();
  estimator_type = r.u8();
  quality = r.i8();
}

void CommandLong::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.f32(param);
  w.u16(command);
  w.u8(target_system);
  w.u8(target_component);
  w.u8(confirmation);
}
void CommandLong::deserialize(const std::uint8_t* in) {
  Reader r(in);
  r.f32(&param);
  command = r.u16();
  target_system = r.u8();
  target_component = r.u8();
  confirmation = r.u8();
}

void CommandAck::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.u16(command);
  w.u8(result);
  w.u8(progress);
  w.i32(result_param2);
  w.u8(target_system);
  w.u8(target_component);
}
void CommandAck::deserialize(const std::uint8_t* in) {
  Reader r(in);
  command = r.u16();
  result = r.u8();
  progress = r.u8();
  result_param2 = r.i32();
  target_system = r.u8();
  target_component = r.u8();
}

void SetAttitudeTarget::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.u32(time_boot_ms);
  w.f32(q);
  for (float v : {body_roll_rate, body_pitch_rate, body_yaw_rate, thrust}) w.f32(v);
  w.u8(target_system);
  w.u8(target_component);
  w.u8(type_mask);
  w.f32(thrust_body);
}
void SetAttitudeTarget::deserialize(const std::uint8_t* in) {
  Reader r(in);
  time_boot_ms = r.u32();
  r.f32(&q);
  for (float* v : {&body_roll_rate, &body_pitch_rate, &body_yaw_rate, &thrust}) *v = r.f32();
  target_system = r.u8();
  target_component = r.u8();
  type_mask = r.u8();
  r.f32(&thrust_body);
}

void SetPositionTargetLocalNed::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.u32(time_boot_ms);
  for (float v : {x, y, z, vx, vy, vz, afx, afy, afz, yaw, yaw_rate}) w.f32(v);
  w.u16(type_mask);
  w.u8(target_system);
  w.u8(target_component);
  w.u8(coordinate_frame);
}
void SetPositionTargetLocalNed::deserialize(const std::uint8_t* in) {
  Reader r(in);
  time_boot_ms = r.u32();
  for (float* v : {&x, &y, &z, &vx, &vy, &vz, &afx, &afy, &afz, &yaw, &yaw_rate}) *v = r.f32();
  type_mask = r.u16();
  target_system = r.u8();
  target_component = r.u8();
  coordinate_frame = r.u8();
}

void HighresImu::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.u64(time_usec);
  for (float v : {xacc, yacc, zacc, xgyro, ygyro, zgyro, xmag, ymag, zmag, abs_pressure,
                  diff_pressure, pressure_alt, temperature})
    w.f32(v);
  w.u16(fields_updated);
  w.u8(id);
}
void HighresImu::deserialize(const std::uint8_t* in) {
  Reader r(in);
  time_usec = r.u64();
  for (float* v : {&xacc, &yacc, &zacc, &xgyro, &ygyro, &zgyro, &xmag, &ymag, &zmag, &abs_pressure,
                   &diff_pressure, &pressure_alt, &temperature})
    *v = r.f32();
  fields_updated = r.u16();
  id = r.u8();
}

void Timesync::serialize(std::uint8_t* out) const {
  Writer w(out);
  w.i64(tc1);
  w.i64(ts1);
  w.u8(target_system);
  w.u8(target_component);
}
void Timesync::deserialize(const std::uint8_t* in) {
  Reader r(in);
  tc1 = r.i64();
  ts1 = r.i64();
  target_system = r.u8();
  target_component = r.u8();
}

}  // namespace racer::link
