#include "racer/link/frames.h"

#include <gtest/gtest.h>

#include <cmath>

namespace racer::link {
namespace {

constexpr double kTol = 1e-12;  // pure rotations of exact matrices: round-off only
const double kPi = std::acos(-1.0);

Eigen::Quaterniond rotation(double angle, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis.normalized()));
}

void expectSameRotation(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  // q and -q are the same rotation.
  EXPECT_NEAR(std::abs(a.dot(b)), 1.0, kTol)
      << a.coeffs().transpose() << " vs " << b.coeffs().transpose();
}

TEST(Frames, VectorsSwapAxesAndFlipZ) {
  const Eigen::Vector3d east_north_up(1.0, 2.0, 3.0);
  EXPECT_TRUE(nedFromWorld(east_north_up).isApprox(Eigen::Vector3d(2.0, 1.0, -3.0), kTol));
  EXPECT_TRUE(worldFromNed(nedFromWorld(east_north_up)).isApprox(east_north_up, kTol));
  const Eigen::Vector3d forward_left_up(1.0, 2.0, 3.0);
  EXPECT_TRUE(frdFromFlu(forward_left_up).isApprox(Eigen::Vector3d(1.0, -2.0, -3.0), kTol));
  EXPECT_TRUE(fluFromFrd(frdFromFlu(forward_left_up)).isApprox(forward_left_up, kTol));
}

TEST(Frames, LevelNoseEastIsNedYaw90) {
  // world_q_body = identity: level, nose along world +x = east -> NED yaw +90 deg about down.
  const Eigen::Quaterniond ned_q_frd = nedQFrdFromWorldQFlu(Eigen::Quaterniond::Identity());
  expectSameRotation(ned_q_frd, rotation(kPi / 2, Eigen::Vector3d::UnitZ()));
  expectSameRotation(worldQFluFromNedQFrd(ned_q_frd), Eigen::Quaterniond::Identity());
}

TEST(Frames, Yaw90NoseNorthIsNedIdentity) {
  const Eigen::Quaterniond world_q_body = rotation(kPi / 2, Eigen::Vector3d::UnitZ());
  const Eigen::Quaterniond ned_q_frd = nedQFrdFromWorldQFlu(world_q_body);
  expectSameRotation(ned_q_frd, Eigen::Quaterniond::Identity());
  expectSameRotation(worldQFluFromNedQFrd(ned_q_frd), world_q_body);
}

TEST(Frames, Roll45IsTheSameRollInFrd) {
  // Nose north (so NED yaw is zero), then +45 deg roll about the body x axis (FLU: left side up,
  // i.e. right wing down; FRD: positive roll is right wing down too).
  const Eigen::Quaterniond world_q_body =
      rotation(kPi / 2, Eigen::Vector3d::UnitZ()) * rotation(kPi / 4, Eigen::Vector3d::UnitX());
  const Eigen::Quaterniond ned_q_frd = nedQFrdFromWorldQFlu(world_q_body);
  expectSameRotation(ned_q_frd, rotation(kPi / 4, Eigen::Vector3d::UnitX()));
  // The right wing (FRD +y) points east and down by 45 deg in NED.
  const Eigen::Vector3d right_ned = ned_q_frd * Eigen::Vector3d::UnitY();
  EXPECT_TRUE(right_ned.isApprox(Eigen::Vector3d(0, std::sqrt(0.5), std::sqrt(0.5)), kTol));
  expectSameRotation(worldQFluFromNedQFrd(ned_q_frd), world_q_body);
}

TEST(Frames, InvertedThrustPointsDown) {
  // Rolled 180 deg: the body up axis (thrust) points to world -z, i.e. NED +z (down); the FRD
  // down axis points NED up.
  const Eigen::Quaterniond world_q_body = rotation(kPi, Eigen::Vector3d::UnitX());
  const Eigen::Quaterniond ned_q_frd = nedQFrdFromWorldQFlu(world_q_body);
  EXPECT_TRUE((world_q_body * Eigen::Vector3d::UnitZ()).isApprox(-Eigen::Vector3d::UnitZ(), kTol));
  EXPECT_TRUE((ned_q_frd * Eigen::Vector3d::UnitZ()).isApprox(-Eigen::Vector3d::UnitZ(), kTol));
  // Nose still east.
  EXPECT_TRUE((ned_q_frd * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), kTol));
  expectSameRotation(worldQFluFromNedQFrd(ned_q_frd), world_q_body);
  EXPECT_GE(ned_q_frd.w(), 0.0);
}

TEST(Frames, BodyVectorsMapConsistently) {
  // For any attitude, a body vector seen in the world equals the FRD vector seen in NED.
  const Eigen::Quaterniond world_q_body = rotation(0.7, Eigen::Vector3d(0.3, -0.5, 0.8));
  const Eigen::Quaterniond ned_q_frd = nedQFrdFromWorldQFlu(world_q_body);
  const Eigen::Vector3d v_flu(0.4, -1.2, 2.5);
  EXPECT_TRUE(nedFromWorld(world_q_body * v_flu).isApprox(ned_q_frd * frdFromFlu(v_flu), kTol));
  expectSameRotation(worldQFluFromNedQFrd(ned_q_frd), world_q_body);
}

}  // namespace
}  // namespace racer::link
