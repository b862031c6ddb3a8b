#include "racer/link/mavlink.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "racer/link/messages.h"

namespace racer::link {
namespace {

// CRC_EXTRA from a message definition, as the MAVLink generator computes it: CRC-16/MCRF4XX over
// "NAME " and, for each base (non-extension) field in wire order, "type " "name " and the array
// length byte for arrays; then low byte XOR high byte.
struct FieldDef {
  const char* type;
  const char* name;
  int array_length;  // 0: scalar
};
std::uint8_t crcExtraOf(const std::string& message, const std::vector<FieldDef>& fields) {
  auto add = [](const std::string& s, std::uint16_t crc) {
    return crcCalculate(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), crc);
  };
  std::uint16_t crc = add(message + " ", 0xFFFF);
  for (const FieldDef& f : fields) {
    crc = add(std::string(f.type) + " ", crc);
    crc = add(std::string(f.name) + " ", crc);
    if (f.array_length > 0) crc = crcAccumulate(static_cast<std::uint8_t>(f.array_length), crc);
  }
  return static_cast<std::uint8_t>((crc & 0xFF) ^ (crc >> 8));
}

TEST(Crc, Mcrf4xxCheckValue) {
  // The catalogue check value of CRC-16/MCRF4XX: crc("123456789") = 0x6F91.
  const char* text = "123456789";
  EXPECT_EQ(crcCalculate(reinterpret_cast<const std::uint8_t*>(text), 9), 0x6F91);
}

TEST(Crc, CrcExtraMatchesMessageDefinitions) {
  // Field lists in wire order (common.xml / minimal.xml, sorted by type size).
  EXPECT_EQ(Heartbeat::kCrcExtra, crcExtraOf("HEARTBEAT", {{"uint32_t", "custom_mode", 0},
                                                           {"uint8_t", "type", 0},
                                                           {"uint8_t", "autopilot", 0},
                                                           {"uint8_t", "base_mode", 0},
                                                           {"uint8_t", "system_status", 0},
                                                           {"uint8_t", "mavlink_version", 0}}));
  EXPECT_EQ(AttitudeQuaternion::kCrcExtra,
            crcExtraOf("ATTITUDE_QUATERNION", {{"uint32_t", "time_boot_ms", 0},
                                               {"float", "q1", 0},
                                               {"float", "q2", 0},
                                               {"float", "q3", 0},
                                               {"float", "q4", 0},
                                               {"float", "rollspeed", 0},
                                               {"float", "pitchspeed", 0},
                                               {"float", "yawspeed", 0}}));
  EXPECT_EQ(LocalPositionNed::kCrcExtra,
            crcExtraOf("LOCAL_POSITION_NED", {{"uint32_t", "time_boot_ms", 0},
                                              {"float", "x", 0},
                                              {"float", "y", 0},
                                              {"float", "z", 0},
                                              {"float", "vx", 0},
                                              {"float", "vy", 0},
                                              {"float", "vz", 0}}));
  EXPECT_EQ(Odometry::kCrcExtra, crcExtraOf("ODOMETRY", {{"uint64_t", "time_usec", 0},
                                                         {"float", "x", 0},
                                                         {"float", "y", 0},
                                                         {"float", "z", 0},
                                                         {"float", "q", 4},
                                                         {"float", "vx", 0},
                                                         {"float", "vy", 0},
                                                         {"float", "vz", 0},
                                                         {"float", "rollspeed", 0},
                                                         {"float", "pitchspeed", 0},
                                                         {"float", "yawspeed", 0},
                                                         {"float", "pose_covariance", 21},
                                                         {"float", "velocity_covariance", 21},
                                                         {"uint8_t", "frame_id", 0},
                                                         {"uint8_t", "child_frame_id", 0}}));
  EXPECT_EQ(CommandLong::kCrcExtra, crcExtraOf("COMMAND_LONG", {{"float", "param1", 0},
                                                                {"float", "param2", 0},
                                                                {"float", "param3", 0},
                                                                {"float", "param4", 0},
                                                                {"float", "param5", 0},
                                                                {"float", "param6", 0},
                                                                {"float", "param7", 0},
                                                                {"uint16_t", "command", 0},
                                                                {"uint8_t", "target_system", 0},
                                                                {"uint8_t", "target_component", 0},
                                                                {"uint8_t", "confirmation", 0}}));
  EXPECT_EQ(CommandAck::kCrcExtra,
            crcExtraOf("COMMAND_ACK", {{"uint16_t", "command", 0}, {"uint8_t", "result", 0}}));
  EXPECT_EQ(SetAttitudeTarget::kCrcExtra,
            crcExtraOf("SET_ATTITUDE_TARGET", {{"uint32_t", "time_boot_ms", 0},
                                               {"float", "q", 4},
                                               {"float", "body_roll_rate", 0},
                                               {"float", "body_pitch_rate", 0},
                                               {"float", "body_yaw_rate", 0},
                                               {"float", "thrust", 0},
                                               {"uint8_t", "target_system", 0},
                                               {"uint8_t", "target_component", 0},
                                               {"uint8_t", "type_mask", 0}}));
  EXPECT_EQ(SetPositionTargetLocalNed::kCrcExtra,
            crcExtraOf("SET_POSITION_TARGET_LOCAL_NED", {{"uint32_t", "time_boot_ms", 0},
                                                         {"float", "x", 0},
                                                         {"float", "y", 0},
                                                         {"float", "z", 0},
                                                         {"float", "vx", 0},
                                                         {"float", "vy", 0},
                                                         {"float", "vz", 0},
                                                         {"float", "afx", 0},
                                                         {"float", "afy", 0},
                                                         {"float", "afz", 0},
                                                         {"float", "yaw", 0},
                                                         {"float", "yaw_rate", 0},
                                                         {"uint16_t", "type_mask", 0},
                                                         {"uint8_t", "target_system", 0},
                                                         {"uint8_t", "target_component", 0},
                                                         {"uint8_t", "coordinate_frame", 0}}));
  EXPECT_EQ(HighresImu::kCrcExtra, crcExtraOf("HIGHRES_IMU", {{"uint64_t", "time_usec", 0},
                                                              {"float", "xacc", 0},
                                                              {"float", "yacc", 0},
                                                              {"float", "zacc", 0},
                                                              {"float", "xgyro", 0},
                                                              {"float", "ygyro", 0},
                                                              {"float", "zgyro", 0},
                                                              {"float", "xmag", 0},
                                                              {"float", "ymag", 0},
                                                              {"float", "zmag", 0},
                                                              {"float", "abs_pressure", 0},
                                                              {"float", "diff_pressure", 0},
                                                              {"float", "pressure_alt", 0},
                                                              {"float", "temperature", 0},
                                                              {"uint16_t", "fields_updated", 0}}));
  EXPECT_EQ(Timesync::kCrcExtra,
            crcExtraOf("TIMESYNC", {{"int64_t", "tc1", 0}, {"int64_t", "ts1", 0}}));
}

std::vector<std::uint8_t> heartbeatFrame(std::uint8_t seq, std::uint8_t sysid = 1,
                                         std::uint8_t compid = 1) {
  Heartbeat hb;
  hb.custom_mode = 0x00060000;
  hb.type = kMavTypeQuadrotor;
  hb.autopilot = kMavAutopilotPx4;
  hb.base_mode = 129;
  hb.system_status = kMavStateActive;
  std::vector<std::uint8_t> bytes;
  encodeMessage(hb, seq, sysid, compid, &bytes);
  return bytes;
}

// Writes the HEARTBEAT checksum of frame[0, header + payload_length) (CRC_EXTRA included) at
// frame[header + payload_length], for frames edited by hand.
void setHeartbeatChecksum(std::vector<std::uint8_t>* frame, std::size_t payload_length) {
  std::uint16_t crc = crcCalculate(frame->data() + 1, kMavlinkHeaderLength - 1 + payload_length);
  crc = crcAccumulate(Heartbeat::kCrcExtra, crc);
  (*frame)[kMavlinkHeaderLength + payload_length] = crc & 0xFF;
  (*frame)[kMavlinkHeaderLength + payload_length + 1] = crc >> 8;
}

TEST(Encode, HeaderLayoutAndChecksum) {
  const std::vector<std::uint8_t> bytes = heartbeatFrame(7, 42, 200);
  ASSERT_EQ(bytes.size(), kMavlinkHeaderLength + 9 + kMavlinkChecksumLength);
  EXPECT_EQ(bytes[0], 0xFD);
  EXPECT_EQ(bytes[1], 9);  // last byte mavlink_version = 3 is non-zero: no truncation
  EXPECT_EQ(bytes[2], 0);
  EXPECT_EQ(bytes[3], 0);
  EXPECT_EQ(bytes[4], 7);
  EXPECT_EQ(bytes[5], 42);
  EXPECT_EQ(bytes[6], 200);
  EXPECT_EQ(bytes[7] | (bytes[8] << 8) | (bytes[9] << 16), 0);
  // custom_mode little-endian first (largest type first).
  EXPECT_EQ(bytes[10], 0x00);
  EXPECT_EQ(bytes[12], 0x06);
  std::uint16_t crc = crcCalculate(bytes.data() + 1, kMavlinkHeaderLength - 1 + 9);
  crc = crcAccumulate(Heartbeat::kCrcExtra, crc);
  EXPECT_EQ(bytes[19], crc & 0xFF);
  EXPECT_EQ(bytes[20], crc >> 8);
}

TEST(Encode, TruncatesTrailingZerosKeepingOneByte) {
  std::vector<std::uint8_t> bytes;
  Heartbeat zero;
  zero.mavlink_version = 0;
  encodeMessage(zero, 0, 1, 1, &bytes);
  EXPECT_EQ(bytes[1], 1);  // all-zero payload keeps one byte
  EXPECT_EQ(bytes.size(), kMavlinkHeaderLength + 1 + kMavlinkChecksumLength);

  bytes.clear();
  Odometry odometry;  // extensions zero and covariances zero -> truncated after child_frame_id
  odometry.x = 1.0f;
  encodeMessage(odometry, 0, 1, 1, &bytes);
  EXPECT_EQ(bytes[1], 230);
  EXPECT_EQ(bytes[7] | (bytes[8] << 8) | (bytes[9] << 16), 331);

  Parser parser;
  std::vector<Frame> frames;
  parser.push(bytes.data(), bytes.size(), &frames);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].wire_length, 230);
  EXPECT_EQ(frames[0].payload.size(), Odometry::kMaxLength);  // zero-filled
  Odometry decoded;
  ASSERT_TRUE(decodeMessage(frames[0], &decoded));
  EXPECT_EQ(decoded.x, 1.0f);
  EXPECT_EQ(decoded.frame_id, kMavFrameLocalNed);
  EXPECT_EQ(decoded.child_frame_id, kMavFrameBodyFrd);
  EXPECT_EQ(decoded.quality, 0);
}

