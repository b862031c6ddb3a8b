#include "racer/link/offboard_client.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "memory_transport.h"
#include "racer/link/frames.h"

namespace racer::link {
namespace {

using testing::MemoryLink;

constexpr std::uint8_t kAutopilotSystem = 7;
constexpr std::uint8_t kAutopilotComponent = 1;
constexpr double kFloatTol = 1e-6;  // values pass through float32 on the wire

core::QuadrotorParams racerQuad() {
  core::QuadrotorParams p;
  p.mass = 1.0;
  p.gravity = 9.81;
  p.thrust_min = 0.5;
  p.thrust_max = 29.0;
  return p;
}

/// The autopilot side of a MemoryLink: writes frames into the client's inbox, decodes its output.
class FakeAutopilot {
 public:
  explicit FakeAutopilot(MemoryLink& link) : link_(link) {}
  template <typename M>
  void send(const M& message, std::uint8_t sysid = kAutopilotSystem) {
    std::vector<std::uint8_t> bytes;
    encodeMessage(message, seq_++, sysid, kAutopilotComponent, &bytes);
    link_.b.send(bytes.data(), bytes.size());
  }
  void heartbeat(bool armed = false, bool offboard = false) {
    Heartbeat hb;
    hb.type = kMavTypeQuadrotor;
    hb.autopilot = kMavAutopilotPx4;
    hb.base_mode = kMavModeFlagCustomModeEnabled | (armed ? kMavModeFlagSafetyArmed : 0);
    hb.custom_mode = (offboard ? kPx4CustomMainModeOffboard : 3u) << 16;
    send(hb);
  }
  void odometry(const Eigen::Vector3d& p_world, const Eigen::Vector3d& v_world,
                std::uint64_t time_usec, std::uint8_t reset_counter = 0) {
    OdometrySample s;
    s.p_world = p_world;
    s.v_world = v_world;
    s.time_usec = time_usec;
    s.reset_counter = reset_counter;
    send(messageFromOdometry(s));
  }
  /// Every frame the client sent so far.
  std::vector<Frame> received() {
    std::vector<Frame> frames;
    std::uint8_t buffer[2048];
    for (long n; (n = link_.b.receive(buffer, sizeof buffer, 0)) > 0;) {
      parser_.push(buffer, static_cast<std::size_t>(n), &frames);
      parser_.endOfPacket(&frames);
    }
    return frames;
  }

