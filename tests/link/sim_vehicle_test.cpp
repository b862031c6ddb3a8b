#include "racer/link/sim_vehicle.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <memory>
#include <optional>

#include "memory_transport.h"
#include "racer/link/offboard_client.h"

namespace racer::link {
namespace {

constexpr double kStep = 0.005;          // s of simulated time per loop iteration (200 Hz)
constexpr int kDeliveryTimeoutMs = 200;  // bounded wait for a loopback datagram

core::QuadrotorParams racerQuad() {
  core::QuadrotorParams p;
  p.name = "racer";
  p.mass = 1.0;
  p.thrust_min = 0.5;
  p.thrust_max = 29.0;
  p.body_rate_max = 10.0;
  p.inertia = Eigen::Vector3d(0.0025, 0.0025, 0.0045);
  return p;
}

/// Client and simulated vehicle over IPv4 loopback UDP, stepped on simulated time.
class LoopbackFlight : public ::testing::Test {
 protected:
  void SetUp() override {
    UdpOptions vehicle_udp;
    vehicle_udp.bind_address = "127.0.0.1";  // ephemeral port, learns the client as its peer
    vehicle_transport_ = std::make_unique<UdpTransport>(vehicle_udp);
    UdpOptions client_udp;
    client_udp.bind_address = "127.0.0.1";
    client_udp.peer_address = "127.0.0.1";
    client_udp.peer_port = vehicle_transport_->localPort();
    client_transport_ = std::make_unique<UdpTransport>(client_udp);
    sim::QuadrotorState initial;
    initial.p_world = Eigen::Vector3d(0, 0, kStartHeight);
    vehicle_ = std::make_unique<SimVehicle>(*vehicle_transport_, racerQuad(), SimVehicleOptions{},
                                            initial);
    client_ = std::make_unique<OffboardClient>(*client_transport_, racerQuad());
  }

  /// One loop iteration at time t: vehicle, then client, then (if known) a hover setpoint from
  /// a PD altitude loop with zero body rates. Waits (bounded) only for datagrams that were sent.
  void iterate(double t) {
    vehicle_->update(t, client_sent_ ? kDeliveryTimeoutMs : 0);
    client_->poll(t, vehicleSent() > vehicle_seen_ ? kDeliveryTimeoutMs : 0);
    vehicle_seen_ = vehicleSent();
    if (client_->autopilotKnown() && client_->latestOdometry()) {
      const OdometrySample& s = *client_->latestOdometry();
      constexpr double kKp = 4.0, kKd = 3.0;  // 1/s^2, 1/s: damping ratio 0.75
      const double a_z = kKp * (target_height_ - s.p_world.z()) - kKd * s.v_world.z();
      const double thrust = racerQuad().mass * (racerQuad().gravity + a_z);
      client_->sendBodyRateThrust(Eigen::Vector3d::Zero(), thrust, t);
    }
    client_sent_ = clientSent() > client_seen_;
    client_seen_ = clientSent();
  }
  std::uint64_t vehicleSent() const {
    const SimVehicleStats s = vehicle_->stats();
    return s.odometry_sent + s.heartbeats_sent + s.acks_sent;
  }
  std::uint64_t clientSent() const {
    const OffboardClientStats s = client_->stats();
    return s.heartbeats_sent + s.setpoints_sent + s.commands_sent;
  }