TEST(Encode, UnknownIdIsRefused) {
  std::vector<std::uint8_t> bytes;
  const std::uint8_t payload[4] = {1, 2, 3, 4};
  EXPECT_FALSE(encodeFrame(0, 1, 1, 999999, payload, 4, &bytes));
  EXPECT_TRUE(bytes.empty());
}

TEST(RoundTrip, EveryMessageEveryField) {
  std::vector<std::uint8_t> bytes;
  AttitudeQuaternion att;
  att.time_boot_ms = 123456;
  att.q1 = 0.5f, att.q2 = -0.5f, att.q3 = 0.25f, att.q4 = 0.125f;
  att.rollspeed = 1.5f, att.pitchspeed = -2.5f, att.yawspeed = 3.5f;
  att.repr_offset_q = {0.1f, 0.2f, 0.3f, 0.4f};
  encodeMessage(att, 1, 1, 1, &bytes);
  SetAttitudeTarget sat;
  sat.time_boot_ms = 77;
  sat.q = {1, 0, 0, 0};
  sat.body_roll_rate = 0.1f, sat.body_pitch_rate = -0.2f, sat.body_yaw_rate = 0.3f;
  sat.thrust = 0.42f;
  sat.target_system = 1, sat.target_component = 1, sat.type_mask = 128;
  sat.thrust_body = {0, 0, -0.5f};
  encodeMessage(sat, 2, 1, 191, &bytes);
  CommandAck ack;
  ack.command = 400, ack.result = 4, ack.progress = 50, ack.result_param2 = -7;
  ack.target_system = 9, ack.target_component = 8;
  encodeMessage(ack, 3, 1, 1, &bytes);
  Timesync ts;
  ts.tc1 = -1234567890123LL, ts.ts1 = 9876543210LL, ts.target_system = 3;
  encodeMessage(ts, 4, 1, 1, &bytes);
  HighresImu imu;
  imu.time_usec = 1ULL << 40, imu.zacc = -9.81f, imu.fields_updated = 0x1FFF, imu.id = 2;
  encodeMessage(imu, 5, 1, 1, &bytes);

  Parser parser;
  std::vector<Frame> frames;
  for (std::uint8_t b : bytes) parser.push(&b, 1, &frames);  // byte-by-byte streaming
  ASSERT_EQ(frames.size(), 5u);
  EXPECT_EQ(parser.stats().frames, 5u);
  EXPECT_EQ(parser.stats().crc_errors, 0u);

  AttitudeQuaternion a;
  ASSERT_TRUE(decodeMessage(frames[0], &a));
  EXPECT_EQ(a.time_boot_ms, 123456u);
  EXPECT_EQ(a.q1, 0.5f);
  EXPECT_EQ(a.q4, 0.125f);
  EXPECT_EQ(a.yawspeed, 3.5f);
  EXPECT_EQ(a.repr_offset_q[3], 0.4f);
  SetAttitudeTarget s;
  ASSERT_TRUE(decodeMessage(frames[1], &s));
  EXPECT_EQ(frames[1].compid, 191);
  EXPECT_EQ(s.thrust, 0.42f);
  EXPECT_EQ(s.body_pitch_rate, -0.2f);
  EXPECT_EQ(s.type_mask, 128);
  EXPECT_EQ(s.thrust_body[2], -0.5f);
  CommandAck c;
  ASSERT_TRUE(decodeMessage(frames[2], &c));
  EXPECT_EQ(c.command, 400);
  EXPECT_EQ(c.result_param2, -7);
  EXPECT_EQ(c.target_component, 8);
  Timesync t;
  ASSERT_TRUE(decodeMessage(frames[3], &t));
  EXPECT_EQ(t.tc1, -1234567890123LL);
  EXPECT_EQ(t.ts1, 9876543210LL);
  HighresImu i;
  ASSERT_TRUE(decodeMessage(frames[4], &i));
  EXPECT_EQ(i.time_usec, 1ULL << 40);
  EXPECT_EQ(i.zacc, -9.81f);
  EXPECT_EQ(i.fields_updated, 0x1FFF);
  EXPECT_EQ(i.id, 2);
  EXPECT_FALSE(decodeMessage(frames[4], &t));  // wrong id
}

