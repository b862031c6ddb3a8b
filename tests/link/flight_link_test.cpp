// FlightSession (the flight side of `racer fly`) against the simulated vehicle over an in-memory
// packet link, stepped on simulated time: deterministic, no sleeps. Arming only on request, the
// setpoint stream rate, the failsafes (heartbeat loss within 1 s, stale odometry, odometry jumps
// -> hover and carry on) and a link full of bad bytes that never stalls the control loop.
#include "racer/link/flight_link.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <random>
#include <thread>

#include "memory_transport.h"
#include "racer/link/sim_vehicle.h"
#include "racer/runtime/plan_executor.h"

namespace racer::link {
namespace {

constexpr double kStep = 0.001;         // s: vehicle and link step (1 kHz)
constexpr double kControlRate = 100.0;  // Hz
constexpr double kTick = 1.0 / kControlRate;
constexpr double kStartHeight = 1.5;  // m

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

core::PinholeCamera smallCamera() {
  core::PinholeCamera c;
  c.width = 64;
  c.height = 48;
  c.fx = c.fy = 40.0;
  c.cx = 32.0;
  c.cy = 24.0;
  return c;
}

TEST(MavlinkOdometry, PropagatesTheLatestSampleToNowAndRefusesStaleOnes) {
  testing::MemoryLink link;
  SimVehicleOptions options;
  sim::QuadrotorState moving;
  moving.p_world = Eigen::Vector3d(1, 2, 3);
  moving.v_world = Eigen::Vector3d(4, -2, 1);
  moving.omega_body = Eigen::Vector3d(0, 0, 2);  // rad/s yaw
  SimVehicle vehicle(link.b, racerQuad(), options, moving);
  OffboardClient client(link.a, racerQuad());
  vehicle.update(0.0);  // heartbeat + odometry (the ideal hold reports zero motion) ...
  client.poll(0.0);
  // ... so send a moving sample by hand: the vehicle's odometry message of `moving`.
  OdometrySample s;
  s.p_world = moving.p_world;
  s.v_world = moving.v_world;
  s.omega_body = moving.omega_body;
  std::vector<std::uint8_t> bytes;
  encodeMessage(messageFromOdometry(s), 1, 1, 1, &bytes);
  link.b.send(bytes.data(), bytes.size());
  client.poll(0.0);
  MavlinkOdometry odometry(client, 0.1);
  constexpr double kAge = 0.02;  // s
  const std::optional<core::QuadrotorState> x = odometry.estimate(kAge);
  ASSERT_TRUE(x);
  constexpr double kFloat = 1e-5;  // the message carries floats
  EXPECT_LT((x->p_world - (moving.p_world + moving.v_world * kAge)).norm(), kFloat);
  EXPECT_NEAR(runtime::yawOf(x->world_q_body), moving.omega_body.z() * kAge, kFloat);
  EXPECT_FALSE(odometry.estimate(0.1 + 1e-6));  // older than max_age
}

TEST(ComputeThreads, RunBelowTheControlLoop) {
  // Linux nice values are per thread: lowering one thread leaves the caller's as it was.
  errno = 0;
  const int caller = getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
  ASSERT_EQ(errno, 0);
  if (caller + kComputeNice > 19) GTEST_SKIP() << "already at nice " << caller;
  int lowered = caller;
  bool ok = false;
  std::thread([&] {
    ok = lowerThreadPriority(kComputeNice);
    lowered = getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
  }).join();
  EXPECT_TRUE(ok);
  EXPECT_EQ(lowered, caller + kComputeNice);
  EXPECT_EQ(getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid))), caller);
}

class FlightOnMemoryLink : public ::testing::Test {
 protected:
  void make(const FlightOptions& options, const SimVehicleOptions& vehicle = {}) {
    sim::QuadrotorState initial;
    initial.p_world = Eigen::Vector3d(0, 0, kStartHeight);
    initial.thrust = racerQuad().mass * racerQuad().gravity;
    vehicle_ = std::make_unique<SimVehicle>(link_.b, racerQuad(), vehicle, initial);
    session_ = std::make_unique<FlightSession>(link_.a, racerQuad(), smallCamera(), std::nullopt,
                                               options, runtime::simulatedExecutor(0.005));
  }
  static FlightOptions holdOptions(bool arm, double duration) {
    FlightOptions o;
    o.arm = arm;
    o.control_rate = kControlRate;
    o.timeout = duration;
    return o;
  }
  /// Steps vehicle and flight side on simulated time until the session ends or t_end; `each`
  /// runs before every step (faults). Returns the time it ended.
  double fly(double t_end, const std::function<void(double)>& each = {}) {
    long k = 0;
    const long ticks_every = std::lround(kTick / kStep);
    for (; k * kStep <= t_end && !session_->ended(); ++k) {
      const double t = k * kStep;
      if (each) each(t);
      vehicle_->update(t);
      session_->poll(t);
      if (k % ticks_every == 0) {
        session_->tick(t);
        ++ticks_;
      }
    }
    vehicle_->update(k * kStep);  // delivers the last commands (failsafe hover, land)
    return (k - 1) * kStep;
  }
  double raceRate(const FlightResult& r) const {
    int n = 0;
    for (double t : r.setpoint_times)
      if (t >= r.race_start && t <= r.race_start + r.race_time) ++n;
    return n / r.race_time;
  }

