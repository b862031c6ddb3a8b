

// GateTracks: association to the nearest same-shape gate, one detection per gate and frame,
// track resets after lost lock, the prior-pattern offset filter, grown learnt obstacles.
#include "racer/estimation/gate_tracks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "racer/core/random.h"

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

// A gate takes detections only within 2 x prior_uncertainty + excursion + 1 m of its published
// centre: A (prior 0.5 m) within 2 m, B (prior 3 m) within 7 m.
TEST(GateTracks, DetectionFarFromEveryPublishedGateGoesToNone) {
  GateTracks tracks(twoRings(), GateTracksOptions{});
  EXPECT_EQ(tracks.updateGates({detection({10, 5, 2}, 0.0)}), std::vector<int>{-1});
  EXPECT_EQ(tracks.updateGates({detection({10, 1.5, 2}, 0.1)}), std::vector<int>{0});
  EXPECT_EQ(tracks.updateGates({detection({20, 6.5, 2}, 0.2)}), std::vector<int>{1});
  EXPECT_EQ(tracks.updateGates({detection({20, 7.5, 2}, 0.3)}), std::vector<int>{-1});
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
  map.gates = {ring("A", {10, 0, 2}, 2.0)};  // a 3 m jump is inside what the map allows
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

// A ring the map says moves (2 m/s, 1.5 m: a 3 s back-and-forth at its bounds), detected from
// t = 0 on, GetParam() s before its first reversal: 0.6 s (about the closed loop's look at G2
// before one) and 1 s (a straight look long enough for a fit at the bounds to place its kink at
// the window's first detection, which turningPointObserved's two-sided margin rules out). 30 Hz
// detections with 5 cm noise (seeded).
class MovingGateIdentification : public ::testing::TestWithParam<double> {
 protected:
  void SetUp() override {
    core::Gate g = ring("M", {10, 0, 2}, 2.0);
    g.motion_bound = core::MotionBound{2.0, 1.5};
    map_.gates = {g};
    map_.sequence = {0};
    // Moving -y; the turning point (-1.5 m) at t = GetParam() (phase 0: turning at 0.75 s).
    truth_ = std::make_shared<core::BackAndForthMotion>(
        Eigen::Vector3d(10, 1.5, 2), -Eigen::Vector3d::UnitY(), 1.5, 2.0, 0.75 - GetParam());
  }
  Eigen::Vector3d truth(double t) const { return truth_->position(t); }
  core::Track map_;
  std::shared_ptr<core::TimeFunction> truth_;
};

TEST_P(MovingGateIdentification, StatusFollowsTheFirstTurningPoint) {
  const double reversal = GetParam();
  GateTracks tracks(map_, GateTracksOptions{});
  GateMotionStatus status = tracks.gateMotionStatus(0);
  EXPECT_TRUE(status.moving);
  EXPECT_FALSE(status.identified);
  EXPECT_TRUE(std::isnan(status.first_detection));
  EXPECT_DOUBLE_EQ(status.travel_time, 1.5);  // 2 x 1.5 m / 2 m/s
  EXPECT_DOUBLE_EQ(status.max_speed, 2.0);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, kMeasurementStd);
  double identified_at = std::numeric_limits<double>::quiet_NaN();
  const int frames = static_cast<int>(std::lround((reversal + 1.4) / kFrameDt));
  for (int k = 0; k <= frames; ++k) {
    const double t = k * kFrameDt;
    tracks.updateGates({detection(truth(t) + core::drawVector3(noise, rng), t)});
    status = tracks.gateMotionStatus(0);
    if (t < reversal) {
      EXPECT_FALSE(status.identified) << "straight travel pins no phase, t=" << t;
    }
    if (status.identified && std::isnan(identified_at)) identified_at = t;
  }
  EXPECT_DOUBLE_EQ(status.first_detection, 0.0);
  // The reversal is seen (the constant-velocity track is lost and restarts with the history,
  // then a periodic fit holds the turning point) within 0.4 s. Restarted without the history
  // (as before), the prediction below is 1.6 m off for the 0.6 s look.
  ASSERT_FALSE(std::isnan(identified_at)) << "never identified";
  EXPECT_LT(identified_at, reversal + 0.4);
  // Identified, the prediction 0.5 s ahead follows the wave.
  const double t_end = frames * kFrameDt;
  EXPECT_LT((tracks.gatePrediction(0)->position(t_end + 0.5) - truth(t_end + 0.5)).norm(), 0.3);
}

INSTANTIATE_TEST_SUITE_P(LookBeforeTheReversal, MovingGateIdentification,
                         ::testing::Values(0.6, 1.0),
                         [](const auto& info) { return info.param < 0.8 ? "short" : "long"; });

