// Replay stage pieces: visibility, detection matching, metrics, the closed loop's detection
// filter and nearest-gate association, and options validation.
#include "racer/apps/replay_pipeline.h"

#include <gtest/gtest.h>

#include <cmath>

#include "racer/apps/loaders.h"

namespace racer::apps {
namespace {

core::Gate ring(const std::string& id, const Eigen::Vector3d& c, double yaw_deg) {
  core::Gate g;
  g.id = id;
  g.shape = core::GateShape::kRing;
  g.radius = 1.0;
  g.thickness = 0.1;
  g.center = c;
  g.yaw_deg = yaw_deg;
  g.motion = std::make_shared<core::StaticMotion>(c);
  return g;
}

perception::GateDetection detection(const Eigen::Vector3d& c, double radius = 1.0) {
  perception::GateDetection d;
  d.center = c;
  d.radius = radius;
  return d;
}

class ReplayPieces : public ::testing::Test {
 protected:
  void SetUp() override {
    camera_ = loadCamera(std::string(RACER_CONFIG_DIR) + "/cameras/d435_640x480.yaml");
    world_T_body_.translation() = Eigen::Vector3d(0.0, 0.0, 2.0);  // looking along +x
    world_T_camera_ = world_T_body_ * camera_.body_T_camera;
  }
  core::PinholeCamera camera_;
  Eigen::Isometry3d world_T_body_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d world_T_camera_;
};

TEST_F(ReplayPieces, VisibilityNeedsTheCentreInViewInRangeAndFacing) {
  core::Track track;
  track.gates = {ring("ahead", {5, 0, 2}, 0),        // visible
                 ring("behind", {-5, 0, 2}, 0),      // behind the camera
                 ring("far", {12, 0, 2}, 0),         // beyond max_range 10 m
                 ring("edge_on", {5, 0.5, 2}, 90),   // line of sight 84 deg off its normal
                 ring("aside", {5, 6, 2}, 0),        // 50 deg off axis: outside the 87 deg FOV
                 ring("oblique", {5, 1, 2}, 45),     // 34 deg off the normal: visible
                 ring("reverse", {6, -1, 2}, 180)};  // seen from its back side: still visible
  const std::vector<int> v = visibleGates(track, 0.0, world_T_camera_, camera_, 60.0);
  EXPECT_EQ(v, (std::vector<int>{0, 5, 6}));
  // A tighter angle drops the oblique gate.
  EXPECT_EQ(visibleGates(track, 0.0, world_T_camera_, camera_, 30.0), (std::vector<int>{0, 6}));
}

TEST_F(ReplayPieces, MatchingIsGreedyByDistanceAndShapeAware) {
  core::Track track;
  track.gates = {ring("A", {5, 0, 2}, 0), ring("B", {8, 3, 2}, 0)};
  perception::GateDetection rect = detection({8, 3, 2});
  rect.shape = core::GateShape::kRectangle;
  const std::vector<perception::GateDetection> dets = {
      detection({5.2, 0, 2}),  // second nearest to A: false positive (duplicate)
      detection({5.1, 0, 2}),  // nearest to A: true positive
      detection({7, 0, 2}),    // 2 m from A: false positive
      rect};                   // on B but the wrong shape
  const FrameMatch m = matchDetections(dets, track, 0.0, world_T_camera_, camera_, 0.5, 60.0);
  EXPECT_EQ(m.detection_gate, (std::vector<int>{-1, 0, -1, -1}));
  EXPECT_NEAR(m.detection_error[1], 0.1, 1e-12);
  DetectionMetrics metrics(2);
  metrics.add(m);
  EXPECT_EQ(metrics.detections(), 4);
  EXPECT_EQ(metrics.truePositives(), 1);
  EXPECT_DOUBLE_EQ(metrics.precision(), 0.25);
  // Both gates are in view; only A was found.
  EXPECT_EQ(m.visible, (std::vector<int>{0, 1}));
  EXPECT_DOUBLE_EQ(metrics.recall(), 0.5);
  EXPECT_EQ(metrics.gates()[0].visible_detected, 1);
  EXPECT_EQ(metrics.gates()[1].visible_detected, 0);
  metrics.add(FrameMatch{});  // an empty frame changes nothing
  EXPECT_DOUBLE_EQ(metrics.recall(), 0.5);
  EXPECT_TRUE(std::isnan(DetectionMetrics(2).recall()));
  EXPECT_TRUE(std::isnan(DetectionMetrics(2).precision()));
}

TEST_F(ReplayPieces, FilterDropsImplausibleSizesAndDuplicates) {
  core::Track map;
  map.gates = {ring("A", {5, 0, 2}, 0)};
  const std::vector<perception::GateDetection> dets = {
      detection({5, 0, 2}, 1.05),    // kept
      detection({5.2, 0, 2}, 1.0),   // 0.2 m from the first: duplicate
      detection({5, 3, 2}, 0.5),     // radius 0.5 m off: clutter
      detection({5, -3, 2}, 0.95)};  // kept
  const FilteredGates f = filterGateDetections(dets, map, world_T_body_, camera_, 1.5, {}, {});
  EXPECT_EQ(f.detection_index, (std::vector<int>{0, 3}));
  ASSERT_EQ(f.measurements.size(), 2u);
  EXPECT_LT((f.measurements[1].position_world - Eigen::Vector3d(5, -3, 2)).norm(), 1e-9);
  EXPECT_DOUBLE_EQ(f.measurements[0].t, 1.5);
}

TEST_F(ReplayPieces, AssociationKeepsTheNearestMeasurementPerGate) {
  auto at = [](const Eigen::Vector3d& p) {
    estimation::PositionMeasurement m;
    m.position_world = p;
    return m;
  };
  const std::vector<core::TimeFunctionPtr> predictions = {
      std::make_shared<core::StaticMotion>(Eigen::Vector3d(0, 0, 0)),
      std::make_shared<core::StaticMotion>(Eigen::Vector3d(10, 0, 0))};
  const std::vector<core::GateShape> ring_shapes(2, core::GateShape::kRing);
  const std::vector<int> best = associateNearestGate(
      {at({1, 0, 0}), at({0.5, 0, 0}), at({9, 0, 0})},
      std::vector<core::GateShape>(3, core::GateShape::kRing), predictions, ring_shapes, 0.0);
  EXPECT_EQ(best, (std::vector<int>{1, 2}));
}

TEST(ReplayOptionsTest, Validity) {
  ReplayOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why)) << why;
  o.match_distance = 0.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("match_distance"), std::string::npos);
  o = ReplayOptions();
  o.max_view_angle_deg = 120.0;
  EXPECT_FALSE(o.isValid(&why));
  o = ReplayOptions();
  o.filter.duplicate_distance = -1.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("filter.duplicate_distance"), std::string::npos);
  EXPECT_THROW(ReplayPipeline(core::PinholeCamera{}, std::nullopt, std::nullopt, std::nullopt,
                              [] {
                                ReplayOptions bad;
                                bad.prediction_horizon = -1.0;
                                return bad;
                              }()),
               std::invalid_argument);
}

}  // namespace
}  // namespace racer::apps