  static constexpr double kStartHeight = 1.0;
  double target_height_ = 1.5;
  std::unique_ptr<UdpTransport> vehicle_transport_, client_transport_;
  std::unique_ptr<SimVehicle> vehicle_;
  std::unique_ptr<OffboardClient> client_;
  bool client_sent_ = false;
  std::uint64_t client_seen_ = 0, vehicle_seen_ = 0;
};

TEST_F(LoopbackFlight, ClientArmsSwitchesToOffboardAndHovers) {
  constexpr double kArmTime = 0.5;    // s: setpoints stream before offboard, as PX4 requires
  constexpr double kFlightEnd = 6.0;  // s
  int i = 0;
  for (; i * kStep < kArmTime; ++i) iterate(i * kStep);
  EXPECT_FALSE(vehicle_->offboard());
  EXPECT_TRUE(vehicle_->sim().state().p_world.isApprox(Eigen::Vector3d(0, 0, kStartHeight)));
  ASSERT_TRUE(client_->requestArm(true, i * kStep));
  ASSERT_TRUE(client_->requestOffboard(i * kStep));
  client_sent_ = true;
  client_seen_ = clientSent();
  const int setpoints_before = static_cast<int>(client_->stats().setpoints_sent);
  const double t_offboard = i * kStep;
  for (; i * kStep <= kFlightEnd; ++i) iterate(i * kStep);

  EXPECT_TRUE(vehicle_->armed());
  EXPECT_TRUE(vehicle_->offboard());
  ASSERT_TRUE(client_->lastAck(kMavCmdComponentArmDisarm).has_value());
  EXPECT_EQ(client_->lastAck(kMavCmdComponentArmDisarm)->result, kMavResultAccepted);
  ASSERT_TRUE(client_->lastAck(kMavCmdDoSetMode).has_value());
  EXPECT_EQ(client_->lastAck(kMavCmdDoSetMode)->result, kMavResultAccepted);
  EXPECT_TRUE(client_->autopilotArmed());
  EXPECT_TRUE(client_->autopilotOffboard());

  // Closed loop through MAVLink: the altitude settles at the target.
  constexpr double kHeightTol = 0.03;    // m, PD loop settles in ~3 s; 2.5 s margin
  constexpr double kVelocityTol = 0.03;  // m/s
  const sim::QuadrotorState& x = vehicle_->sim().state();
  EXPECT_NEAR(x.p_world.z(), target_height_, kHeightTol);
  EXPECT_NEAR(x.v_world.z(), 0.0, kVelocityTol);
  EXPECT_LT(x.p_world.head<2>().norm(), 1e-6);  // zero rates, level: no horizontal motion
  EXPECT_TRUE(vehicle_->sim().collisions().empty());

  // Rates: setpoints at the loop rate (>= 50 Hz), odometry at >= 100 Hz, link clean.
  const double flight = kFlightEnd - t_offboard;
  const OffboardClientStats cs = client_->stats();
  EXPECT_GE((cs.setpoints_sent - setpoints_before) / flight, 50.0);
  EXPECT_GE(cs.odometry_received / kFlightEnd, 100.0);
  EXPECT_EQ(cs.parser.crc_errors, 0u);
  EXPECT_EQ(vehicle_->stats().parser.crc_errors, 0u);
  EXPECT_EQ(client_->checkFailsafe(kFlightEnd).reason, FailsafeReason::kNone);
}

TEST_F(LoopbackFlight, SilentVehicleTripsOdometryThenHeartbeatFailsafe) {
  constexpr double kSilence = 2.5;  // s; the last heartbeat (4 Hz) before it is at t = 2.5
  int i = 0;
  for (; i * kStep < 0.5; ++i) iterate(i * kStep);
  client_->requestArm(true, i * kStep);
  client_->requestOffboard(i * kStep);
  for (; i * kStep < kSilence; ++i) iterate(i * kStep);
  ASSERT_EQ(client_->checkFailsafe(i * kStep).reason, FailsafeReason::kNone);
  vehicle_->setSilent(true, true);
  const double t_last_heartbeat = i * kStep - client_->heartbeatAge(i * kStep);
  std::optional<double> t_stale, t_lost;
  for (; i * kStep < kSilence + 2.0 && !t_lost; ++i) {
    const double t = i * kStep;
    iterate(t);
    const FailsafeReason reason = client_->checkFailsafe(t).reason;
    if (reason == FailsafeReason::kOdometryStale && !t_stale) t_stale = t;
    if (reason == FailsafeReason::kHeartbeatLost) t_lost = t;
  }
  ASSERT_TRUE(t_stale.has_value());
  ASSERT_TRUE(t_lost.has_value());
  // Odometry stale 100 ms after the last sample (one loop step of detection latency).
  EXPECT_GT(*t_stale - kSilence, 0.1 - kStep);
  EXPECT_LE(*t_stale - kSilence, 0.1 + kStep + 1e-9);
  // Heartbeat loss within 1 s of the last heartbeat: kHeartbeatTimeout after it, detected in
  // the first loop step after that.
  EXPECT_LE(*t_lost - t_last_heartbeat, 1.0);
  EXPECT_GT(*t_lost - t_last_heartbeat, kHeartbeatTimeout);
  EXPECT_LE(*t_lost, t_last_heartbeat + kHeartbeatTimeout + kStep + 1e-9);
}

TEST_F(LoopbackFlight, HeartbeatLossAloneIsDetected) {
  constexpr double kSilence = 2.5;
  int i = 0;
  for (; i * kStep < kSilence; ++i) iterate(i * kStep);
  vehicle_->setSilent(true, false);  // odometry keeps flowing
  const double t_last_heartbeat = i * kStep - client_->heartbeatAge(i * kStep);
  ASSERT_GT(t_last_heartbeat, kSilence - 1.0);
  std::optional<double> t_lost;
  for (; i * kStep < kSilence + 2.0 && !t_lost; ++i) {
    iterate(i * kStep);
    if (client_->checkFailsafe(i * kStep).reason == FailsafeReason::kHeartbeatLost)
      t_lost = i * kStep;
  }
  ASSERT_TRUE(t_lost.has_value());
  // Timeout kHeartbeatTimeout after the last heartbeat, detected in the first loop step after it.
  EXPECT_GT(*t_lost - t_last_heartbeat, kHeartbeatTimeout);
  EXPECT_LE(*t_lost, t_last_heartbeat + kHeartbeatTimeout + kStep + 1e-9);
}

TEST(SimVehicle, HoverOverALossyCorruptingLinkCountsEveryBadFrame) {
  // 10 % of packets lost and 5 % with one flipped bit, both directions, seeded. The loop must
  // neither crash nor stall, the hover must still settle, and the counters must account for
  // every bad frame: a single-bit error always fails CRC-16, so each corrupted or lost frame
  // shows up as a sequence gap at the receiver.
  testing::MemoryLink link;
  constexpr double kDrop = 0.10, kCorrupt = 0.05;
  link.a.makeLossy(kDrop, kCorrupt, 11);  // vehicle -> client
  link.b.makeLossy(kDrop, kCorrupt, 12);  // client -> vehicle
  sim::QuadrotorState initial;
  initial.p_world = Eigen::Vector3d(0, 0, 1.0);
  SimVehicle vehicle(link.a, racerQuad(), {}, initial);
  OffboardClient client(link.b, racerQuad());
  constexpr double kTargetHeight = 1.5;
  constexpr double kEnd = 8.0;
  bool commanded = false;
  int odometry_gaps = 0;
  for (int i = 0; i * kStep <= kEnd; ++i) {
    const double t = i * kStep;
    vehicle.update(t);
    client.poll(t);
    if (client.autopilotKnown() && client.latestOdometry()) {
      const OdometrySample& s = *client.latestOdometry();
      const double a_z = 4.0 * (kTargetHeight - s.p_world.z()) - 3.0 * s.v_world.z();
      client.sendBodyRateThrust(Eigen::Vector3d::Zero(), racerQuad().mass * (9.81 + a_z), t);
      // Arm / offboard are retried until the autopilot reports them (a command can be lost).
      if (t > 0.5 && (!client.autopilotArmed() || !client.autopilotOffboard()) &&
          std::fmod(t, 0.25) < kStep / 2) {
        client.requestArm(true, t);
        client.requestOffboard(t);
        commanded = true;
      }
    }
    if (client.latestOdometry() && client.odometryAge(t) > 0.1) ++odometry_gaps;
  }
  EXPECT_TRUE(commanded);
  EXPECT_TRUE(vehicle.armed());
  EXPECT_TRUE(vehicle.offboard());
  constexpr double kHeightTol = 0.05;  // m: lost setpoints hold the previous one for a step
  EXPECT_NEAR(vehicle.sim().state().p_world.z(), kTargetHeight, kHeightTol);
  EXPECT_EQ(odometry_gaps, 0);  // 200 Hz odometry with 10 % loss never leaves a 100 ms hole

  const OffboardClientStats cs = client.stats();
  const SimVehicleStats vs = vehicle.stats();
  std::cout << "vehicle->client: " << link.a.dropped << " lost, " << link.a.corrupted
            << " corrupted; client counted " << cs.parser.frames_dropped << " dropped, "
            << cs.parser.crc_errors << " CRC errors\nclient->vehicle: " << link.b.dropped
            << " lost, " << link.b.corrupted << " corrupted; vehicle counted "
            << vs.parser.frames_dropped << " dropped, " << vs.parser.crc_errors << " CRC errors\n";
  EXPECT_GT(link.a.corrupted, 0u);
  EXPECT_GT(link.b.corrupted, 0u);
  // Every corrupted packet is rejected: CRC error, unknown id, bad STX or truncated length.
  EXPECT_GE(
      cs.parser.crc_errors + cs.parser.unknown_ids + cs.parser.truncated + cs.parser.garbage_bytes,
      link.a.corrupted);
  EXPECT_GE(
      vs.parser.crc_errors + vs.parser.unknown_ids + vs.parser.truncated + vs.parser.garbage_bytes,
      link.b.corrupted);
  // Frames lost or rejected = gaps in seq; the last few may not be revealed yet.
  constexpr std::uint64_t kUnrevealedTail = 3;
  EXPECT_LE(cs.parser.frames_dropped, link.a.dropped + link.a.corrupted);
  EXPECT_GE(cs.parser.frames_dropped + kUnrevealedTail, link.a.dropped + link.a.corrupted);
  EXPECT_LE(vs.parser.frames_dropped, link.b.dropped + link.b.corrupted);
  EXPECT_GE(vs.parser.frames_dropped + kUnrevealedTail, link.b.dropped + link.b.corrupted);
}

TEST(SimVehicle, OdometryModelShapesWhatIsSent) {
  testing::MemoryLink link;
  sim::QuadrotorState initial;
  initial.p_world = Eigen::Vector3d(0, 0, 2);
  SimVehicle vehicle(link.a, racerQuad(), {}, initial);
  const Eigen::Vector3d kBias(0.5, -0.25, 0.1);  // m
  vehicle.setOdometryModel([&](const OdometrySample& truth) {
    OdometrySample measured = truth;
    measured.p_world += kBias;
    return measured;
  });
  OffboardClient client(link.b, racerQuad());
  vehicle.update(0.0);
  client.poll(0.0);
  ASSERT_TRUE(client.latestOdometry().has_value());
  EXPECT_TRUE(client.latestOdometry()->p_world.isApprox(initial.p_world + kBias, 1e-6));
  vehicle.update(0.25);
  client.poll(0.25);
  EXPECT_EQ(client.latestOdometry()->time_usec, 250000u);  // vehicle clock since t0
}

TEST(SimVehicle, OffboardNeedsStreamingSetpointsAndEndsWhenTheyStop) {
  testing::MemoryLink link;
  SimVehicle vehicle(link.a, racerQuad());
  OffboardClient client(link.b, racerQuad());
  vehicle.update(0.0);
  client.poll(0.0);
  ASSERT_TRUE(client.autopilotKnown());
  ASSERT_TRUE(client.requestOffboard(0.0));  // no setpoints yet
  vehicle.update(0.01);
  client.poll(0.01);
  ASSERT_TRUE(client.lastAck(kMavCmdDoSetMode).has_value());
  EXPECT_EQ(client.lastAck(kMavCmdDoSetMode)->result, kMavResultTemporarilyRejected);
  EXPECT_FALSE(vehicle.offboard());

  client.sendBodyRateThrust(Eigen::Vector3d(0, 0, 0.5), 9.81, 0.02);
  client.requestOffboard(0.02);
  client.requestArm(true, 0.02);
  vehicle.update(0.03);
  client.poll(0.03);
  EXPECT_EQ(client.lastAck(kMavCmdDoSetMode)->result, kMavResultAccepted);
  EXPECT_TRUE(vehicle.offboard());
  EXPECT_TRUE(vehicle.armed());
  ASSERT_TRUE(vehicle.setpoint().has_value());
  EXPECT_NEAR(vehicle.setpoint()->thrust, 9.81, 1e-5);  // throttle round trip in float32
  EXPECT_NEAR(vehicle.setpoint()->body_rate.z(), 0.5, 1e-6);

  // Setpoints stop: after setpoint_timeout (0.5 s) the vehicle leaves offboard and holds.
  vehicle.update(0.52);
  EXPECT_TRUE(vehicle.offboard());
  vehicle.update(0.54);
  EXPECT_FALSE(vehicle.offboard());
  const Eigen::Vector3d p_hold = vehicle.sim().state().p_world;
  vehicle.update(1.0);
  EXPECT_TRUE(vehicle.sim().state().p_world.isApprox(p_hold));

  CommandLong unknown;
  unknown.command = 12345;
  unknown.target_system = 1;
  std::vector<std::uint8_t> bytes;
  encodeMessage(unknown, 0, 1, 191, &bytes);
  link.b.send(bytes.data(), bytes.size());
  vehicle.update(1.01);
  client.poll(1.01);
  ASSERT_TRUE(client.lastAck(12345).has_value());
  EXPECT_EQ(client.lastAck(12345)->result, kMavResultUnsupported);
}

}  // namespace
}  // namespace racer::link