// Observation runs: detections at 30 Hz from 0 to 0.53 s, none for 0.47 s (out of view), then
// again from 1.0 s. A gap of more than observation_gap (0.3 s) starts a new run; dropped single
// frames (67 ms) do not.
TEST(GateMotionStatus, AGateOutOfViewStartsANewObservationRun) {
  core::Track map = twoRings();
  GateTracks tracks(map, GateTracksOptions{});
  ASSERT_LT(2 * kFrameDt, GateTracksOptions{}.observation_gap);
  ASSERT_GT(0.5, GateTracksOptions{}.observation_gap);
  const Eigen::Vector3d p = map.gates[0].center;
  EXPECT_TRUE(std::isnan(tracks.gateMotionStatus(0).observed_since));
  EXPECT_TRUE(std::isnan(tracks.gateMotionStatus(0).last_detection));
  for (int k = 0; k <= 16; ++k) {
    if (k % 4 == 3) continue;  // a dropped frame
    tracks.updateGates({detection(p, k * kFrameDt)});
  }
  GateMotionStatus status = tracks.gateMotionStatus(0);
  EXPECT_DOUBLE_EQ(status.observed_since, 0.0);
  EXPECT_DOUBLE_EQ(status.last_detection, 16 * kFrameDt);
  for (int k = 30; k <= 36; ++k) tracks.updateGates({detection(p, k * kFrameDt)});
  status = tracks.gateMotionStatus(0);
  EXPECT_DOUBLE_EQ(status.first_detection, 0.0);
  EXPECT_DOUBLE_EQ(status.observed_since, 30 * kFrameDt);
  EXPECT_DOUBLE_EQ(status.last_detection, 36 * kFrameDt);
  // The other gate was never detected.
  EXPECT_TRUE(std::isnan(tracks.gateMotionStatus(1).observed_since));
}

// A learnt moving gate (2 m/s within 1.5 m) seen sliding straight for 1.2 s and then out of
// view: its constant-velocity track (selected after such a look; after shorter ones a harmonic
// fit is) runs on, 18.8 m from the detections' mean 8.8 s later; the prediction stays within
// 2 x 1.5 m + bound_margin of it. Switched off, it runs on, but no farther than the gate's
// association radius (2 x 3 m prior + 1.5 m excursion + 1 m margin) from its published centre;
// with that bound off too, it runs away.
TEST(GateTracks, LearntMovingGatePredictionStaysWithinItsPublishedExcursion) {
  constexpr double kLook = 1.2;  // s
  core::Track map = twoRings();
  map.gates[1].motion_bound = core::MotionBound{2.0, 1.5};
  for (const bool bound : {true, false}) {
    GateTracksOptions options;
    options.bound_moving_gate_predictions = bound;
    GateTracksOptions unbounded = options;
    unbounded.bound_to_prior_map = false;
    GateTracks tracks(map, options);
    GateTracks runaway(map, unbounded);
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    int n = 0;
    for (int k = 0; k * kFrameDt <= kLook; ++k, ++n) {
      const Eigen::Vector3d p = map.gates[1].center + Eigen::Vector3d(0, 2.0 * k * kFrameDt, 0);
      tracks.updateGates({detection(p, k * kFrameDt)});
      runaway.updateGates({detection(p, k * kFrameDt)});
      mean += p;
    }
    mean /= n;
    const double radius = 2.0 * 1.5 + options.bound_margin;
    const double distance = (tracks.gatePrediction(1)->position(10.0) - mean).norm();
    const double association_radius =
        options.association_prior_scale * 3.0 + 1.5 + options.association_margin;
    const double from_published =
        (tracks.gatePrediction(1)->position(10.0) - map.gates[1].center).norm();
    EXPECT_LE(from_published, association_radius + 1e-9);
    if (bound) {
      EXPECT_LE(distance, radius + 1e-9);
    } else {
      EXPECT_GT((runaway.gatePrediction(1)->position(10.0) - mean).norm(), 10.0);
    }
  }
}

// A learnt moving gate (published excursion 0.8 m) whose first detection was a false one 4 m
// away (the wide prior took it): the true detections restart the track, and the false one,
// farther from them than any two positions of the gate can be, is not replayed into the new
// motion fit (fault soak seed 35: it pulled G4's prediction 1.9 m off two seconds later).
TEST(GateTracks, ResetOfALearntMovingGateDropsHistoryBeyondItsExcursion) {
  constexpr double kAhead = 2.0;                // s after the last detection, out of view
  constexpr double kPredictionTolerance = 0.3;  // m: 5 cm noise, a fit over 1 s of a static gate
  constexpr double kExcursion = 0.8;            // m, published: no position is farther out
  core::Track map;
  map.gates = {ring("M", {10, 0, 2}, 2.0)};
  map.gates[0].motion_bound = core::MotionBound{0.5, kExcursion};
  map.sequence = {0};
  GateTracks tracks(map, GateTracksOptions{});
  tracks.updateGates({detection({10, -4, 3.5}, 0.0)});  // false, 4.3 m from the published centre
  const Eigen::Vector3d truth(10, 0.5, 2);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, kMeasurementStd);
  double t = 0.0;
  for (int k = 1; k <= 30; ++k) {
    t = 0.2 + k * kFrameDt;
    tracks.updateGates({detection(truth + core::drawVector3(noise, rng), t)});
  }
  EXPECT_EQ(tracks.resets(), 1);
  EXPECT_LT((tracks.gatePrediction(0)->position(t) - truth).norm(), kPredictionTolerance);
  // The gate stood still: 2 s on, the prediction may wander inside the published excursion of
  // it, not beyond (1.07 m with the false detection replayed).
  EXPECT_LT((tracks.gatePrediction(0)->position(t + kAhead) - truth).norm(), kExcursion);
}

