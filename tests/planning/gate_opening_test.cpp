#include "racer/planning/gate_opening.h"

#include <gtest/gtest.h>

#include <random>

namespace racer::planning {
namespace {

constexpr double kFdStep = 1e-6;
constexpr double kJacobianTolerance = 1e-8;  // central differences of a smooth map, h = 1e-6
constexpr double kRoundTrip = 1e-12;         // m, inverse of the map
constexpr double kMargin = 0.4;              // m

GateOpening disk() { return makeOpening(OpeningShape::kDisk, {1.2, 1.2}, {1, 0, 0}); }
GateOpening rectangle() {
  // 2.4 x 1.6 m opening of a gate flown along -y rotated 20 degrees.
  return makeOpening(OpeningShape::kRectangle, {1.2, 0.8},
                     Eigen::Vector3d(std::sin(0.35), -std::cos(0.35), 0.0));
}

TEST(GateOpening, AxesAreOrthonormalInTheGatePlaneWithUHorizontal) {
  const Eigen::Vector3d n(std::sin(0.35), -std::cos(0.35), 0.0);
  const GateOpening o = makeOpening(OpeningShape::kRectangle, {1.2, 0.8}, n);
  EXPECT_NEAR(o.axis_u.norm(), 1.0, 1e-15);
  EXPECT_NEAR(o.axis_v.norm(), 1.0, 1e-15);
  EXPECT_NEAR(o.axis_u.dot(o.axis_v), 0.0, 1e-15);
  EXPECT_NEAR(o.axis_u.dot(n), 0.0, 1e-15);
  EXPECT_NEAR(o.axis_v.dot(n), 0.0, 1e-15);
  EXPECT_NEAR(o.axis_u.z(), 0.0, 1e-15);
  EXPECT_NEAR(o.axis_v.z(), 1.0, 1e-15);  // upright gate: v points up
}

TEST(GateOpening, EveryParameterMapsInsideTheOpeningMinusTheMargin) {
  std::mt19937 rng(3);
  std::normal_distribution<double> wide(0.0, 30.0);
  for (const GateOpening& o : {disk(), rectangle()}) {
    const Eigen::Vector2d h = o.usable(kMargin);
    for (int k = 0; k < 1000; ++k) {
      const Eigen::Vector2d d = openingOffset(o, kMargin, {wide(rng), wide(rng)});
      EXPECT_EQ(openingExcess(o, kMargin, d), 0.0);
      if (o.shape == OpeningShape::kDisk) {
        EXPECT_LT(d.norm(), h.x());
      }
      if (o.shape == OpeningShape::kRectangle) {
        EXPECT_LT(std::abs(d.x()), h.x());
        EXPECT_LT(std::abs(d.y()), h.y());
      }
    }
  }
  EXPECT_DOUBLE_EQ(disk().usable(kMargin).x(), 0.8);
  EXPECT_DOUBLE_EQ(rectangle().usable(kMargin).y(), 0.4);
}

TEST(GateOpening, InverseReachesEveryInteriorPoint) {
  // Surjective onto the open shape: any offset strictly inside comes back from its parameter.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(-0.97, 0.97);
  for (const GateOpening& o : {disk(), rectangle()}) {
    const Eigen::Vector2d h = o.usable(kMargin);
    for (int k = 0; k < 200; ++k) {
      Eigen::Vector2d d(unit(rng) * h.x(), unit(rng) * h.y());
      if (o.shape == OpeningShape::kDisk && d.norm() >= 0.97 * h.x()) continue;
      const Eigen::Vector2d back = openingOffset(o, kMargin, openingParameter(o, kMargin, d));
      EXPECT_LT((back - d).norm(), kRoundTrip);
    }
  }
}

TEST(GateOpening, JacobianMatchesCentralDifferences) {
  std::mt19937 rng(7);
  std::normal_distribution<double> xi_dist(0.0, 1.5);
  for (const GateOpening& o : {disk(), rectangle()}) {
    for (int k = 0; k < 20; ++k) {
      const Eigen::Vector2d xi(xi_dist(rng), xi_dist(rng));
      Eigen::Matrix2d J;
      openingOffset(o, kMargin, xi, &J);
      for (int a = 0; a < 2; ++a) {
        Eigen::Vector2d step = Eigen::Vector2d::Zero();
        step[a] = kFdStep;
        const Eigen::Vector2d fd =
            (openingOffset(o, kMargin, xi + step) - openingOffset(o, kMargin, xi - step)) /
            (2 * kFdStep);
        EXPECT_LT((fd - J.col(a)).norm(), kJacobianTolerance);
      }
    }
  }
}

TEST(GateOpening, PointAndTooLargeMarginCollapseToTheCentre) {
  const GateOpening point;
  EXPECT_EQ(openingOffset(point, 0.0, {3.0, -2.0}).norm(), 0.0);
  EXPECT_EQ(openingOffset(disk(), 1.5, {3.0, -2.0}).norm(), 0.0);  // margin > radius
  EXPECT_DOUBLE_EQ(openingExcess(disk(), kMargin, {1.0, 0.0}), 0.2);
  GateOpening uncertain = disk();
  uncertain.extra_margin = 0.3;
  EXPECT_DOUBLE_EQ(uncertain.usable(kMargin).x(), 0.5);
}

}  // namespace
}  // namespace racer::planning
