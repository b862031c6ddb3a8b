#include "racer/sim/odometry_error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace racer::sim {
namespace {

constexpr double kMass = 1.0, kGravity = 9.81;
constexpr double kStep = 0.001;  // s, the simulator's step

// Truth of a straight, level flight along x at `speed`, hover thrust.
core::QuadrotorState straightFlight(double t, double speed) {
  core::QuadrotorState s;
  s.p_world = Eigen::Vector3d(speed * t, 0.0, 2.0);
  s.v_world = Eigen::Vector3d(speed, 0.0, 0.0);
  s.thrust = kMass * kGravity;
  return s;
}

OdometryErrorOptions noiseless() {
  OdometryErrorOptions o;
  o.position_noise_std = o.velocity_noise_std = o.attitude_noise_std = o.rate_noise_std = 0.0;
  return o;
}

TEST(OdometryError, DisabledIsTheTruth) {
  OdometryErrorOptions o;
  o.enabled = false;
  OdometryErrorModel model(o, 3, kMass, kGravity);
  for (int k = 0; k <= 2000; ++k) {
    const double t = k * kStep;
    const core::QuadrotorState truth = straightFlight(t, 8.0);
    model.observe(t, truth);
    const core::QuadrotorState e = model.estimate(t);
    ASSERT_EQ(e.p_world, truth.p_world);
    ASSERT_EQ(e.v_world, truth.v_world);
  }
  EXPECT_NEAR(model.distanceFlown(), 16.0, 1e-9);
}

// The drift magnitude after a distance D is at most drift_per_distance D (triangle inequality
// on the dead-reckoned increments) and, for D much shorter than the correlation length, close
// to it: the direction turns by ~sqrt(D / L) rad, so the mean ratio stays above 0.8 for
// D / L = 0.2 (cos of a ~0.45 rad turn, averaged).
TEST(OdometryError, PositionDriftGrowsWithDistanceFlown) {
  constexpr double kSpeed = 10.0, kDuration = 2.0;  // D = 20 m
  constexpr double kMinMeanRatio = 0.8, kBoundSlack = 1e-9;
  OdometryErrorOptions o = noiseless();
  o.yaw_drift_per_distance = 0.0;
  double ratio_sum = 0.0;
  constexpr int kSeeds = 40;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    OdometryErrorModel model(o, seed, kMass, kGravity);
    for (int k = 0; k <= kDuration / kStep; ++k)
      model.observe(k * kStep, straightFlight(k * kStep, kSpeed));
    const double distance = model.distanceFlown();
    const double ratio = model.positionDrift().norm() / (o.drift_per_distance * distance);
    EXPECT_LE(ratio, 1.0 + kBoundSlack) << "seed " << seed;
    ratio_sum += ratio;
  }
  EXPECT_GT(ratio_sum / kSeeds, kMinMeanRatio);
}

TEST(OdometryError, YawDriftRotatesTheReportedMotion) {
  OdometryErrorOptions o = noiseless();
  o.drift_per_distance = 0.0;
  o.latency = 0.0;
  o.yaw_drift_per_distance = 0.01;  // large, to see the rotation
  OdometryErrorModel model(o, 11, kMass, kGravity);
  for (int k = 0; k <= 3000; ++k) model.observe(k * kStep, straightFlight(k * kStep, 10.0));
  const double yaw = model.yawDrift();
  ASSERT_GT(std::abs(yaw), 1e-3);
  const core::QuadrotorState e = model.estimate(3.0);
  const Eigen::Vector3d v_expected =
      Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::Vector3d(10.0, 0.0, 0.0);
  EXPECT_LT((e.v_world - v_expected).norm(), 1e-9);
  const double reported_yaw =
      std::atan2(e.world_q_body.toRotationMatrix()(1, 0), e.world_q_body.toRotationMatrix()(0, 0));
  EXPECT_NEAR(reported_yaw, yaw, 1e-9);
  // Dead reckoning: the position error is the integral of the rotated displacement.
  const double heading_error = std::abs(std::atan2(e.p_world.y(), e.p_world.x()));
  EXPECT_LT(heading_error, std::abs(yaw));  // the mean of a linearly growing yaw error
  EXPECT_GT(heading_error, 0.4 * std::abs(yaw));
}

TEST(OdometryError, LatencyDelaysTheEstimateWithoutPropagation) {
  OdometryErrorOptions o = noiseless();
  o.drift_per_distance = o.yaw_drift_per_distance = 0.0;
  o.latency = 0.015;
  o.propagate_latency = false;
  OdometryErrorModel model(o, 5, kMass, kGravity);
  for (int k = 0; k <= 1000; ++k) model.observe(k * kStep, straightFlight(k * kStep, 6.0));
  EXPECT_NEAR(model.estimate(1.0).p_world.x(), 6.0 * (1.0 - 0.015), 1e-9);
}

