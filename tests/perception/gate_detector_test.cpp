// Gate detector behaviour: bad frames, clutter without gates, partial views at the image border,
// two gates in one frame, noise-free exactness, world-frame output with a pose, options checks.
#include "racer/perception/gate_detector.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "racer/sim/depth_camera.h"
#include "racer/sim/scenarios.h"

namespace racer {
namespace {

constexpr double kCenterTol = 0.03;  // m
constexpr double kNormalTolDeg = 3.0;
constexpr double kRadiusTol = 0.03;         // m
constexpr double kExactCenterTol = 0.005;   // m, noise-free frames
constexpr double kPartialCenterMax = 0.15;  // m, any detection of a partially visible ring
// Rectangles: edges from quantiles of the grid cells (gate_accuracy_test, full frames in view:
// 1.7 cm median, 3.2 cm p95 centre error); a frame cut by a pole loses part of two bars.
constexpr double kRectCenterTol = 0.05;  // m
constexpr double kRectSizeTol = 0.08;    // m, opening width / height

core::PinholeCamera testCamera() {
  core::PinholeCamera camera;
  camera.body_T_camera = sim::forwardLookingBodyTCamera();
  return camera;
}

core::Gate ring(const Eigen::Vector3d& center, double radius, double yaw_deg) {
  core::Gate g;
  g.shape = core::GateShape::kRing;
  g.radius = radius;
  g.thickness = 0.05;
  g.center = center;
  g.yaw_deg = yaw_deg;
  return g;
}

Eigen::Isometry3d bodyAt(const Eigen::Vector3d& p, double yaw_deg = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() =
      Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = p;
  return T;
}

perception::FrameDetections detectIn(const sim::World& world, const Eigen::Isometry3d& world_T_body,
                                     std::uint64_t seed, double noise_k = 0.0015,
                                     bool with_pose = false) {
  const core::PinholeCamera camera = testCamera();
  sim::RenderOptions r;
  r.seed = seed;
  r.noise_k = noise_k;
  r.dropout_probability = 0.005;
  const Eigen::Isometry3d world_T_camera = world_T_body * camera.body_T_camera;
  const sim::DepthImage img = sim::DepthCamera(camera, r).render(world, 0.0, world_T_camera);
  perception::GateDetector detector;
  if (!with_pose) return detector.detect({img.width, img.height, img.depth.data()}, camera);
  const Eigen::Vector3d up_camera = perception::upInCamera(world_T_camera);
  return perception::transformDetections(
      detector.detect({img.width, img.height, img.depth.data()}, camera, &up_camera),
      world_T_camera);
}

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// ---------------------------------------------------------------- bad frames

TEST(GateDetectorFrames, BadFramesGiveNoDetectionsAndAReason) {
  const core::PinholeCamera camera = testCamera();
  perception::GateDetector detector;
  const std::size_t n = static_cast<std::size_t>(camera.width) * camera.height;
  std::vector<float> zeros(n, 0.0f);
  auto run = [&](const perception::DepthFrame& f) { return detector.detect(f, camera); };

  perception::FrameDetections d = run({camera.width, camera.height, zeros.data()});
  EXPECT_EQ(d.summary.status, perception::FrameStatus::kNoValidDepth);
  EXPECT_TRUE(d.gates.empty());
  EXPECT_FALSE(d.summary.message.empty());

  std::vector<float> nan_frame(n, 3.0f);
  nan_frame[1234] = std::numeric_limits<float>::quiet_NaN();
  d = run({camera.width, camera.height, nan_frame.data()});
  EXPECT_EQ(d.summary.status, perception::FrameStatus::kNonFiniteDepth);
  EXPECT_NE(d.summary.message.find("NaN"), std::string::npos);

  std::vector<float> inf_frame(n, 3.0f);
  inf_frame[7] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(run({camera.width, camera.height, inf_frame.data()}).summary.status,
            perception::FrameStatus::kNonFiniteDepth);

  std::vector<float> negative(n, 2.0f);
  negative[99] = -1.0f;
  EXPECT_EQ(run({camera.width, camera.height, negative.data()}).summary.status,
            perception::FrameStatus::kNegativeDepth);

  std::vector<float> small(320 * 240, 2.0f);
  d = run({320, 240, small.data()});
  EXPECT_EQ(d.summary.status, perception::FrameStatus::kSizeMismatch);
  EXPECT_NE(d.summary.message.find("320x240"), std::string::npos);

  EXPECT_EQ(run({camera.width, camera.height, nullptr}).summary.status,
            perception::FrameStatus::kMissingData);

  std::vector<float> too_far(n, 50.0f);  // everything beyond max_range
  EXPECT_EQ(run({camera.width, camera.height, too_far.data()}).summary.status,
            perception::FrameStatus::kNoValidDepth);

  core::PinholeCamera broken = camera;
  broken.fx = -1.0;
  EXPECT_EQ(detector.detect({camera.width, camera.height, zeros.data()}, broken).summary.status,
            perception::FrameStatus::kInvalidCamera);
}

TEST(GateDetectorFrames, NonFiniteAllowedAsMissingReturns) {
  sim::World world;
  world.addGate(ring({5, 0, 1.6}, 0.8, 0));
  const core::PinholeCamera camera = testCamera();
  const Eigen::Isometry3d world_T_camera = bodyAt({0, 0, 1.5}) * camera.body_T_camera;
  sim::DepthImage img = sim::DepthCamera(camera).render(world, 0.0, world_T_camera);
  for (std::size_t i = 0; i < img.depth.size(); ++i)
    if (img.depth[i] == 0.0f) img.depth[i] = std::numeric_limits<float>::quiet_NaN();  // REP 118
  perception::GateDetectorOptions options;
  options.allow_non_finite = true;
  perception::GateDetector detector(options);
  const perception::FrameDetections d =
      detector.detect({img.width, img.height, img.depth.data()}, camera);
  ASSERT_TRUE(d.summary.ok()) << d.summary.message;
  ASSERT_EQ(d.gates.size(), 1u);
}

TEST(GateDetectorFrames, RandomGarbageDoesNotCrashOrInventGates) {
  const core::PinholeCamera camera = testCamera();
  perception::GateDetector detector;
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> U(0.0f, 12.0f);
  std::vector<float> frame(static_cast<std::size_t>(camera.width) * camera.height);
  for (int k = 0; k < 3; ++k) {
    for (float& z : frame) z = U(rng);
    const perception::FrameDetections d =
        detector.detect({camera.width, camera.height, frame.data()}, camera);
    EXPECT_TRUE(d.summary.ok());
    EXPECT_TRUE(d.gates.empty());
  }
}

TEST(GateDetectorFrames, InvalidOptionsAreReported) {
  perception::GateDetectorOptions options;
  std::string why;
  EXPECT_TRUE(options.isValid(&why)) << why;
  options.max_radius = 0.1;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("max_radius"), std::string::npos);
  options = {};
  options.segmentation.stride = 0;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("segmentation.stride"), std::string::npos);
  const core::PinholeCamera camera = testCamera();
  std::vector<float> frame(static_cast<std::size_t>(camera.width) * camera.height, 3.0f);
  perception::GateDetector detector(options);
  EXPECT_EQ(detector.detect({camera.width, camera.height, frame.data()}, camera).summary.status,
            perception::FrameStatus::kInvalidOptions);
}