TEST(Parser, ResynchronisesAfterGarbage) {
  std::vector<std::uint8_t> bytes = {0x00, 0x11, 0xFD, 0x05, 0xFD, 0x22};  // fake STX inside
  const auto good = heartbeatFrame(0);
  bytes.insert(bytes.end(), good.begin(), good.end());
  {
    // The fake header at byte 4 announces 0x22 payload bytes: the good frame behind it comes out
    // once enough bytes have arrived to reject the fake,
    Parser parser;
    std::vector<Frame> frames;
    parser.push(bytes.data(), bytes.size(), &frames);
    EXPECT_TRUE(frames.empty());
    // here: two more frames, 2 + 21 + 2 * 21 >= 10 + 0x22 + 2 bytes after the fake STX.
    for (std::uint8_t seq : {1, 2}) {
      const auto next = heartbeatFrame(seq);
      parser.push(next.data(), next.size(), &frames);
    }
    ASSERT_EQ(frames.size(), 3u);
    EXPECT_EQ(frames[0].seq, 0);
    EXPECT_EQ(frames[2].seq, 2);
    EXPECT_EQ(parser.stats().garbage_bytes, 4u);  // 0x00 0x11 and the bytes after each fake STX
    EXPECT_EQ(parser.stats().crc_errors + parser.stats().unknown_ids, 2u);
  }
  {
    // ... or at once when the bytes were one datagram.
    Parser parser;
    std::vector<Frame> frames;
    parser.push(bytes.data(), bytes.size(), &frames);
    parser.endOfPacket(&frames);
    ASSERT_EQ(frames.size(), 1u);
    EXPECT_EQ(frames[0].seq, 0);
    EXPECT_GE(parser.stats().truncated, 1u);  // the fake at byte 4 (the CRC may hold 0xFD too)
  }
}