 private:
  MemoryLink& link_;
  Parser parser_;
  std::uint8_t seq_ = 0;
};

TEST(ThrustMap, DefaultHoverThrottleAndClamping) {
  const ThrustMap map(racerQuad());
  EXPECT_NEAR(map.hoverThrottle(), 9.81 / 29.0, 1e-12);  // m g / thrust_max
  EXPECT_NEAR(map.throttleFromThrust(9.81), map.hoverThrottle(), 1e-12);
  EXPECT_NEAR(map.throttleFromThrust(29.0), 1.0, 1e-12);
  EXPECT_EQ(map.throttleFromThrust(40.0), 1.0);
  EXPECT_EQ(map.throttleFromThrust(-1.0), 0.0);
  EXPECT_NEAR(map.thrustFromThrottle(map.throttleFromThrust(12.3)), 12.3, 1e-12);
  const ThrustMap measured(racerQuad(), 0.5);  // a measured hover throttle
  EXPECT_NEAR(measured.throttleFromThrust(9.81), 0.5, 1e-12);
  EXPECT_NEAR(measured.throttleFromThrust(9.81 * 1.5), 0.75, 1e-12);
}

TEST(OffboardClient, HeartbeatAtOneHertzAndNoCommandsUnlessAsked) {
  MemoryLink link;
  OffboardClient client(link.a, racerQuad());
  FakeAutopilot autopilot(link);
  constexpr double kStep = 0.01;
  for (int i = 0; i <= 350; ++i) client.poll(i * kStep);  // t = 0 .. 3.5 s
  const std::vector<Frame> sent = autopilot.received();
  ASSERT_EQ(sent.size(), 4u);  // t = 0, 1, 2, 3
  for (const Frame& f : sent) {
    EXPECT_EQ(f.msgid, Heartbeat::kId);
    EXPECT_EQ(f.sysid, 1);
    EXPECT_EQ(f.compid, 191);
    Heartbeat hb;
    ASSERT_TRUE(decodeMessage(f, &hb));
    EXPECT_EQ(hb.type, kMavTypeOnboardController);
    EXPECT_EQ(hb.autopilot, kMavAutopilotInvalid);
  }
  EXPECT_EQ(sent[3].seq, 3);
  EXPECT_EQ(client.stats().heartbeats_sent, 4u);
  EXPECT_EQ(client.stats().commands_sent, 0u);
  // Without a known autopilot nothing but heartbeats can go out.
  EXPECT_FALSE(client.sendBodyRateThrust(Eigen::Vector3d::Zero(), 9.81, 3.5));
  EXPECT_FALSE(client.requestArm(true, 3.5));
}

TEST(OffboardClient, LearnsAutopilotTracksOdometryAgeAndFailsafes) {
  MemoryLink link;
  OffboardClient client(link.a, racerQuad());
  FakeAutopilot autopilot(link);
  EXPECT_EQ(client.checkFailsafe(0.0).reason, FailsafeReason::kHeartbeatLost);

  autopilot.heartbeat();
  autopilot.odometry(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(0.5, 0, 0), 1000000);
  client.poll(10.0);
  ASSERT_TRUE(client.autopilotKnown());
  EXPECT_EQ(client.targetSystem(), kAutopilotSystem);
  ASSERT_TRUE(client.latestOdometry().has_value());
  const OdometrySample& s = *client.latestOdometry();
  EXPECT_TRUE(s.p_world.isApprox(Eigen::Vector3d(1, 2, 3), kFloatTol));
  EXPECT_TRUE(s.v_world.isApprox(Eigen::Vector3d(0.5, 0, 0), kFloatTol));
  EXPECT_EQ(s.t_receive, 10.0);
  EXPECT_EQ(client.checkFailsafe(10.05).reason, FailsafeReason::kNone);
  EXPECT_NEAR(client.odometryAge(10.05), 0.05, 1e-12);

  const FailsafeStatus stale = client.checkFailsafe(10.101);  // > 100 ms
  EXPECT_EQ(stale.reason, FailsafeReason::kOdometryStale);
  EXPECT_NE(stale.message.find("0.101"), std::string::npos) << stale.message;
  // No heartbeat for more than kHeartbeatTimeout (0.95 s).
  EXPECT_NE(client.checkFailsafe(10.0 + kHeartbeatTimeout - 1e-6).reason,
            FailsafeReason::kHeartbeatLost);
  const FailsafeStatus lost = client.checkFailsafe(10.0 + kHeartbeatTimeout + 1e-6);
  EXPECT_EQ(lost.reason, FailsafeReason::kHeartbeatLost);
  EXPECT_STREQ(toString(lost.reason), "heartbeat_lost");
  EXPECT_EQ(lost.message.find("stream it faster"), std::string::npos) << lost.message;

  // Another system's odometry is ignored.
  autopilot.odometry(Eigen::Vector3d(9, 9, 9), Eigen::Vector3d::Zero(), 1100000);
  OdometrySample other;
  std::vector<std::uint8_t> bytes;
  encodeMessage(messageFromOdometry(other), 0, 42, 1, &bytes);
  link.b.send(bytes.data(), bytes.size());
  client.poll(10.2);
  EXPECT_EQ(client.stats().foreign_frames, 1u);
}

TEST(OffboardClient, AHeartbeatSlowerThanTheTimeoutIsNamedInTheFailsafe) {
  // PX4's default 1 Hz heartbeat against the 0.95 s timeout: the failsafe says what to change.
  MemoryLink link;
  OffboardClient client(link.a, racerQuad());
  FakeAutopilot autopilot(link);
  autopilot.heartbeat();
  client.poll(10.0);
  autopilot.heartbeat();
  client.poll(11.0);
  EXPECT_NEAR(client.heartbeatInterval(), 1.0, 1e-12);
  const FailsafeStatus lost = client.checkFailsafe(11.0 + kHeartbeatTimeout + 0.01);
  ASSERT_EQ(lost.reason, FailsafeReason::kHeartbeatLost);
  EXPECT_NE(lost.message.find("every 1.000 s: stream it faster"), std::string::npos)
      << lost.message;
}

TEST(OffboardClient, OdometryJumpIsLatchedUntilAcknowledged) {
  MemoryLink link;
  OffboardClientOptions options;
  options.odometry_jump_bound = 1.0;
  OffboardClient client(link.a, racerQuad(), options);
  FakeAutopilot autopilot(link);
  autopilot.heartbeat();
  // Moving at 2 m/s along x: 0.1 s later 0.2 m further is consistent.
  autopilot.odometry(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(2, 0, 0), 1000000);
  client.poll(1.0);
  autopilot.odometry(Eigen::Vector3d(0.2, 0, 1), Eigen::Vector3d(2, 0, 0), 1100000);
  client.poll(1.1);
  EXPECT_EQ(client.checkFailsafe(1.1).reason, FailsafeReason::kNone);
  // 1.5 m off the prediction.
  autopilot.odometry(Eigen::Vector3d(0.4, 1.5, 1), Eigen::Vector3d(2, 0, 0), 1200000);
  client.poll(1.2);
  const FailsafeStatus jump = client.checkFailsafe(1.2);
  EXPECT_EQ(jump.reason, FailsafeReason::kOdometryJump);
  EXPECT_NE(jump.message.find("1.500"), std::string::npos) << jump.message;
  client.acknowledgeOdometryJump();
  EXPECT_EQ(client.checkFailsafe(1.2).reason, FailsafeReason::kNone);
  // An estimator reset is a jump even when the position is continuous.
  autopilot.odometry(Eigen::Vector3d(0.6, 1.5, 1), Eigen::Vector3d(2, 0, 0), 1300000, 1);
  client.poll(1.3);
  EXPECT_EQ(client.checkFailsafe(1.3).reason, FailsafeReason::kOdometryJump);
  EXPECT_EQ(client.stats().odometry_jumps, 2u);
}

TEST(OffboardClient, SendsRateThrustArmAndOffboardOnRequest) {
  MemoryLink link;
  OffboardClient client(link.a, racerQuad());
  FakeAutopilot autopilot(link);
  autopilot.heartbeat();
  client.poll(2.0);
  autopilot.received();  // drop our heartbeat
  ASSERT_TRUE(client.sendBodyRateThrust(Eigen::Vector3d(0.1, 0.2, 0.3), 9.81, 2.25));
  ASSERT_TRUE(client.requestArm(true, 2.25));
  ASSERT_TRUE(client.requestOffboard(2.25));
  const std::vector<Frame> sent = autopilot.received();
  ASSERT_EQ(sent.size(), 3u);

  SetAttitudeTarget sat;
  ASSERT_TRUE(decodeMessage(sent[0], &sat));
  EXPECT_EQ(sat.target_system, kAutopilotSystem);
  EXPECT_EQ(sat.target_component, kAutopilotComponent);
  EXPECT_EQ(sat.type_mask, kAttitudeTargetIgnoreAttitude);
  EXPECT_NEAR(sat.body_roll_rate, 0.1, kFloatTol);    // FLU x = FRD x
  EXPECT_NEAR(sat.body_pitch_rate, -0.2, kFloatTol);  // FLU y = -FRD y
  EXPECT_NEAR(sat.body_yaw_rate, -0.3, kFloatTol);    // FLU z = -FRD z
  EXPECT_NEAR(sat.thrust, 9.81 / 29.0, kFloatTol);
  EXPECT_EQ(sat.time_boot_ms, 250u);  // 0.25 s after the first poll

  CommandLong arm, mode;
  ASSERT_TRUE(decodeMessage(sent[1], &arm));
  EXPECT_EQ(arm.command, kMavCmdComponentArmDisarm);
  EXPECT_EQ(arm.param[0], 1.0f);
  EXPECT_EQ(arm.target_system, kAutopilotSystem);
  ASSERT_TRUE(decodeMessage(sent[2], &mode));
  EXPECT_EQ(mode.command, kMavCmdDoSetMode);
  EXPECT_EQ(mode.param[0], 1.0f);  // MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
  EXPECT_EQ(mode.param[1], 6.0f);  // PX4 OFFBOARD
  EXPECT_EQ(client.stats().setpoints_sent, 1u);
  EXPECT_EQ(client.stats().commands_sent, 2u);

  CommandAck ack;
  ack.command = kMavCmdComponentArmDisarm;
  ack.result = kMavResultAccepted;
  autopilot.send(ack);
  autopilot.heartbeat(true, true);
  client.poll(2.3);
  ASSERT_TRUE(client.lastAck(kMavCmdComponentArmDisarm).has_value());
  EXPECT_EQ(client.lastAck(kMavCmdComponentArmDisarm)->result, kMavResultAccepted);
  EXPECT_FALSE(client.lastAck(kMavCmdDoSetMode).has_value());
  // Its arrival time (race time 0 of a flight is the offboard acceptance's arrival).
  ASSERT_TRUE(client.lastAckTime(kMavCmdComponentArmDisarm).has_value());
  EXPECT_EQ(*client.lastAckTime(kMavCmdComponentArmDisarm), 2.3);
  EXPECT_FALSE(client.lastAckTime(kMavCmdDoSetMode).has_value());
  EXPECT_TRUE(client.autopilotArmed());
  EXPECT_TRUE(client.autopilotOffboard());

  link.a.broken = true;
  EXPECT_FALSE(client.sendBodyRateThrust(Eigen::Vector3d::Zero(), 9.81, 2.4));
  EXPECT_EQ(client.stats().send_failures, 1u);
}

TEST(OffboardClient, LocalPositionAndAttitudeFallback) {
  MemoryLink link;
  OffboardClient client(link.a, racerQuad());
  FakeAutopilot autopilot(link);
  autopilot.heartbeat();
  AttitudeQuaternion att;  // NED identity: nose north = world yaw +90 deg
  att.rollspeed = 0.5f;
  autopilot.send(att);
  LocalPositionNed lpn;
  lpn.time_boot_ms = 1500;
  lpn.x = 4, lpn.y = 5, lpn.z = -2;  // 4 m north, 5 m east, 2 m up
  lpn.vz = -1;                       // climbing
  autopilot.send(lpn);
  client.poll(3.0);
  ASSERT_TRUE(client.latestOdometry().has_value());
  const OdometrySample& s = *client.latestOdometry();
  EXPECT_EQ(s.source, OdometrySample::Source::kLocalPositionAttitude);
  EXPECT_EQ(s.time_usec, 1500000u);
  EXPECT_TRUE(s.p_world.isApprox(Eigen::Vector3d(5, 4, 2), kFloatTol));
  EXPECT_TRUE(s.v_world.isApprox(Eigen::Vector3d(0, 0, 1), kFloatTol));
  EXPECT_TRUE(
      (s.world_q_body * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), kFloatTol));
  EXPECT_TRUE(s.omega_body.isApprox(Eigen::Vector3d(0.5, 0, 0), kFloatTol));
}

TEST(OffboardClient, GarbageOnTheLinkIsCountedNotFatal) {
  MemoryLink link;
  OffboardClient client(link.a, racerQuad());
  FakeAutopilot autopilot(link);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int k = 0; k < 50; ++k) {
    std::vector<std::uint8_t> noise(200);
    for (auto& b : noise) b = static_cast<std::uint8_t>(byte(rng) % 3 == 0 ? 0xFD : byte(rng));
    link.b.send(noise.data(), noise.size());
  }
  autopilot.heartbeat();
  autopilot.odometry(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d::Zero(), 1);
  client.poll(1.0);
  EXPECT_TRUE(client.autopilotKnown());
  EXPECT_TRUE(client.latestOdometry().has_value());
  const OffboardClientStats stats = client.stats();
  EXPECT_EQ(stats.parser.frames, 2u);
  EXPECT_GT(stats.parser.crc_errors + stats.parser.unknown_ids + stats.parser.truncated, 0u);
}