// ---------------------------------------------------------------- scene content

TEST(GateDetectorScenes, PolesSpheresObstaclesAndGroundGiveNoGate) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int gates = 0, obstacles = 0;
  const int scenes = 40;
  for (int i = 0; i < scenes; ++i) {
    sim::World world;
    for (int k = 0; k < 5; ++k)
      world.addPole({1.5 + 8.0 * U(rng), -4.0 + 8.0 * U(rng)}, 0.03 + 0.15 * U(rng),
                    1.0 + 3.0 * U(rng));
    for (int k = 0; k < 4; ++k) {
      const double r = 0.15 + 0.7 * U(rng);
      world.addSphere({2.0 + 7.0 * U(rng), -4.0 + 8.0 * U(rng), r + 2.0 * U(rng)}, r);
    }
    core::Obstacle box_like;
    box_like.center = {3.0 + 5.0 * U(rng), -2.0 + 4.0 * U(rng), 1.0 + U(rng)};
    box_like.semi_axes = {0.2 + 0.6 * U(rng), 0.2 + 0.6 * U(rng), 0.2 + 0.6 * U(rng)};
    box_like.rpy_deg = {0, 0, 90 * U(rng)};
    world.addObstacle(box_like);
    const perception::FrameDetections d = detectIn(world, bodyAt({0, 0, 1.5}), 100 + i);
    ASSERT_TRUE(d.summary.ok());
    EXPECT_TRUE(d.summary.ground_found);
    gates += static_cast<int>(d.gates.size());
    obstacles += static_cast<int>(d.obstacles.size());
  }
  EXPECT_EQ(gates, 0);
  EXPECT_GE(obstacles, 3 * scenes);  // most clutter is reported as obstacles
}