TEST(Parser, CountsCrcErrorsAndFindsFollowingFrame) {
  auto bad = heartbeatFrame(0);
  bad[12] ^= 0x40;  // corrupt the payload
  const auto good = heartbeatFrame(1);
  std::vector<std::uint8_t> bytes = bad;
  bytes.insert(bytes.end(), good.begin(), good.end());
  Parser parser;
  std::vector<Frame> frames;
  parser.push(bytes.data(), bytes.size(), &frames);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].seq, 1);
  EXPECT_EQ(parser.stats().crc_errors, 1u);
}

TEST(Parser, CountsUnknownIdsAndUnsupportedFlags) {
  std::vector<std::uint8_t> unknown = heartbeatFrame(0);
  unknown[7] = 0x39;  // msgid 12345 (0x3039), not in the codec
  unknown[8] = 0x30;
  std::vector<std::uint8_t> bytes = unknown;
  // A signed frame: incompat flag 0x01 and 13 signature bytes; the checksum is recomputed so
  // only the flag makes it unsupported.
  std::vector<std::uint8_t> signed_frame = heartbeatFrame(1);
  signed_frame[2] = kMavlinkIncompatSigned;
  setHeartbeatChecksum(&signed_frame, 9);
  signed_frame.insert(signed_frame.end(), kMavlinkSignatureLength, 0xAB);
  bytes.insert(bytes.end(), signed_frame.begin(), signed_frame.end());
  const auto good = heartbeatFrame(2);
  bytes.insert(bytes.end(), good.begin(), good.end());
  Parser parser;
  std::vector<Frame> frames;
  parser.push(bytes.data(), bytes.size(), &frames);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].seq, 2);
  EXPECT_EQ(parser.stats().unknown_ids, 1u);
  EXPECT_EQ(parser.stats().unsupported, 1u);
}