TEST(GateMotionStatus, StaticGatesAndPriorMotionNeverWait) {
  core::Track map = twoRings();  // no motion bounds: static
  GateTracks static_tracks(map, GateTracksOptions{});
  EXPECT_FALSE(static_tracks.gateMotionStatus(0).moving);
  GateTracksOptions prior;
  prior.prior_motion = true;
  core::Track patterned = map;
  patterned.gates[0].motion_bound = core::MotionBound{2.0, 1.5};
  patterned.gates[0].motion = std::make_shared<core::BackAndForthMotion>(
      patterned.gates[0].center, Eigen::Vector3d::UnitY(), 1.5, 2.0, 0.0);
  GateTracks prior_tracks(patterned, prior);
  EXPECT_FALSE(prior_tracks.gateMotionStatus(0).moving);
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
    const Eigen::Vector3d p = truth.position(t) + core::drawVector3(noise, rng);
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

// Before any detection the std is the map's prior_uncertainty; 20 detections of 5 cm noise
// bring a static gate's std to about 5 cm / sqrt(20) = 1.1 cm (at most kConvergedTolerance).
TEST(GateTracks, PositionStdIsThePriorThenShrinksWithDetections) {
  GateTracks tracks(twoRings(), GateTracksOptions{});
  EXPECT_DOUBLE_EQ(tracks.gatePositionStd(0, 0.0), 0.5);
  EXPECT_DOUBLE_EQ(tracks.gatePositionStd(1, 0.0), 3.0);
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, kMeasurementStd);
  const Eigen::Vector3d a_true(10.2, 0.1, 2.0);
  for (int k = 0; k < 20; ++k)
    tracks.updateGates({detection(a_true + core::drawVector3(noise, rng), k * kFrameDt)});
  const double now = 20 * kFrameDt;
  const double std_now = tracks.gatePositionStd(0, now);
  EXPECT_GT(std_now, 0.0);
  EXPECT_LT(std_now, kConvergedTolerance);
  // Predicting further ahead never makes the gate better known; B is still the prior.
  EXPECT_GE(tracks.gatePositionStd(0, now + 2.0), std_now - 1e-12);
  EXPECT_DOUBLE_EQ(tracks.gatePositionStd(1, now), 3.0);
}

// A detection whose centre is more than ground_tolerance below the ground is no gate (a ring
// centre is never underground); one just above the tolerance still counts.
TEST(GateTracks, DetectionInsideTheGroundGoesToNone) {
  core::Track map;
  map.gates = {ring("A", {10, 0, 1.0}, 3.0)};  // wide prior: 7 m association radius
  map.sequence = {0};
  GateTracksOptions options;
  GateTracks tracks(map, options);
  const double below = options.ground_height - options.ground_tolerance;
  EXPECT_EQ(tracks.updateGates({detection({10, 0, below - 0.1}, 0.0)}), std::vector<int>{-1});
  EXPECT_TRUE(std::isnan(tracks.gateMotionStatus(0).first_detection));
  EXPECT_EQ(tracks.updateGates({detection({10, 0, below + 0.1}, kFrameDt)}), std::vector<int>{0});
  options.ground_height = -std::numeric_limits<double>::infinity();  // off
  GateTracks anywhere(map, options);
  EXPECT_EQ(anywhere.updateGates({detection({10, 0, -3.0}, 0.0)}), std::vector<int>{0});
}

TEST(GateTracks, InvalidInputIsRejected) {
  GateTracksOptions options;
  options.reset_std = 0.0;
  std::string why;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("reset_std"), std::string::npos);
  EXPECT_THROW(GateTracks(twoRings(), options), std::invalid_argument);
  options = GateTracksOptions{};
  options.association_margin = 0.0;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("association_margin"), std::string::npos);
  options = GateTracksOptions{};
  options.observation_gap = 0.0;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("observation_gap"), std::string::npos);
  options = GateTracksOptions{};
  options.ground_tolerance = -0.1;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("ground_tolerance"), std::string::npos);
  options = GateTracksOptions{};
  options.ground_height = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("ground_height"), std::string::npos);
  EXPECT_THROW(GateTracks(core::Track{}, GateTracksOptions{}), std::invalid_argument);
}

}  // namespace
}  // namespace racer::estimation