TEST(OdometryConversion, BodyAndLocalVelocityFramesOnRotatedAttitude) {
  // Nose along world +y (north), rolled 45 deg, moving east at 1 m/s, climbing 0.5 m/s.
  OdometrySample s;
  s.p_world = Eigen::Vector3d(1, 2, 3);
  s.v_world = Eigen::Vector3d(1, 0, 0.5);
  s.world_q_body = Eigen::AngleAxisd(std::acos(-1.0) / 2, Eigen::Vector3d::UnitZ()) *
                   Eigen::AngleAxisd(std::acos(-1.0) / 4, Eigen::Vector3d::UnitX());
  s.omega_body = Eigen::Vector3d(0.1, 0.2, 0.3);
  const Odometry m = messageFromOdometry(s);
  EXPECT_EQ(m.child_frame_id, kMavFrameBodyFrd);
  EXPECT_NEAR(m.x, 2.0, kFloatTol);  // north
  EXPECT_NEAR(m.y, 1.0, kFloatTol);  // east
  EXPECT_NEAR(m.z, -3.0, kFloatTol);
  // Body FRD velocity: forward (north) component 0; the east motion lies in the rolled y-z plane.
  const Eigen::Vector3d v_frd(m.vx, m.vy, m.vz);
  EXPECT_NEAR(v_frd.norm(), s.v_world.norm(), kFloatTol);
  EXPECT_NEAR(m.vx, 0.0, kFloatTol);
  EXPECT_NEAR(m.rollspeed, 0.1, kFloatTol);
  EXPECT_NEAR(m.pitchspeed, -0.2, kFloatTol);
  EXPECT_NEAR(m.yawspeed, -0.3, kFloatTol);
  OdometrySample back;
  ASSERT_TRUE(odometryFromMessage(m, &back));
  EXPECT_TRUE(back.p_world.isApprox(s.p_world, kFloatTol));
  EXPECT_TRUE(back.v_world.isApprox(s.v_world, kFloatTol));
  EXPECT_NEAR(std::abs(back.world_q_body.dot(s.world_q_body)), 1.0, kFloatTol);
  EXPECT_TRUE(back.omega_body.isApprox(s.omega_body, kFloatTol));

  // The same motion with the velocity in LOCAL_NED: east 1, up 0.5 -> (0, 1, -0.5).
  Odometry local = m;
  local.child_frame_id = kMavFrameLocalNed;
  local.vx = 0.0f, local.vy = 1.0f, local.vz = -0.5f;
  ASSERT_TRUE(odometryFromMessage(local, &back));
  EXPECT_TRUE(back.v_world.isApprox(s.v_world, kFloatTol));
  // Unsupported frames and unusable quaternions are refused.
  Odometry global = m;
  global.frame_id = 0;  // MAV_FRAME_GLOBAL
  EXPECT_FALSE(odometryFromMessage(global, &back));
  Odometry zero_q = m;
  zero_q.q = {0, 0, 0, 0};
  EXPECT_FALSE(odometryFromMessage(zero_q, &back));
}

TEST(OffboardClient, InvalidOptionsThrow) {
  MemoryLink link;
  OffboardClientOptions options;
  options.odometry_timeout = 0.0;
  std::string why;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_EQ(why.rfind("odometry_timeout", 0), 0u);
  EXPECT_THROW(OffboardClient(link.a, racerQuad(), options), std::invalid_argument);
}

}  // namespace
}  // namespace racer::link