TEST(GateDetectorScenes, TwoRingsAndARectangleInOneFrame) {
  sim::World world;
  const core::Gate near = ring({4.0, 1.2, 1.6}, 0.6, 10);
  const core::Gate far = ring({8.0, -1.5, 2.0}, 1.0, -25);
  core::Gate rect;
  rect.shape = core::GateShape::kRectangle;
  rect.size = {1.4, 1.4};
  rect.thickness = 0.1;
  rect.center = {6.0, 4.0, 1.5};  // not occluded by the near ring
  rect.yaw_deg = 30;
  world.addGate(near);
  world.addGate(far);
  world.addGate(rect);
  world.addPole({5.0, 0.0}, 0.08, 3.0);
  const perception::FrameDetections d = detectIn(world, bodyAt({0, 0, 1.5}), 7, 0.0015, true);
  ASSERT_EQ(d.gates.size(), 3u);
  for (const core::Gate& truth : {near, far, rect}) {
    const perception::GateDetection* best = nullptr;
    for (const perception::GateDetection& g : d.gates)
      if (!best || (g.center - truth.center).norm() < (best->center - truth.center).norm())
        best = &g;
    EXPECT_EQ(best->shape, truth.shape);
    EXPECT_LT((best->center - truth.center).norm(), kCenterTol);
    EXPECT_LT(angleDeg(best->normal, truth.normal()), kNormalTolDeg);  // flying direction
    const double r = truth.shape == core::GateShape::kRing ? truth.radius : truth.openingRadius();
    EXPECT_NEAR(best->radius, r, kRadiusTol);
  }
}

TEST(GateDetectorScenes, RingCutByAPoleInFront) {
  // A pole between camera and ring splits the ring into two image components; the detector
  // completes the circle from both and treats the covered bins as occluded.
  sim::World world;
  world.addGate(ring({6.0, 0.0, 1.8}, 1.0, 10));
  world.addPole({3.0, 0.25}, 0.1, 3.5);
  const perception::FrameDetections d = detectIn(world, bodyAt({0, 0, 1.5}), 11, 0.0015, true);
  ASSERT_EQ(d.gates.size(), 1u);
  EXPECT_LT((d.gates[0].center - world.gates()[0].center).norm(), kCenterTol);
  EXPECT_NEAR(d.gates[0].radius, 1.0, kRadiusTol);
  EXPECT_LT(d.gates[0].visible_fraction, 1.0);  // the occluded bins were excluded
  bool pole_reported = false;
  for (const perception::ObstacleDetection& o : d.obstacles)
    pole_reported |= (o.center.head<2>() - Eigen::Vector2d(3.0, 0.25)).norm() < 0.3;
  EXPECT_TRUE(pole_reported);
}