// mavlink_parser_fuzz finding: a frame whose payload length is 0 (v2 truncation always keeps
// one byte) with a valid checksum is malformed, not a HEARTBEAT of zeros; the next good frame
// is still found.
TEST(Parser, ZeroLengthPayloadIsALengthError) {
  // The fuzzer's input: STX, len 0, flags 0, seq 0, sysid 0xfd, compid 0xf3, msgid 0, checksum.
  std::vector<std::uint8_t> bytes = {kMavlinkV2Stx, 0, 0, 0, 0, 0xFD, 0xF3, 0, 0, 0, 0, 0};
  setHeartbeatChecksum(&bytes, 0);
  const auto good = heartbeatFrame(4);
  bytes.insert(bytes.end(), good.begin(), good.end());
  Parser parser;
  std::vector<Frame> frames;
  parser.push(bytes.data(), bytes.size(), &frames);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].seq, 4);
  EXPECT_EQ(parser.stats().length_errors, 1u);
}

TEST(Parser, CountsSequenceGapsPerSenderWithWrap) {
  Parser parser;
  std::vector<Frame> frames;
  for (int seq : {250, 251, 255, 0, 3}) {  // gaps: 252..254 (3), 1..2 (2); 255 -> 0 is no gap
    const auto f = heartbeatFrame(static_cast<std::uint8_t>(seq), 1, 1);
    parser.push(f.data(), f.size(), &frames);
  }
  for (int seq : {10, 11, 12}) {  // a second sender without gaps
    const auto f = heartbeatFrame(static_cast<std::uint8_t>(seq), 2, 1);
    parser.push(f.data(), f.size(), &frames);
  }
  EXPECT_EQ(frames.size(), 8u);
  EXPECT_EQ(parser.stats().sequence_gaps, 2u);
  EXPECT_EQ(parser.stats().frames_dropped, 5u);
  EXPECT_EQ(parser.droppedPerSender().at({1, 1}), 5u);
  EXPECT_EQ(parser.droppedPerSender().at({2, 1}), 0u);
}

