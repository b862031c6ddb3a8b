// Depth frame validation, 16-bit conversion, back-projection (camera and world frames), ground
// segmentation, obstacle ellipsoids and detection frame transforms.
#include "racer/perception/depth_frame.h"

#include <gtest/gtest.h>

#include <cmath>

#include "racer/perception/detections.h"
#include "racer/perception/gate_detector.h"
#include "racer/perception/obstacle_detector.h"
#include "racer/perception/segmentation.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/scenarios.h"

namespace racer::perception {
namespace {

constexpr double kTol = 1e-5;

core::PinholeCamera testCamera() {
  core::PinholeCamera camera;
  camera.body_T_camera = sim::forwardLookingBodyTCamera();
  return camera;
}

TEST(DepthFrame, CheckCountsValidPixels) {
  const core::PinholeCamera cam = testCamera();
  std::vector<float> d(static_cast<std::size_t>(cam.width) * cam.height, 0.0f);
  d[0] = 1.0f;
  d[1] = 0.1f;   // below min_range
  d[2] = 11.0f;  // beyond max_range
  const FrameCheck c = checkDepthFrame({cam.width, cam.height, d.data()}, cam);
  EXPECT_TRUE(c.ok());
  EXPECT_EQ(c.valid_pixels, 1);
  EXPECT_STREQ(toString(FrameStatus::kSizeMismatch), "size_mismatch");
}

TEST(DepthFrame, Uint16ToMetresAndBackProjection) {
  core::PinholeCamera cam = testCamera();
  const std::vector<std::uint16_t> units = [&] {
    std::vector<std::uint16_t> u(static_cast<std::size_t>(cam.width) * cam.height, 0);
    u[100 * cam.width + 200] = 2500;  // 2.5 m at (u, v) = (200, 100)
    return u;
  }();
  std::vector<float> metres;
  depthFromUint16(units.data(), cam.width, cam.height, cam.depth_scale, &metres);
  EXPECT_FLOAT_EQ(metres[100 * cam.width + 200], 2.5f);
  const DepthFrame frame{cam.width, cam.height, metres.data()};
  const std::vector<Eigen::Vector3f> p_camera = depthToPoints(frame, cam);
  ASSERT_EQ(p_camera.size(), 1u);
  EXPECT_NEAR(p_camera[0].x(), 2.5 * (200 - cam.cx) / cam.fx, kTol);
  EXPECT_NEAR(p_camera[0].y(), 2.5 * (100 - cam.cy) / cam.fy, kTol);
  EXPECT_NEAR(p_camera[0].z(), 2.5, kTol);
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  world_T_body.translation() = Eigen::Vector3d(1, 2, 3);
  const Eigen::Isometry3d world_T_camera = world_T_body * cam.body_T_camera;
  const std::vector<Eigen::Vector3f> p_world = depthToPoints(frame, cam, 1, &world_T_camera);
  ASSERT_EQ(p_world.size(), 1u);
  EXPECT_TRUE(
      p_world[0].cast<double>().isApprox(world_T_camera * p_camera[0].cast<double>(), 1e-6));
  EXPECT_NEAR(p_world[0].x(), 1.0 + 2.5, kTol);  // camera z is body x
  // A wrongly sized frame gives no points.
  EXPECT_TRUE(depthToPoints({10, 10, metres.data()}, cam).empty());
}

TEST(Segmentation, GroundPlaneMatchesCameraHeight) {
  const core::PinholeCamera cam = testCamera();
  sim::World world;
  world.addSphere({4, 0.5, 1.2}, 0.4);
  const double height = 1.3;
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  world_T_body.translation() = Eigen::Vector3d(0, 0, height);
  const sim::DepthImage img =
      sim::DepthCamera(cam).render(world, 0.0, world_T_body * cam.body_T_camera);
  FrameSegmenter segmenter;
  Segmentation seg;
  segmenter.segment({img.width, img.height, img.depth.data()}, cam, -Eigen::Vector3d::UnitY(),
                    &seg);
  ASSERT_TRUE(seg.ground_found);
  EXPECT_NEAR(seg.ground_plane[3], height, 0.02);                               // d = height
  EXPECT_GT(seg.ground_plane.head<3>().dot(-Eigen::Vector3d::UnitY()), 0.999);  // up = -y
  ASSERT_EQ(seg.clusters.size(), 1u);                                           // the sphere
  EXPECT_NEAR(seg.clusters[0].centroid.z(), 4.0 - 0.25, 0.15);
}

TEST(ObstacleDetector, SphereEllipsoidFromFrontSurface) {
  const core::PinholeCamera cam = testCamera();
  sim::World world;
  const Eigen::Vector3d c(5.0, -0.8, 1.5);
  world.addSphere(c, 0.5);
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  world_T_body.translation() = Eigen::Vector3d(0, 0, 1.5);
  const Eigen::Isometry3d world_T_camera = world_T_body * cam.body_T_camera;
  const sim::DepthImage img = sim::DepthCamera(cam).render(world, 0.0, world_T_camera);
  GateDetector detector;
  const Eigen::Vector3d up_camera = upInCamera(world_T_camera);
  const FrameDetections d = transformDetections(
      detector.detect({img.width, img.height, img.depth.data()}, cam, &up_camera), world_T_camera);
  ASSERT_TRUE(d.gates.empty());
  ASSERT_EQ(d.obstacles.size(), 1u);
  EXPECT_LT((d.obstacles[0].center - c).norm(), 0.15);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(d.obstacles[0].extent[i], 0.5, 0.15);
  ObstacleDetector small;
  ObstacleDetection out;
  EXPECT_FALSE(small.fit({Eigen::Vector3f(1, 2, 3)}, &out));
}

TEST(Detections, TransformToWorld) {
  GateDetection g;
  g.center = {0, 0, 5};
  g.normal = {0, 0, 1};
  g.center_covariance = Eigen::Vector3d(1, 2, 3).asDiagonal();
  ObstacleDetection o;
  o.center = {1, 0, 4};
  o.extent = {0.1, 0.2, 0.3};
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  world_T_camera.linear() = sim::forwardLookingBodyTCamera().linear();
  world_T_camera.translation() = Eigen::Vector3d(0, 0, 1);
  const GateDetection gw = transformGate(g, world_T_camera);
  EXPECT_TRUE(gw.center.isApprox(Eigen::Vector3d(5, 0, 1)));
  EXPECT_TRUE(gw.normal.isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_NEAR(gw.center_covariance(0, 0), 3.0, 1e-12);  // camera z variance -> world x
  const ObstacleDetection ow = transformObstacle(o, world_T_camera);
  EXPECT_TRUE(ow.center.isApprox(Eigen::Vector3d(4, -1, 1)));
  EXPECT_TRUE(ow.extent.isApprox(Eigen::Vector3d(0.3, 0.1, 0.2)));
  FrameDetections frame_camera;
  frame_camera.gates = {g};
  frame_camera.obstacles = {o};
  frame_camera.summary.segments = 4;
  const FrameDetections frame_world = transformDetections(frame_camera, world_T_camera);
  ASSERT_EQ(frame_world.gates.size(), 1u);
  ASSERT_EQ(frame_world.obstacles.size(), 1u);
  EXPECT_TRUE(frame_world.gates[0].center.isApprox(gw.center));
  EXPECT_TRUE(frame_world.obstacles[0].extent.isApprox(ow.extent));
  EXPECT_EQ(frame_world.summary.segments, 4);
  // World up (+z) seen from a forward-looking camera is -y (OpenCV axes: y down).
  EXPECT_TRUE(upInCamera(world_T_camera).isApprox(-Eigen::Vector3d::UnitY()));
}

TEST(GateDetector, RejectsInvalidUpPrior) {
  const core::PinholeCamera cam = testCamera();
  const std::vector<float> depth(static_cast<std::size_t>(cam.width) * cam.height, 3.0f);
  GateDetector detector;
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const Eigen::Vector3d nan(std::nan(""), 0.0, 1.0);
  for (const Eigen::Vector3d* up : {&zero, &nan}) {
    const FrameDetections d = detector.detect({cam.width, cam.height, depth.data()}, cam, up);
    EXPECT_EQ(d.summary.status, FrameStatus::kInvalidOptions);
    EXPECT_NE(d.summary.message.find("up_camera"), std::string::npos);
  }
}

}  // namespace
}  // namespace racer::perception
