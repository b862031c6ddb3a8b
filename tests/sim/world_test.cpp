// sim::World: track gates and obstacles as primitives, moving gates, clutter, and the seeded
// prior map perturbed within each gate's prior_uncertainty.
#include "racer/sim/world.h"

#include <gtest/gtest.h>

#include <cmath>

#include "racer/sim/depth_camera.h"
#include "racer/sim/scenarios.h"

namespace racer::sim {
namespace {

core::Track testTrack() {
  core::Track track;
  core::Gate ring;
  ring.id = "ring";
  ring.shape = core::GateShape::kRing;
  ring.radius = 0.9;
  ring.thickness = 0.06;
  ring.center = {4, 1, 2};
  ring.yaw_deg = 90;
  ring.prior_uncertainty = 0.3;
  ring.motion = std::make_shared<core::LinearMotion>(ring.center, Eigen::Vector3d(0, 0.5, 0), 0.0);
  core::Gate rect;
  rect.id = "rect";
  rect.shape = core::GateShape::kRectangle;
  rect.size = {1.6, 1.2};
  rect.thickness = 0.1;
  rect.center = {8, 0, 1.5};
  rect.prior_uncertainty = 0.5;
  rect.motion = std::make_shared<core::StaticMotion>(rect.center);
  core::Obstacle obstacle;
  obstacle.center = {6, -2, 1};
  obstacle.semi_axes = {0.5, 0.3, 0.2};
  obstacle.rpy_deg = {0, 0, 30};
  obstacle.motion = std::make_shared<core::SinusoidMotion>(obstacle.center,
                                                           Eigen::Vector3d::UnitZ(), 0.5, 4.0, 0.0);
  track.gates = {ring, rect};
  track.sequence = {0, 1};
  track.obstacles = {obstacle};
  return track;
}

TEST(World, TrackBecomesPrimitives) {
  const World world(testTrack());
  const Scene s = world.scene(2.0);
  ASSERT_EQ(s.tori.size(), 1u);
  EXPECT_DOUBLE_EQ(s.tori[0].major_radius, 0.9);
  EXPECT_DOUBLE_EQ(s.tori[0].minor_radius, 0.03);
  EXPECT_TRUE(s.tori[0].axis.isApprox(Eigen::Vector3d::UnitY(), 1e-12));  // yaw 90 deg
  EXPECT_TRUE(s.tori[0].center.isApprox(Eigen::Vector3d(4, 2, 2)));       // moved 0.5 m/s x 2 s
  EXPECT_EQ(s.torus_labels[0], kGateLabelBase + 0);
  ASSERT_EQ(s.boxes.size(), 4u);  // rectangle frame
  ASSERT_EQ(s.ellipsoids.size(), 1u);
  EXPECT_NEAR(s.ellipsoids[0].center.z(), 1.0 + 0.5 * std::sin(M_PI), 1e-12);
  EXPECT_TRUE(s.ground);
  EXPECT_TRUE(world.gateCenter(0, 2.0).isApprox(Eigen::Vector3d(4, 2, 2)));
}

TEST(World, RectangleFrameLeavesTheOpeningFree) {
  const core::Track track = testTrack();
  const core::Gate& rect = track.gates[1];
  const std::vector<BoxPrimitive> boxes = rectangleFrameBoxes(rect, rect.center);
  // Rays along the normal through the opening miss every bar; rays through the bars hit.
  auto hits = [&](const Eigen::Vector3d& offset) {
    const Eigen::Vector3d o = rect.center + offset - 2.0 * rect.normal();
    for (const BoxPrimitive& b : boxes)
      if (intersectBox(o, rect.normal(), b, 0.0, 10.0) > 0.0) return true;
    return false;
  };
  const Eigen::Vector3d u(0, 1, 0), v(0, 0, 1);  // yaw 0: normal +x, width along y
  EXPECT_FALSE(hits(Eigen::Vector3d::Zero()));
  EXPECT_FALSE(hits(0.79 * u));
  EXPECT_FALSE(hits(0.59 * v));
  EXPECT_TRUE(hits(0.85 * u));
  EXPECT_TRUE(hits(-0.65 * v));
  EXPECT_TRUE(hits(0.85 * u + 0.65 * v));  // corner
  EXPECT_FALSE(hits(0.95 * u));            // outside the frame
}

TEST(World, PriorMapIsSeededAndWithinUncertainty) {
  const World world(testTrack());
  const std::vector<core::Gate> a = world.priorMap(1), b = world.priorMap(1), c = world.priorMap(2);
  ASSERT_EQ(a.size(), 2u);
  EXPECT_TRUE(a[0].center.isApprox(b[0].center));
  EXPECT_FALSE(a[0].center.isApprox(c[0].center));
  double mean_ratio = 0.0;
  const int seeds = 400;
  for (int seed = 0; seed < seeds; ++seed) {
    const std::vector<core::Gate> prior = world.priorMap(seed);
    for (int i = 0; i < 2; ++i) {
      const double r = (prior[i].center - world.gates()[i].center).norm();
      EXPECT_LE(r, world.gates()[i].prior_uncertainty + 1e-12);
      mean_ratio += r / world.gates()[i].prior_uncertainty;
      // The motion is shifted by the same offset.
      EXPECT_TRUE((prior[i].motion->position(1.5) - world.gates()[i].motion->position(1.5))
                      .isApprox(prior[i].center - world.gates()[i].center, 1e-12));
    }
  }
  // Uniform in a ball: E[r] = 3/4 R.
  EXPECT_NEAR(mean_ratio / (2 * seeds), 0.75, 0.03);
}

TEST(World, ClutterAndRenderLabels) {
  World world;
  world.addPole({3, 0}, 0.1, 2.0);
  world.addSphere({5, 1, 1}, 0.4);
  core::PinholeCamera cam;
  cam.body_T_camera = forwardLookingBodyTCamera();
  RenderOptions o;
  o.write_labels = true;
  o.noise_k = 0.0;
  const DepthImage img = DepthCamera(cam, o).render(world, 0.0, lookAt({0, 0, 1}, {1, 0, 1}));
  int pole = 0, sphere = 0, ground = 0;
  for (std::uint16_t l : img.labels) {
    pole += l == kPoleLabelBase;
    sphere += l == kSphereLabelBase;
    ground += l == kGroundLabel;
  }
  EXPECT_GT(pole, 500);
  EXPECT_GT(sphere, 500);
  EXPECT_GT(ground, 50000);
  // The pole's front surface, straight ahead at camera height: 3 - 0.1 m.
  EXPECT_NEAR(img.at(319, 239), 2.9, 2e-3);
}

TEST(Scenarios, GatesAreFullyVisibleAndTruthIsConsistent) {
  core::PinholeCamera cam;
  cam.body_T_camera = forwardLookingBodyTCamera();
  std::mt19937 rng(3);
  ScenarioOptions options;
  for (int i = 0; i < 20; ++i) {
    Scenario sc;
    ASSERT_TRUE(makeScenario(options, cam, &rng, &sc));
    EXPECT_TRUE(gateFullyVisible(sc.gate, cam, sc.world_T_camera));
    EXPECT_GE(sc.distance, options.min_distance);
    EXPECT_LE(sc.distance, options.max_distance);
    EXPECT_LE(sc.angle_deg, options.max_angle_deg + 5.0);  // + elevation of the line of sight
    EXPECT_NEAR(sc.center_camera.norm(), sc.distance, 1e-9);
    EXPECT_GT(sc.normal_camera.dot(sc.center_camera), 0.0);  // away from the camera
    EXPECT_GE(sc.gate.center.z() - sc.gate.radius, options.min_clearance);
  }
}

}  // namespace
}  // namespace racer::sim
