// Closed-form predictions: the constant-velocity prediction with and without the velocity decay
// of a bounded mover, and a prediction kept inside a ball.
#include "racer/estimation/prediction.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

namespace racer::estimation {
namespace {

constexpr double kTolerance = 1e-12;
constexpr double kFdStep = 1e-6;  // s
constexpr double kFdTolerance = 1e-6;

Eigen::Matrix<double, 6, 6> covariance() {
  Eigen::Matrix<double, 6, 6> P = Eigen::Matrix<double, 6, 6>::Identity() * 0.01;
  P.bottomRightCorner<3, 3>() *= 4.0;  // (0.2 m/s)^2
  P.topRightCorner<3, 3>().diagonal().setConstant(0.002);
  P.bottomLeftCorner<3, 3>().diagonal().setConstant(0.002);
  return P;
}

TEST(ConstantVelocityPrediction, WithoutDecayIsAStraightLine) {
  const Eigen::Vector3d p0(1, 2, 3), v0(2, 0, -1);
  const ConstantVelocityPrediction prediction(4.0, p0, v0, covariance(), 0.0);
  EXPECT_LT((prediction.position(5.5) - (p0 + 1.5 * v0)).norm(), kTolerance);
  EXPECT_LT((prediction.velocity(5.5) - v0).norm(), kTolerance);
  // Bar-Shalom eq. 6.2.3-8 with q = 0: P_pp + 2 tau P_pv + tau^2 P_vv on the diagonal.
  EXPECT_NEAR(prediction.positionCovariance(5.5)(0, 0), 0.01 + 3.0 * 0.002 + 2.25 * 0.04,
              kTolerance);
}

TEST(ConstantVelocityPrediction, DecayingVelocityStopsWithinSpeedTimesTimeConstant) {
  // A back-and-forth gate at its bounds: 2 m/s, 1.5 m -> tau_c = 0.75 s.
  constexpr double kTimeConstant = 0.75;
  const Eigen::Vector3d p0(1, 2, 3), v0(0, -2, 0);
  const ConstantVelocityPrediction prediction(4.0, p0, v0, covariance(), 0.0, kTimeConstant);
  // At the reference time it is the filter state; before it, a straight line.
  EXPECT_LT((prediction.position(4.0) - p0).norm(), kTolerance);
  EXPECT_LT((prediction.velocity(4.0) - v0).norm(), kTolerance);
  EXPECT_LT((prediction.position(3.5) - (p0 - 0.5 * v0)).norm(), kTolerance);
  // p = p0 + v0 tau_c (1 - exp(-tau / tau_c)); never farther than |v0| tau_c = 1.5 m.
  for (double tau : {0.1, 0.5, 1.0, 3.0, 30.0}) {
    const double gain = kTimeConstant * (1.0 - std::exp(-tau / kTimeConstant));
    EXPECT_LT((prediction.position(4.0 + tau) - (p0 + gain * v0)).norm(), kTolerance) << tau;
    EXPECT_LE((prediction.position(4.0 + tau) - p0).norm(), v0.norm() * kTimeConstant) << tau;
    // The velocity is the derivative of the position.
    const Eigen::Vector3d fd =
        (prediction.position(4.0 + tau + kFdStep) - prediction.position(4.0 + tau - kFdStep)) /
        (2.0 * kFdStep);
    EXPECT_LT((prediction.velocity(4.0 + tau) - fd).norm(), kFdTolerance) << tau;
    // The covariance follows dp/dv0 = gain: P_pp + 2 gain P_pv + gain^2 P_vv.
    EXPECT_NEAR(prediction.positionCovariance(4.0 + tau)(1, 1),
                0.01 + 2.0 * gain * 0.002 + gain * gain * 0.04, kTolerance)
        << tau;
  }
  // For short horizons it is the constant-velocity prediction to second order.
  const ConstantVelocityPrediction straight(4.0, p0, v0, covariance(), 0.0);
  EXPECT_LT((prediction.position(4.05) - straight.position(4.05)).norm(),
            v0.norm() * 0.05 * 0.05 / (2.0 * kTimeConstant) * 1.01);
}

TEST(BoundedPrediction, InsideUnchangedOutsideOnTheSphereWithItsVelocity) {
  // A straight line at 2 m/s from 1 m off the anchor; the ball has a 3.3 m radius.
  constexpr double kRadius = 3.3, kT0 = 4.0;
  const Eigen::Vector3d anchor(10, 0, 2), p0(10, 1, 2), v0(0.5, 2, 0);
  const auto line = std::make_shared<ConstantVelocityPrediction>(kT0, p0, v0, covariance(), 0.0);
  const BoundedPrediction bounded(line, anchor, kRadius);
  // Inside (0.5 s on: 2.06 m from the anchor): the line itself.
  EXPECT_LT((bounded.position(kT0 + 0.5) - line->position(kT0 + 0.5)).norm(), kTolerance);
  EXPECT_LT((bounded.velocity(kT0 + 0.5) - v0).norm(), kTolerance);
  // Outside (5 s on: 11 m out): on the sphere, in the line's direction from the anchor, with
  // the velocity of the projected path (central differences).
  for (double t : {kT0 + 5.0, kT0 + 20.0}) {
    const Eigen::Vector3d p = bounded.position(t);
    EXPECT_NEAR((p - anchor).norm(), kRadius, kTolerance) << t;
    EXPECT_LT(((p - anchor).normalized() - (line->position(t) - anchor).normalized()).norm(),
              kTolerance);
    const Eigen::Vector3d fd =
        (bounded.position(t + kFdStep) - bounded.position(t - kFdStep)) / (2.0 * kFdStep);
    EXPECT_LT((bounded.velocity(t) - fd).norm(), kFdTolerance) << t;
    EXPECT_LT(bounded.acceleration(t).norm(), kTolerance);
  }
  // The covariance and reference time are the inner prediction's.
  EXPECT_LT((bounded.positionCovariance(kT0 + 5.0) - line->positionCovariance(kT0 + 5.0)).norm(),
            kTolerance);
  EXPECT_EQ(bounded.referenceTime(), kT0);
}

}  // namespace
}  // namespace racer::estimation