TEST(GateDetectorScenes, RectangleCutByAPoleInFront) {
  // A pole between camera and frame cuts its top and bottom bars: two image components, each
  // failing the side tests alone. The detector joins them and skips the hidden segments; with
  // the completion off (rect_join_gap = 0) neither piece is a gate.
  sim::World world;
  core::Gate rect;
  rect.shape = core::GateShape::kRectangle;
  rect.size = {1.4, 1.2};
  rect.thickness = 0.1;
  rect.center = {6.0, 0.3, 1.8};
  rect.yaw_deg = 15;
  world.addGate(rect);
  world.addPole({3.0, 0.2}, 0.08, 3.5);
  const perception::FrameDetections d = detectIn(world, bodyAt({0, 0, 1.5}), 13, 0.0015, true);
  ASSERT_EQ(d.gates.size(), 1u);
  EXPECT_EQ(d.gates[0].shape, core::GateShape::kRectangle);
  EXPECT_LT((d.gates[0].center - rect.center).norm(), kRectCenterTol);
  EXPECT_LT((d.gates[0].size - rect.size).cwiseAbs().maxCoeff(), kRectSizeTol);
  EXPECT_LT(angleDeg(d.gates[0].normal, rect.normal()), kNormalTolDeg);
  EXPECT_LT(d.gates[0].visible_fraction, 1.0);  // the hidden segments were left out
  bool pole_reported = false;
  for (const perception::ObstacleDetection& o : d.obstacles)
    pole_reported |= (o.center.head<2>() - Eigen::Vector2d(3.0, 0.2)).norm() < 0.3;
  EXPECT_TRUE(pole_reported);

  perception::GateDetectorOptions no_completion;
  no_completion.rect_join_gap = 0.0;
  const core::PinholeCamera camera = testCamera();
  sim::RenderOptions r;
  r.seed = 13;
  r.noise_k = 0.0015;
  r.dropout_probability = 0.005;
  const Eigen::Isometry3d world_T_camera = bodyAt({0, 0, 1.5}) * camera.body_T_camera;
  const sim::DepthImage img = sim::DepthCamera(camera, r).render(world, 0.0, world_T_camera);
  const Eigen::Vector3d up_camera = perception::upInCamera(world_T_camera);
  perception::GateDetector detector(no_completion);
  EXPECT_TRUE(
      detector.detect({img.width, img.height, img.depth.data()}, camera, &up_camera).gates.empty());
}

TEST(GateDetectorScenes, NoiseFreeRingIsExact) {
  sim::World world;
  world.addGate(ring({5.0, 0.5, 1.8}, 1.0, 30));
  const perception::FrameDetections d = detectIn(world, bodyAt({0, 0, 1.5}), 1, 0.0, true);
  ASSERT_EQ(d.gates.size(), 1u);
  EXPECT_LT((d.gates[0].center - world.gates()[0].center).norm(), kExactCenterTol);
  EXPECT_NEAR(d.gates[0].radius, 1.0, kExactCenterTol);
  EXPECT_LT(angleDeg(d.gates[0].normal, world.gates()[0].normal()), 0.5);
  // The covariance is a positive-definite, small matrix.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(d.gates[0].center_covariance);
  EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  EXPECT_LT(eig.eigenvalues().maxCoeff(), 1e-3);
}