  testing::MemoryLink link_;
  std::unique_ptr<SimVehicle> vehicle_;
  std::unique_ptr<FlightSession> session_;
  long ticks_ = 0;
};

TEST_F(FlightOnMemoryLink, ArmsOnlyWithArmAndStreamsSetpointsAtTheControlRate) {
  make(holdOptions(true, 3.0));
  fly(20.0);
  const FlightResult r = session_->result();
  ASSERT_EQ(r.phase, FlightPhase::kFinished) << r.reason;
  EXPECT_TRUE(vehicle_->armed());
  // One SET_ATTITUDE_TARGET per control tick while racing: 100 Hz (+- one tick over 3 s).
  constexpr double kRateTolerance = 1.0 / 3.0 + 1e-9;  // Hz: one setpoint over the 3 s race
  EXPECT_NEAR(raceRate(r), kControlRate, kRateTolerance);
  EXPECT_GE(raceRate(r), 50.0);
  EXPECT_EQ(vehicle_->stats().setpoints_received, r.link.setpoints_sent);
  // Held the start position on the MPC (true state of the vehicle).
  constexpr double kHoldTolerance = 0.05;  // m
  EXPECT_LT((vehicle_->sim().state().p_world - Eigen::Vector3d(0, 0, kStartHeight)).norm(),
            kHoldTolerance);
  EXPECT_TRUE(r.land_sent);
  EXPECT_EQ(vehicle_->stats().land_requests, 1u);
  // Heartbeats at 1 Hz: one per second of the session (+1 at its start).
  EXPECT_NEAR(static_cast<double>(r.link.heartbeats_sent), r.race_start + r.race_time + 1.0, 1.0);
}

TEST_F(FlightOnMemoryLink, WithoutArmNoCommandIsSentAndTheStartTimesOut) {
  FlightOptions o = holdOptions(false, 3.0);
  o.start_timeout = 2.0;
  make(o);
  const double t_end = fly(20.0);
  const FlightResult r = session_->result();
  EXPECT_EQ(r.phase, FlightPhase::kFailsafe);
  EXPECT_NE(r.reason.find("not armed in offboard"), std::string::npos) << r.reason;
  EXPECT_EQ(vehicle_->stats().commands_received, 0u);  // no arm, no mode, no land
  EXPECT_FALSE(vehicle_->armed());
  EXPECT_GT(vehicle_->stats().setpoints_received, 0u);  // the pre-offboard stream
  // Connected at once; then offboard_after of streaming plus the start timeout.
  EXPECT_GT(t_end, o.offboard_after + o.start_timeout);
  EXPECT_LT(t_end, o.offboard_after + o.start_timeout + 2 * kTick);
}

TEST_F(FlightOnMemoryLink, HeartbeatLossTriggersTheFailsafeWithinOneSecond) {
  make(holdOptions(true, 30.0));
  double t_silent = -1.0, t_last_heartbeat = -1.0;
  const double t_end = fly(30.0, [&](double t) {
    if (t_silent < 0.0 && session_->phase() == FlightPhase::kRacing && t > 2.2) {
      t_silent = t;
      // The client's receive time of the last heartbeat (the memory link delivers at once).
      t_last_heartbeat = t - session_->client().heartbeatAge(t);
      vehicle_->setSilent(true, false);  // heartbeats stop, odometry goes on
    }
  });
  const FlightResult r = session_->result();
  ASSERT_GT(t_silent, 0.0);
  EXPECT_EQ(r.phase, FlightPhase::kFailsafe);
  EXPECT_EQ(r.reason.rfind("heartbeat_lost", 0), 0u) << r.reason;
  // The vehicle heartbeats at 4 Hz: its last one came within a period before the silence.
  EXPECT_LE(t_silent - t_last_heartbeat, SimVehicleOptions().heartbeat_period + 1e-9);
  // Within 1 s of the last heartbeat, with no tolerance: the timeout (0.95 s) plus the check
  // period (one control tick, 10 ms) is below it.
  static_assert(kHeartbeatTimeout + kTick < 1.0, "the failsafe could fire later than 1 s");
  EXPECT_GT(t_end - t_last_heartbeat, kHeartbeatTimeout);
  EXPECT_LE(t_end - t_last_heartbeat, 1.0);
  EXPECT_LE(t_end - t_last_heartbeat, kHeartbeatTimeout + kTick + 1e-9);
  // The failsafe: a level hover setpoint at hover thrust, then land.
  EXPECT_TRUE(r.failsafe_hover_sent);
  EXPECT_TRUE(r.land_sent);
  EXPECT_EQ(vehicle_->stats().land_requests, 1u);
  ASSERT_TRUE(vehicle_->setpoint());
  EXPECT_NEAR(vehicle_->setpoint()->thrust, racerQuad().mass * racerQuad().gravity, 1e-3);
  EXPECT_FALSE(vehicle_->offboard());
}

