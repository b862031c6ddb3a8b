// GateTracks: association to the nearest same-shape gate, one detection per gate and frame,
// track resets after lost lock, the prior-pattern offset filter, grown learnt obstacles.
#include "racer/estimation/gate_tracks.h"

#include <gtest/gtest.h>

#include <random>

namespace racer::estimation {
namespace {

constexpr double kMeasurementStd = 0.05;  // m, the detections' simulated noise
// m: a static track after ~20 detections of 5 cm noise is within a few sigma / sqrt(20).
constexpr double kConvergedTolerance = 0.05;
constexpr double kFrameDt = 1.0 / 30.0;  // s

core::Gate ring(const std::string& id, const Eigen::Vector3d& center, double prior_std) {
  core::Gate g;
  g.id = id;
  g.center = center;
  g.motion = std::make_shared<core::StaticMotion>(center);
  g.prior_uncertainty = prior_std;
  return g;
}

// Two rings 10 m apart on the x axis; the second with a wide prior.
core::Track twoRings() {
  core::Track map;
  map.gates = {ring("A", {10, 0, 2}, 0.5), ring("B", {20, 0, 2}, 3.0)};
  map.sequence = {0, 1};
  return map;
}

GateMeasurement detection(const Eigen::Vector3d& p, double t,
                          core::GateShape shape = core::GateShape::kRing) {
  GateMeasurement m;
  m.position.t = t;
  m.position.position_world = p;
  m.position.covariance_world = Eigen::Matrix3d::Identity() * kMeasurementStd * kMeasurementStd;
  m.shape = shape;
  return m;
}

TEST(GateTracks, DetectionGoesToTheNearestGateOnly) {
  GateTracks tracks(twoRings(), GateTracksOptions{});
  const Eigen::Vector3d a_true(10.3, 0.2, 2.0);
  for (int k = 0; k < 20; ++k) {
    const std::vector<int> assigned = tracks.updateGates({detection(a_true, k * kFrameDt)});
    ASSERT_EQ(assigned.size(), 1u);
    EXPECT_EQ(assigned[0], 0);
  }
  const double t = 20 * kFrameDt;
  EXPECT_LT((tracks.gatePrediction(0)->position(t) - a_true).norm(), kConvergedTolerance);
  // B's wide prior never took A's detections.
  EXPECT_LT((tracks.gatePrediction(1)->position(t) - Eigen::Vector3d(20, 0, 2)).norm(), 1e-9);
}

TEST(GateTracks, OneDetectionPerGateAndFrameTheNearest) {
  GateTracks tracks(twoRings(), GateTracksOptions{});
  const std::vector<int> assigned =
      tracks.updateGates({detection({11.0, 0, 2}, 0.0), detection({10.1, 0, 2}, 0.0)});
  EXPECT_EQ(assigned, (std::vector<int>{-1, 0}));
}

TEST(GateTracks, ShapesMustMatch) {
  GateTracks tracks(twoRings(), GateTracksOptions{});
  const std::vector<int> assigned =
      tracks.updateGates({detection({10.0, 0, 2}, 0.0, core::GateShape::kRectangle)});
  EXPECT_EQ(assigned, (std::vector<int>{-1}));
}

TEST(GateTracks, LostTrackRestartsAtTheDetections) {
  core::Track map;
  map.gates = {ring("A", {10, 0, 2}, 0.5)};
  map.sequence = {0};
  GateTracksOptions options;
  GateTracks tracks(map, options);
  int k = 0;
  for (; k < 20; ++k) tracks.updateGates({detection({10, 0, 2}, k * kFrameDt)});  // locked
  ASSERT_EQ(tracks.resets(), 0);
  const Eigen::Vector3d moved(10, 3, 2);  // the gate jumps: every detection is now rejected
  for (int r = 0; r < options.reset_after; ++r, ++k)
    tracks.updateGates({detection(moved, k * kFrameDt)});
  EXPECT_EQ(tracks.resets(), 1);
  EXPECT_LT((tracks.gatePrediction(0)->position(k * kFrameDt) - moved).norm(), 3 * kMeasurementStd);
}

TEST(GateTracks, PriorPatternPlusOffsetConverges) {
  core::Gate g = ring("S", {10, 0, 2}, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d::UnitY();
  g.motion = std::make_shared<core::SinusoidMotion>(g.center, axis, 0.8, 4.0, 0.0);
  core::Track map;
  map.gates = {g};
  map.sequence = {0};
  const Eigen::Vector3d offset(0.6, -0.4, 0.2);  // the prior map's error
  const core::OffsetMotion truth(g.motion, offset);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, kMeasurementStd);
  GateTracksOptions options;
  options.prior_motion = true;  // the ablation this test is about
  GateTracks tracks(map, options);
  for (int k = 0; k < 60; ++k) {
    const double t = k * kFrameDt;
    const Eigen::Vector3d p =
        truth.position(t) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    tracks.updateGates({detection(p, t)});
  }
  EXPECT_EQ(tracks.resets(), 0);
  const double ahead = 60 * kFrameDt + 1.0;  // 1 s ahead: the pattern carries the prediction
  EXPECT_LT((tracks.gatePrediction(0)->position(ahead) - truth.position(ahead)).norm(),
            kConvergedTolerance);
  // Without the pattern nothing of the motion is known before a detection: the prior centre.
  GateTracksOptions learnt;
  learnt.prior_motion = false;
  GateTracks learning(map, learnt);
  EXPECT_LT((learning.gatePrediction(0)->position(0.0) - g.center).norm(), 1e-9);
}

TEST(GateTracks, LearntObstacleGrowsWithItsUncertainty) {
  core::Track map = twoRings();
  core::Obstacle ob;
  ob.id = "O";
  ob.center = Eigen::Vector3d(15, 0, 2);
  ob.semi_axes = Eigen::Vector3d(0.5, 0.5, 0.5);
  ob.motion = std::make_shared<core::StaticMotion>(ob.center);
  map.obstacles = {ob};
  GateTracksOptions options;
  options.obstacle_sigmas = 1.0;
  GateTracks tracks(map, options);
  const core::Track predicted = tracks.predictedTrack(0.0);
  ASSERT_EQ(predicted.obstacles.size(), 1u);
  const double grow = predicted.obstacles[0].semi_axes.x() - ob.semi_axes.x();
  EXPECT_GT(grow, 0.0);
  EXPECT_LE(grow, options.obstacle_max_inflation + 1e-12);
  options.obstacle_sigmas = 0.0;
  GateTracks plain(map, options);
  EXPECT_DOUBLE_EQ(plain.predictedTrack(0.0).obstacles[0].semi_axes.x(), ob.semi_axes.x());
}

TEST(GateTracks, InvalidInputIsRejected) {
  GateTracksOptions options;
  options.reset_std = 0.0;
  std::string why;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("reset_std"), std::string::npos);
  EXPECT_THROW(GateTracks(twoRings(), options), std::invalid_argument);
  EXPECT_THROW(GateTracks(core::Track{}, GateTracksOptions{}), std::invalid_argument);
}

}  // namespace
}  // namespace racer::estimation