TEST(GateDetectorScenes, PitchedCameraWithPose) {
  // Body pitched down by 15 deg and yawed: ground found from the pose's up direction.
  sim::World world;
  world.addGate(ring({4.0, 2.0, 1.2}, 0.7, 20));
  Eigen::Isometry3d world_T_body = bodyAt({0, 0, 2.0}, 25);
  world_T_body.linear() =
      world_T_body.linear() *
      Eigen::AngleAxisd(15 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const perception::FrameDetections d = detectIn(world, world_T_body, 3, 0.0015, true);
  ASSERT_TRUE(d.summary.ground_found);
  ASSERT_EQ(d.gates.size(), 1u);
  EXPECT_LT((d.gates[0].center - world.gates()[0].center).norm(), kCenterTol);
}

TEST(GateDetectorScenes, PartialViewsAtTheImageBorder) {
  // Rings pushed across the left/right/top image border by yawing / pitching the body.
  const core::PinholeCamera camera = testCamera();
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int mostly_visible = 0, mostly_found = 0, barely_visible = 0, barely_found = 0, wrong = 0;
  std::vector<double> errors;
  for (int i = 0; i < 60; ++i) {
    const double R = 0.5 + U(rng);
    const double dist = 3.0 + 4.0 * U(rng);
    sim::World world;
    world.addGate(ring({dist, 0.0, 1.5 + 0.2 * U(rng)}, R, 40.0 * (U(rng) - 0.5)));
    world.addPole({dist * 0.6, 2.5}, 0.05, 2.5);
    const double half_fov = 0.5 * camera.horizontalFov() * 180.0 / M_PI;
    const double ang = std::atan(R / dist) * 180.0 / M_PI;
    const double yaw = (U(rng) < 0.5 ? -1 : 1) * (half_fov + ang * (2.2 * U(rng) - 1.2));
    const Eigen::Isometry3d world_T_body = bodyAt({0, 0, 1.5}, yaw);
    const Eigen::Isometry3d world_T_camera = world_T_body * camera.body_T_camera;
    // Visible share of the ring's centre line.
    const core::Gate& truth = world.gates()[0];
    const Eigen::Vector3d n = truth.normal(), v = Eigen::Vector3d::UnitZ(),
                          u = v.cross(n).normalized();
    int inside = 0;
    for (int k = 0; k < 72; ++k) {
      const double a = k * 2 * M_PI / 72;
      const Eigen::Vector3d p =
          world_T_camera.inverse() * (truth.center + R * (std::cos(a) * u + std::sin(a) * v));
      const double px = camera.fx * p.x() / p.z() + camera.cx,
                   py = camera.fy * p.y() / p.z() + camera.cy;
      inside += p.z() > 0 && px >= 0 && px < camera.width && py >= 0 && py < camera.height;
    }
    const double visible = inside / 72.0;
    const perception::FrameDetections d = detectIn(world, world_T_body, 500 + i, 0.0015, true);
    bool found = false;
    for (const perception::GateDetection& g : d.gates) {
      const double e = (g.center - truth.center).norm();
      if (e < 0.5 * R) {
        found = true;
        errors.push_back(e);
        EXPECT_LT(e, kPartialCenterMax) << "visible " << visible;
      } else {
        ++wrong;
      }
    }
    if (visible >= 0.8) {
      ++mostly_visible;
      mostly_found += found;
    }
    if (visible < 0.4) {
      ++barely_visible;
      barely_found += found;
    }
  }
  EXPECT_EQ(wrong, 0);
  ASSERT_GT(mostly_visible, 5);
  ASSERT_GT(barely_visible, 5);
  EXPECT_GE(mostly_found, 0.9 * mostly_visible);
  EXPECT_EQ(barely_found, 0);  // short arcs are rejected (min_visible = 0.5)
  std::sort(errors.begin(), errors.end());
  ASSERT_FALSE(errors.empty());
  EXPECT_LT(errors[errors.size() / 2], kCenterTol);
  std::printf(
      "partial views: %d/%d found with >= 80%% visible, %d/%d with < 40%%, median error "
      "%.2f cm over %zu detections\n",
      mostly_found, mostly_visible, barely_found, barely_visible, 100 * errors[errors.size() / 2],
      errors.size());
}

TEST(GateDetectorScenes, ObstacleCutByTheImageBorderIsMarkedTruncated) {
  // A sphere straight ahead is whole; the same sphere centred on the image's left border is
  // half in view: marked truncated, and its fitted centre is pulled into the image (why the
  // closed loop trusts it less: runtime::PerceptionOptions::truncated_obstacle_share).
  constexpr double kRange = 6.0, kRadius = 0.5;  // m
  constexpr double kWholeCenterMax = 0.1;        // m: trimmed-extent centre of a whole sphere
  constexpr double kCutCenterMin = 0.2;          // m: about half the radius for half a sphere
  const core::PinholeCamera camera = testCamera();
  for (const bool at_border : {false, true}) {
    sim::World world;
    const double y = at_border ? kRange * camera.cx / camera.fx : 0.0;  // u = 0 at x = kRange
    const Eigen::Vector3d center(kRange, y, 1.5);
    world.addSphere(center, kRadius);
    const perception::FrameDetections d = detectIn(world, bodyAt({0, 0, 1.5}), 7, 0.0015, true);
    ASSERT_EQ(d.obstacles.size(), 1u) << at_border;
    EXPECT_EQ(d.obstacles[0].truncated, at_border);
    const double error = (d.obstacles[0].center - center).norm();
    if (at_border)
      EXPECT_GT(error, kCutCenterMin);
    else
      EXPECT_LT(error, kWholeCenterMax);
  }
}

TEST(GateDetectorScenes, MovingGateRenderedAtTime) {
  core::Gate g = ring({5.0, 0.0, 1.8}, 0.8, 0);
  g.motion =
      std::make_shared<core::SinusoidMotion>(g.center, Eigen::Vector3d::UnitY(), 1.0, 4.0, 0.0);
  sim::World world;
  world.addGate(g);
  const core::PinholeCamera camera = testCamera();
  const Eigen::Isometry3d world_T_camera = bodyAt({0, 0, 1.5}) * camera.body_T_camera;
  perception::GateDetector detector;
  for (double t : {0.0, 1.0, 3.0}) {
    const sim::DepthImage img = sim::DepthCamera(camera).render(world, t, world_T_camera);
    const Eigen::Vector3d up_camera = perception::upInCamera(world_T_camera);
    const perception::FrameDetections d = perception::transformDetections(
        detector.detect({img.width, img.height, img.depth.data()}, camera, &up_camera),
        world_T_camera);
    ASSERT_EQ(d.gates.size(), 1u) << "t=" << t;
    EXPECT_LT((d.gates[0].center - world.gateCenter(0, t)).norm(), kCenterTol) << "t=" << t;
  }
}

// The early ring tests (on the RANSAC circle and the first refit) only skip work: on stereo
// scenes (seeds other than the accuracy test's) every gate and obstacle is the same with them
// off. Fails when their slack drops a ring that the final tests would accept.
TEST(GateDetectorScenes, EarlyRingTestsChangeNoDetection) {
  core::PinholeCamera camera = testCamera();
  camera.fx = camera.fy = 337.2;  // stereo model of config/cameras/d435_stereo_640x480.yaml
  camera.min_range = 0.3;
  camera.stereo.baseline = 0.05;
  camera.stereo.subpixel = 0.07;
  perception::GateDetectorOptions off;
  off.early_ring_tests = false;
  int gates = 0;
  for (core::GateShape shape : {core::GateShape::kRing, core::GateShape::kRectangle}) {
    perception::GateDetector with_early, without_early(off);
    const sim::ScenarioOptions options = sim::realisticScenarioOptions(shape);
    std::mt19937 rng(shape == core::GateShape::kRing ? 41 : 42);
    for (int i = 0; i < 12; ++i) {
      sim::Scenario sc;
      if (!sim::makeScenario(options, camera, &rng, &sc)) continue;
      sim::RenderOptions render;
      render.seed = 500 + i;
      const sim::DepthImage img =
          sim::DepthCamera(camera, render).render(sc.scene(), sc.world_T_camera);
      const perception::DepthFrame frame{img.width, img.height, img.depth.data()};
      const perception::FrameDetections a = with_early.detect(frame, camera);
      const perception::FrameDetections b = without_early.detect(frame, camera);
      ASSERT_EQ(a.gates.size(), b.gates.size()) << "scene " << i;
      ASSERT_EQ(a.obstacles.size(), b.obstacles.size()) << "scene " << i;
      for (std::size_t k = 0; k < a.gates.size(); ++k) {
        EXPECT_EQ(a.gates[k].shape, b.gates[k].shape) << "scene " << i;
        EXPECT_LT((a.gates[k].center - b.gates[k].center).norm(), 1e-9) << "scene " << i;
        EXPECT_NEAR(a.gates[k].radius, b.gates[k].radius, 1e-9) << "scene " << i;
      }
      gates += static_cast<int>(a.gates.size());
    }
  }
  EXPECT_GE(gates, 12);  // the scenes do hold gates the comparison covers
}

}  // namespace
}  // namespace racer