TEST(Parser, TruncatedFramesWaitThenResync) {
  const auto good = heartbeatFrame(0);
  Parser parser;
  std::vector<Frame> frames;
  // Half a frame: nothing yet, nothing counted as an error.
  parser.push(good.data(), good.size() / 2, &frames);
  EXPECT_TRUE(frames.empty());
  EXPECT_EQ(parser.stats().crc_errors, 0u);
  // The cut frame is followed by a whole one: the cut one fails its CRC, the whole one is found.
  const auto next = heartbeatFrame(1);
  parser.push(next.data(), next.size(), &frames);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].seq, 1);
  EXPECT_GE(parser.stats().crc_errors, 1u);
}

TEST(Parser, RandomBytesNeverCrashAndGoodFramesSurvive) {
  std::mt19937 rng(12);  // seeded
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<int> chunk(1, 300);
  Parser parser;
  std::vector<Frame> frames;
  constexpr int kGoodFrames = 200;
  std::vector<std::uint8_t> stream;
  for (int i = 0; i < kGoodFrames; ++i) {
    const int noise = chunk(rng);
    for (int k = 0; k < noise; ++k) {
      // Bias towards STX so that fake headers are common.
      stream.push_back(k % 7 == 0 ? kMavlinkV2Stx : static_cast<std::uint8_t>(byte(rng)));
    }
    const auto f = heartbeatFrame(static_cast<std::uint8_t>(i));
    stream.insert(stream.end(), f.begin(), f.end());
  }
  // Trailing filler so that a fake header just before the last good frame is rejected.
  stream.insert(stream.end(), kMavlinkMaxFrame, 0x00);
  for (std::size_t pos = 0; pos < stream.size();) {
    const std::size_t n = std::min<std::size_t>(chunk(rng), stream.size() - pos);
    parser.push(stream.data() + pos, n, &frames);
    pos += n;
  }
  std::size_t heartbeats = 0;
  for (const Frame& f : frames)
    if (f.msgid == Heartbeat::kId && f.wire_length == 9 && f.payload[4] == kMavTypeQuadrotor)
      ++heartbeats;
  // Noise never swallows a good frame: fake headers fail their CRC or have unknown ids and the
  // parser rescans from the byte after their STX. (Noise passing a 16-bit CRC of a known id has
  // probability ~1e-11 per fake header.)
  EXPECT_EQ(heartbeats, static_cast<std::size_t>(kGoodFrames));
  EXPECT_GT(parser.stats().crc_errors + parser.stats().unknown_ids, 0u);
  EXPECT_LE(frames.size(), stream.size());
  EXPECT_EQ(parser.stats().bytes, stream.size());
}

}  // namespace
}  // namespace racer::link