TEST(OdometryError, PropagationRecoversTheDelayOfConstantVelocity) {
  OdometryErrorOptions o = noiseless();
  o.drift_per_distance = o.yaw_drift_per_distance = 0.0;
  o.latency = 0.02;
  OdometryErrorModel model(o, 5, kMass, kGravity);
  for (int k = 0; k <= 1000; ++k) model.observe(k * kStep, straightFlight(k * kStep, 6.0));
  // Hover thrust, level: zero specific force besides gravity, so the propagation is exact.
  EXPECT_NEAR((model.estimate(1.0).p_world - straightFlight(1.0, 6.0).p_world).norm(), 0.0, 1e-9);
}

TEST(OdometryError, WhiteNoiseHasTheConfiguredStd) {
  OdometryErrorOptions o;
  o.drift_per_distance = o.yaw_drift_per_distance = 0.0;
  o.latency = 0.0;
  o.position_noise_std = 0.01;
  constexpr int kSamples = 6000;
  constexpr double kRelativeTolerance = 0.05;  // std of a sample std over 3 x 6000: ~0.5 %
  OdometryErrorModel model(o, 21, kMass, kGravity);
  double sum_sq = 0.0;
  for (int k = 0; k < kSamples; ++k) {
    const core::QuadrotorState truth = straightFlight(k * kStep, 0.0);
    model.observe(k * kStep, truth);
    sum_sq += (model.estimate(k * kStep).p_world - truth.p_world).squaredNorm();
  }
  EXPECT_NEAR(std::sqrt(sum_sq / (3.0 * kSamples)), o.position_noise_std,
              kRelativeTolerance * o.position_noise_std);
}

TEST(OdometryError, DeterministicPerSeed) {
  auto run = [](std::uint64_t seed) {
    OdometryErrorModel model(OdometryErrorOptions{}, seed, kMass, kGravity);
    for (int k = 0; k <= 1500; ++k) model.observe(k * kStep, straightFlight(k * kStep, 9.0));
    return model.estimate(1.5).p_world;
  };
  EXPECT_EQ(run(7), run(7));
  EXPECT_GT((run(7) - run(8)).norm(), 0.0);
}

TEST(OdometryError, EstimateIsAPureFunctionOfTime) {
  OdometryErrorModel model(OdometryErrorOptions{}, 2, kMass, kGravity);
  for (int k = 0; k <= 500; ++k) model.observe(k * kStep, straightFlight(k * kStep, 9.0));
  EXPECT_EQ(model.estimate(0.5).p_world, model.estimate(0.5).p_world);
}

// The jump fault: the estimate is offset by exactly jump_offset from jump_time on (noiseless,
// no drift, no latency), and unchanged before it.
TEST(OdometryError, JumpOffsetsTheEstimateFromItsTimeOn) {
  constexpr double kJumpTime = 1.0, kTolerance = 1e-9;
  OdometryErrorOptions o = noiseless();
  o.drift_per_distance = o.yaw_drift_per_distance = 0.0;
  o.latency = 0.0;
  o.jump_time = kJumpTime;
  o.jump_offset = Eigen::Vector3d(0.6, -0.3, 0.1);
  OdometryErrorModel model(o, 4, kMass, kGravity);
  for (int k = 0; k <= 2000; ++k) {
    const double t = k * kStep;
    const core::QuadrotorState truth = straightFlight(t, 8.0);
    model.observe(t, truth);
    const Eigen::Vector3d error = model.estimate(t).p_world - truth.p_world;
    const Eigen::Vector3d expected =
        t < kJumpTime - 0.5 * kStep ? Eigen::Vector3d::Zero() : o.jump_offset;
    ASSERT_LT((error - expected).norm(), kTolerance) << "t " << t;
  }
  // The odometry frame moved with it: a world point is seen offset too.
  EXPECT_LT(
      (model.toOdometryFrame(Eigen::Vector3d(5, 5, 2)) - Eigen::Vector3d(5.6, 4.7, 2.1)).norm(),
      kTolerance);
  o.jump_offset = Eigen::Vector3d(std::nan(""), 0, 0);
  std::string why;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("jump_offset"), std::string::npos) << why;
}

TEST(OdometryError, OptionsNameTheBadField) {
  std::string why;
  OdometryErrorOptions o;
  EXPECT_TRUE(o.isValid(&why)) << why;
  o.latency = 0.5;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("history"), std::string::npos) << why;
  o = OdometryErrorOptions{};
  o.drift_per_distance = std::nan("");
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("drift_per_distance"), std::string::npos) << why;
  EXPECT_THROW(OdometryErrorModel(o, 1, kMass, kGravity), std::invalid_argument);
}

}  // namespace
}  // namespace racer::sim
