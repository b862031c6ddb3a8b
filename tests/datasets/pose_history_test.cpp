// PoseHistory: time-ordered insertion, duplicates, linear + slerp interpolation, max gap.
#include <gtest/gtest.h>

#include <cmath>

#include "racer/datasets/dataset.h"

namespace racer::datasets {
namespace {

// Interpolation is a few double operations on values of order 1-10: 1e-12 is ~1e4 ulp.
constexpr double kExact = 1e-12;

StampedPose pose(double t, const Eigen::Vector3d& p, double yaw_rad) {
  StampedPose s;
  s.t = t;
  s.world_T_body.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  s.world_T_body.translation() = p;
  return s;
}

double yawOf(const Eigen::Isometry3d& T) {
  const Eigen::Vector3d x = T.rotation() * Eigen::Vector3d::UnitX();
  return std::atan2(x.y(), x.x());
}

TEST(PoseHistory, LinearTranslationAndSlerpRotation) {
  PoseHistory h;
  ASSERT_TRUE(h.add(pose(1.0, {0, 0, 1}, 0.0)));
  ASSERT_TRUE(h.add(pose(2.0, {4, -2, 3}, M_PI / 2)));
  const auto q = h.at(1.25, 10.0);
  ASSERT_TRUE(q.has_value());
  EXPECT_NEAR((q->translation() - Eigen::Vector3d(1.0, -0.5, 1.5)).norm(), 0.0, kExact);
  // Slerp at a = 0.25 of a 90 degree turn about z: 22.5 degrees, still a rotation about z.
  EXPECT_NEAR(yawOf(*q), M_PI / 8, kExact);
  EXPECT_NEAR((q->rotation() * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ()).norm(), 0.0,
              kExact);
  EXPECT_NEAR(q->rotation().determinant(), 1.0, kExact);
}

TEST(PoseHistory, SlerpTakesTheShortWayAcrossPi) {
  PoseHistory h;
  h.add(pose(0.0, {0, 0, 0}, M_PI - 0.1));
  h.add(pose(1.0, {0, 0, 0}, -M_PI + 0.1));  // 0.2 rad further, across +-pi
  const auto q = h.at(0.5, 10.0);
  ASSERT_TRUE(q.has_value());
  EXPECT_NEAR(std::abs(yawOf(*q)), M_PI, 1e-9);
}

TEST(PoseHistory, ExactSampleTimesReturnTheSamplesBitForBit) {
  PoseHistory h;
  const StampedPose a = pose(0.1, {1.0 / 3.0, 2, 3}, 0.3), b = pose(0.2, {2, 2, 2}, 0.7);
  h.add(a);
  h.add(b);
  EXPECT_EQ(h.at(0.1, 1.0)->matrix(), a.world_T_body.matrix());
  EXPECT_EQ(h.at(0.2, 1.0)->matrix(), b.world_T_body.matrix());
}

TEST(PoseHistory, OutsideTheRangeOrAcrossAGapGivesNothing) {
  PoseHistory h;
  h.add(pose(0.0, {0, 0, 0}, 0));
  h.add(pose(0.1, {1, 0, 0}, 0));
  h.add(pose(0.5, {2, 0, 0}, 0));  // 0.4 s gap before this one
  EXPECT_FALSE(h.at(-0.01, 1.0).has_value());
  EXPECT_FALSE(h.at(0.51, 1.0).has_value());
  EXPECT_TRUE(h.at(0.05, 0.15).has_value());
  EXPECT_FALSE(h.at(0.3, 0.15).has_value());  // inside the gap
  EXPECT_TRUE(h.at(0.3, 0.45).has_value());
  EXPECT_TRUE(h.at(0.5, 0.15).has_value());  // exact sample: no gap involved
  EXPECT_FALSE(h.at(std::nan(""), 1.0).has_value());
}

TEST(PoseHistory, UnsortedInputIsSortedAndDuplicatesKeepTheFirst) {
  PoseHistory h;
  EXPECT_TRUE(h.add(pose(0.3, {3, 0, 0}, 0)));
  EXPECT_TRUE(h.add(pose(0.1, {1, 0, 0}, 0)));
  EXPECT_TRUE(h.add(pose(0.2, {2, 0, 0}, 0)));
  EXPECT_FALSE(h.add(pose(0.2, {99, 0, 0}, 0)));  // duplicate time: first one kept
  EXPECT_FALSE(h.add(pose(std::nan(""), {0, 0, 0}, 0)));
  ASSERT_EQ(h.size(), 3u);
  for (std::size_t i = 0; i < h.size(); ++i)
    EXPECT_NEAR(h.poses()[i].world_T_body.translation().x(), double(i + 1), kExact);
  EXPECT_NEAR(h.at(0.25, 1.0)->translation().x(), 2.5, kExact);
  EXPECT_DOUBLE_EQ(h.startTime(), 0.1);
  EXPECT_DOUBLE_EQ(h.endTime(), 0.3);
}

TEST(SkipLog, CountsByReasonKeepsExamplesAndMerges) {
  SkipLog a, b;
  a.add("missing file", "depth/1.png");
  a.add("missing file", "depth/2.png");
  b.add("wrong size", "depth/3.png");
  a.merge(b);
  EXPECT_EQ(a.total(), 3);
  EXPECT_EQ(a.count("missing file"), 2);
  EXPECT_EQ(a.count("wrong size"), 1);
  EXPECT_EQ(a.count("other"), 0);
  ASSERT_EQ(a.examples().size(), 3u);
  EXPECT_EQ(a.examples()[0], "depth/1.png: missing file");
  for (int i = 0; i < 50; ++i) a.add("bad", "x");
  EXPECT_EQ(a.total(), 53);
  EXPECT_LE(a.examples().size(), 20u);
}

}  // namespace
}  // namespace racer::datasets
