#include "racer/planning/flatness_batch.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "racer/core/random.h"
#include "racer/planning/flatness.h"

namespace racer::planning {
namespace {

// The batch must be the scalar map evaluated point by point, operation for operation: the
// same bits (the planner's iterates must not move when it batches its constraint points).
constexpr double kAbsoluteFloor = 1e-9;  // hover thrust check
// Exact in the default build. Built for AVX (-mavx2), Eigen forms the scalar map's 3-vector
// reductions in another order while the batch keeps x*x + y*y + z*z, so the two differ in the
// last bits there: a relative 1e-12 (thousands of ulp; the differences seen are a few).
#if defined(__AVX__)
constexpr double kRelativeTolerance = 1e-12;
#else
constexpr double kRelativeTolerance = 0.0;
#endif
constexpr double kGravity = 9.81;

struct Point {
  Eigen::Vector3d vel, acc, jerk;
  double grad_thrust;
  Eigen::Vector4d grad_quat;
  Eigen::Vector3d grad_omega, grad_body_z_rate;
};

class FlatnessBatchTest : public ::testing::TestWithParam<int> {
 protected:
  core::QuadrotorParams params() const {
    core::QuadrotorParams q;
    q.mass = 0.85;
    q.gravity = kGravity;
    if (GetParam() % 2 == 1) q.drag = {0.35, 0.2, 0.03};  // odd seeds with rotor drag
    return q;
  }

  std::vector<Point> randomPoints() const {
    std::mt19937 rng(1000 + GetParam());
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const auto vec = [&](double scale) -> Eigen::Vector3d {
      return core::drawVector3(u, rng) * scale;
    };
    std::vector<Point> points(FlatnessBatch::kPoints);
    for (Point& p : points) {
      p.vel = vec(20.0);
      p.acc = vec(25.0);
      p.jerk = vec(200.0);
      p.grad_thrust = u(rng);
      p.grad_quat = Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng));
      p.grad_omega = vec(1.0);
      p.grad_body_z_rate = vec(1.0);
    }
    // Special points: hover, free fall (z_u = 0 without drag), nearly upside down, at rest.
    points[0].vel.setZero();
    points[0].acc.setZero();
    points[1].acc = Eigen::Vector3d(0, 0, -kGravity);
    points[1].vel.setZero();
    points[2].acc = Eigen::Vector3d(1e-3, 0, -2.0 * kGravity);
    points[3].vel.setZero();
    points[3].jerk.setZero();
    return points;
  }
};

void expectSame(double batch, double scalar, const char* what, int k) {
  if (kRelativeTolerance == 0.0)
    EXPECT_EQ(batch, scalar) << what << " at point " << k;
  else
    EXPECT_NEAR(batch, scalar, kRelativeTolerance * (1.0 + std::abs(scalar)))
        << what << " at point " << k;
}

void expectSame(const Eigen::VectorXd& batch, const Eigen::VectorXd& scalar, const char* what,
                int k) {
  for (int i = 0; i < scalar.size(); ++i) {
    const std::string name = std::string(what) + "[" + std::to_string(i) + "]";
    expectSame(batch[i], scalar[i], name.c_str(), k);
  }
}

TEST_P(FlatnessBatchTest, ForwardEqualsTheScalarMapAtZeroYaw) {
  const std::vector<Point> points = randomPoints();
  FlatnessBatch batch(params());
  for (int k = 0; k < FlatnessBatch::kPoints; ++k)
    batch.setPoint(k, points[k].vel, points[k].acc, points[k].jerk);
  batch.forward();
  FlatnessMap map(params());
  for (int k = 0; k < FlatnessBatch::kPoints; ++k) {
    double thrust = 0.0;
    Eigen::Vector4d quat;
    Eigen::Vector3d omega;
    map.forward(points[k].vel, points[k].acc, points[k].jerk, 0.0, 0.0, &thrust, &quat, &omega);
    expectSame(batch.thrust(k), thrust, "thrust", k);
    expectSame(batch.quat(k), quat, "quat", k);
    expectSame(batch.omega(k), omega, "omega", k);
    expectSame(batch.bodyZRate(k), map.bodyZRate(), "body z rate", k);
  }
}

TEST_P(FlatnessBatchTest, BackwardEqualsTheScalarMapAtZeroYaw) {
  const std::vector<Point> points = randomPoints();
  FlatnessBatch batch(params());
  for (int k = 0; k < FlatnessBatch::kPoints; ++k)
    batch.setPoint(k, points[k].vel, points[k].acc, points[k].jerk);
  batch.forward();
  batch.clearGradients();
  for (int k = 0; k < FlatnessBatch::kPoints; ++k)
    batch.setGradient(k, points[k].grad_thrust, points[k].grad_quat, points[k].grad_omega,
                      points[k].grad_body_z_rate);
  batch.backward();
  FlatnessMap map(params());
  for (int k = 0; k < FlatnessBatch::kPoints; ++k) {
    map.forward(points[k].vel, points[k].acc, points[k].jerk, 0.0, 0.0, nullptr, nullptr, nullptr);
    Eigen::Vector3d g_vel, g_acc, g_jerk;
    map.backward(points[k].grad_thrust, points[k].grad_quat, points[k].grad_omega,
                 points[k].grad_body_z_rate, &g_vel, &g_acc, &g_jerk, nullptr, nullptr);
    expectSame(batch.gradVel(k), g_vel, "d/dvel", k);
    expectSame(batch.gradAcc(k), g_acc, "d/dacc", k);
    expectSame(batch.gradJerk(k), g_jerk, "d/djerk", k);
  }
}

TEST_P(FlatnessBatchTest, ClearedGradientsGiveZeroAndUnsetPointsStayFinite) {
  FlatnessBatch batch(params());  // every input zero: hover at rest
  batch.forward();
  batch.clearGradients();
  batch.backward();
  for (int k = 0; k < FlatnessBatch::kPoints; ++k) {
    EXPECT_NEAR(batch.thrust(k), params().mass * kGravity, kAbsoluteFloor);
    EXPECT_EQ(batch.gradVel(k).norm() + batch.gradAcc(k).norm() + batch.gradJerk(k).norm(), 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(Seeds, FlatnessBatchTest, ::testing::Range(0, 6));

}  // namespace
}  // namespace racer::planning
