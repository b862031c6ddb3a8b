// PerceptionStage: obstacle measurements carry the shape share of their size in their
// covariance (for segments cut by the image border, of the map's largest obstacle at least);
// options are checked.
#include "racer/runtime/perception_stage.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "racer/sim/depth_camera.h"
#include "racer/sim/scenarios.h"
#include "racer/sim/world.h"

namespace racer::runtime {
namespace {

constexpr double kCovarianceTol = 1e-12;  // m^2: the same sums in another order

core::PinholeCamera testCamera() {
  core::PinholeCamera camera;
  camera.body_T_camera = sim::forwardLookingBodyTCamera();
  return camera;
}

Eigen::Isometry3d bodyAt(const Eigen::Vector3d& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = p;
  return T;
}

// A map whose one obstacle has `largest` as its largest semi-axis, m.
core::Track mapWithObstacle(double largest) {
  core::Track map;
  core::Obstacle o;
  o.semi_axes = Eigen::Vector3d(0.3, 0.4, largest);
  map.obstacles.push_back(o);
  return map;
}

// One frame of a sphere at `center` seen from (0, 0, 1.5), through a stage with `options`.
MeasurementBatch seeSphere(const Eigen::Vector3d& center, const PerceptionOptions& options,
                           const core::Track& map = core::Track{}) {
  const core::PinholeCamera camera = testCamera();
  sim::World world;
  world.addSphere(center, 0.5);
  sim::RenderOptions render;
  render.seed = 3;
  const Eigen::Isometry3d world_T_body = bodyAt({0, 0, 1.5});
  const sim::DepthImage img =
      sim::DepthCamera(camera, render).render(world, 0.0, world_T_body * camera.body_T_camera);
  PerceptionStage stage(camera, map, options);
  return stage.process({img.width, img.height, img.depth.data(), 0.0}, world_T_body);
}

// The covariance the stage must give: depth noise at the centre + (share x size)^2, both in
// the camera frame, rotated to the world; the size per axis is the detected semi-axis, at
// least `min_size` (m).
Eigen::Matrix3d expectedCovariance(const MeasurementBatch& batch, const PerceptionOptions& options,
                                   double share, double min_size = 0.0) {
  const core::PinholeCamera camera = testCamera();
  const Eigen::Isometry3d world_T_camera = batch.world_T_body * camera.body_T_camera;
  const perception::ObstacleDetection& ob = batch.obstacles_world[0];
  const Eigen::Vector3d center_camera = world_T_camera.inverse() * ob.center;
  const Eigen::Matrix3d noise =
      worldMeasurement(center_camera, batch.t, batch.world_T_body, camera, options.detection_noise)
          .covariance_world;
  // obstacles_world's extent is |R| times the camera's; R is an axis permutation here (level
  // body, forward-looking camera), so |R|^T undoes it exactly.
  const Eigen::Matrix3d R = world_T_camera.linear();
  const Eigen::Vector3d extent_camera = R.transpose().cwiseAbs() * ob.extent;
  const Eigen::Vector3d shape = (share * extent_camera.cwiseMax(min_size)).array().square();
  return noise + R * shape.asDiagonal() * R.transpose();
}

TEST(PerceptionStage, ObstacleCovarianceAddsTheShapeShareOfItsSize) {
  PerceptionOptions options;
  options.obstacle_shape_share = 0.25;  // the shares measured in closed loop (header)
  options.truncated_obstacle_share = 0.8;
  const MeasurementBatch whole = seeSphere({6.0, 0.0, 1.5}, options);
  ASSERT_EQ(whole.obstacles.size(), 1u);
  ASSERT_FALSE(whole.obstacles_world[0].truncated);
  EXPECT_TRUE(whole.obstacles[0].center.covariance_world.isApprox(
      expectedCovariance(whole, options, options.obstacle_shape_share), kCovarianceTol));

  const core::PinholeCamera camera = testCamera();
  const MeasurementBatch cut = seeSphere({6.0, 6.0 * camera.cx / camera.fx, 1.5}, options);
  ASSERT_EQ(cut.obstacles.size(), 1u);
  ASSERT_TRUE(cut.obstacles_world[0].truncated);
  EXPECT_TRUE(cut.obstacles[0].center.covariance_world.isApprox(
      expectedCovariance(cut, options, options.truncated_obstacle_share), kCovarianceTol));
  // A cut segment is trusted less than the depth noise and the whole-segment share say.
  EXPECT_GT(cut.obstacles[0].center.covariance_world.trace(),
            expectedCovariance(cut, options, options.obstacle_shape_share).trace());

  // A cut segment's unseen part can be as large as the map's largest obstacle (2 m here, far
  // above the sphere's 0.5 m): that size, not the part in view, sets its std. A whole segment
  // keeps its own size.
  constexpr double kLargest = 2.0;  // m
  const MeasurementBatch cut_known =
      seeSphere({6.0, 6.0 * camera.cx / camera.fx, 1.5}, options, mapWithObstacle(kLargest));
  ASSERT_EQ(cut_known.obstacles.size(), 1u);
  ASSERT_TRUE(cut_known.obstacles_world[0].truncated);
  EXPECT_TRUE(cut_known.obstacles[0].center.covariance_world.isApprox(
      expectedCovariance(cut_known, options, options.truncated_obstacle_share, kLargest),
      kCovarianceTol));
  EXPECT_GT(cut_known.obstacles[0].center.covariance_world.trace(),
            cut.obstacles[0].center.covariance_world.trace() +
                2.0 * std::pow(options.truncated_obstacle_share * (kLargest - 0.5), 2));
  EXPECT_TRUE(cut_known.obstacles[0].truncated);

  // A whole segment far smaller than every obstacle of the map (a 0.5 m sphere against a
  // smallest largest semi-axis of 2 m, ratio 0.5) is a partial view: treated like a cut one.
  const MeasurementBatch small = seeSphere({6.0, 0.0, 1.5}, options, mapWithObstacle(kLargest));
  ASSERT_EQ(small.obstacles.size(), 1u);
  ASSERT_FALSE(small.obstacles_world[0].truncated);
  EXPECT_TRUE(small.obstacles[0].truncated);
  EXPECT_TRUE(small.obstacles[0].center.covariance_world.isApprox(
      expectedCovariance(small, options, options.truncated_obstacle_share, kLargest),
      kCovarianceTol));
  // The same view against a map whose obstacles are its size (0.6 m > 0.5 x 0.6 m), or with
  // the partial test off, is whole and keeps its own size.
  for (const double ratio : {options.partial_obstacle_ratio, 0.0}) {
    PerceptionOptions o = options;
    o.partial_obstacle_ratio = ratio;
    const MeasurementBatch whole_known =
        seeSphere({6.0, 0.0, 1.5}, o, mapWithObstacle(ratio > 0.0 ? 0.6 : kLargest));
    ASSERT_EQ(whole_known.obstacles.size(), 1u);
    EXPECT_FALSE(whole_known.obstacles[0].truncated);
    EXPECT_TRUE(whole_known.obstacles[0].center.covariance_world.isApprox(
        expectedCovariance(whole_known, o, o.obstacle_shape_share), kCovarianceTol));
  }

  // Shares of 0: the depth noise alone.
  options.obstacle_shape_share = 0.0;
  const MeasurementBatch plain = seeSphere({6.0, 0.0, 1.5}, options);
  ASSERT_EQ(plain.obstacles.size(), 1u);
  EXPECT_TRUE(plain.obstacles[0].center.covariance_world.isApprox(
      expectedCovariance(plain, options, 0.0), kCovarianceTol));
}

TEST(PerceptionStage, PartialRatioOutsideTheUnitIntervalIsRejectedByName) {
  for (const double bad : {-0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    PerceptionOptions options;
    options.partial_obstacle_ratio = bad;
    std::string why;
    EXPECT_FALSE(options.isValid(&why));
    EXPECT_NE(why.find("partial_obstacle_ratio"), std::string::npos) << why;
  }
}

TEST(PerceptionStage, NegativeOrNonFiniteSharesAreRejectedByName) {
  for (const char* field : {"obstacle_shape_share", "truncated_obstacle_share"}) {
    for (const double bad : {-0.1, std::numeric_limits<double>::quiet_NaN()}) {
      PerceptionOptions options;
      (std::string(field) == "obstacle_shape_share" ? options.obstacle_shape_share
                                                    : options.truncated_obstacle_share) = bad;
      std::string why;
      EXPECT_FALSE(options.isValid(&why));
      EXPECT_NE(why.find(field), std::string::npos) << why;
      EXPECT_THROW(PerceptionStage(testCamera(), core::Track{}, options), std::invalid_argument);
    }
  }
}

}  // namespace
}  // namespace racer::runtime