TEST_F(FlightOnMemoryLink, StaleOdometryTriggersTheFailsafeWithinAHundredMilliseconds) {
  make(holdOptions(true, 30.0));
  double t_silent = -1.0;
  const double t_end = fly(30.0, [&](double t) {
    if (t_silent < 0.0 && session_->phase() == FlightPhase::kRacing && t > 1.5) {
      t_silent = t;
      vehicle_->setSilent(false, true);  // odometry stops, heartbeats go on
    }
  });
  const FlightResult r = session_->result();
  ASSERT_GT(t_silent, 0.0);
  EXPECT_EQ(r.reason.rfind("odometry_stale", 0), 0u) << r.reason;
  EXPECT_LE(t_end - t_silent, 0.1 + kTick + 1e-9);
  EXPECT_TRUE(r.failsafe_hover_sent);
}

TEST_F(FlightOnMemoryLink, OdometryJumpHoversAtTheNewEstimateAndCarriesOn) {
  make(holdOptions(true, 4.0));
  constexpr double kJump = 2.0;  // m, beyond the 1 m bound
  bool jumped = false;
  Eigen::Vector3d p_at_jump = Eigen::Vector3d::Zero();
  vehicle_->setOdometryModel([&](const OdometrySample& truth) {
    OdometrySample s = truth;
    if (jumped) s.p_world.x() += kJump;  // e.g. a VIO relocalisation
    return s;
  });
  fly(30.0, [&](double t) {
    if (!jumped && session_->phase() == FlightPhase::kRacing && t > 2.0) {
      jumped = true;
      p_at_jump = vehicle_->sim().state().p_world;
    }
  });
  const FlightResult r = session_->result();
  EXPECT_EQ(r.phase, FlightPhase::kFinished) << r.reason;
  EXPECT_EQ(r.odometry_jumps, 1);
  // Hover where it is: the true position stays put instead of flying 2 m back.
  constexpr double kHoverTolerance = 0.1;  // m
  EXPECT_LT((vehicle_->sim().state().p_world - p_at_jump).norm(), kHoverTolerance);
}

TEST_F(FlightOnMemoryLink, BadBytesAreCountedAndNeverStallTheControlLoop) {
  // Heartbeats at 4 Hz here (autopilots may send faster than 1 Hz): a single corrupted one must
  // not look like a lost link (4 in a row would); odometry at 200 Hz needs 20 in a row.
  SimVehicleOptions vehicle;
  vehicle.heartbeat_period = 0.25;
  make(holdOptions(true, 3.0), vehicle);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255);
  link_.b.makeLossy(0.0, 0.05, 11);  // vehicle -> flight: 5 % of the packets get a bit flipped
  long garbage_packets = 0;
  fly(20.0, [&](double) {
    // Noise between the vehicle's packets: random bytes, a frame start with a truncated
    // header, an unknown message id with a bad checksum.
    std::vector<std::uint8_t> noise(1 + byte(rng) % 64);
    for (std::uint8_t& b : noise) b = static_cast<std::uint8_t>(byte(rng));
    link_.b_to_a->packets.push_back(noise);
    link_.b_to_a->packets.push_back({kMavlinkV2Stx, 9, 0, 0});
    link_.b_to_a->packets.push_back(
        {kMavlinkV2Stx, 2, 0, 0, 0, 1, 1, 0x21, 0x43, 0x65, 1, 2, 0xAA, 0xBB});
    garbage_packets += 3;
  });
  const FlightResult r = session_->result();
  // Lost odometry / heartbeats may not trip the failsafes at 5 % corruption: they are redundant.
  ASSERT_EQ(r.phase, FlightPhase::kFinished) << r.reason;
  EXPECT_GT(r.link.parser.crc_errors, 0u);
  EXPECT_GT(r.link.parser.garbage_bytes, 0u);
  EXPECT_GT(r.link.parser.unknown_ids, 0u);
  EXPECT_GT(link_.b.corrupted, 0u);
  EXPECT_GT(garbage_packets, 10000);
  // Every control tick still sent its setpoint.
  constexpr double kRateTolerance = 1.0 / 3.0 + 1e-9;
  EXPECT_NEAR(raceRate(r), kControlRate, kRateTolerance);
}

}  // namespace
}  // namespace racer::link
