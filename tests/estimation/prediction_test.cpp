// Closed-form predictions: the constant-velocity prediction with and without the velocity decay
// of a bounded mover.
#include "racer/estimation/prediction.h"

#include <gtest/gtest.h>

#include <cmath>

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

}  // namespace
}  // namespace racer::estimation
