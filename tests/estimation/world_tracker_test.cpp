#include "racer/estimation/world_tracker.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <utility>
#include <vector>

#include "racer/core/random.h"

namespace racer::estimation {
namespace {

constexpr double kNoiseStd = 0.05;  // m, detection noise
constexpr double kRate = 30.0;      // Hz

core::Gate makeGate(const std::string& id, const Eigen::Vector3d& center,
                    core::TimeFunctionPtr motion, double prior_uncertainty) {
  core::Gate g;
  g.id = id;
  g.center = center;
  g.motion = motion ? motion : std::make_shared<core::StaticMotion>(center);
  g.prior_uncertainty = prior_uncertainty;
  return g;
}

PositionMeasurement detect(const Eigen::Vector3d& p, double t, std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, kNoiseStd);
  PositionMeasurement m;
  m.t = t;
  m.position_world = p + core::drawVector3(n, *rng);
  m.covariance_world = Eigen::Matrix3d::Identity() * kNoiseStd * kNoiseStd;
  return m;
}

// A map holding one static prior obstacle "o" at `center`.
core::Track oneObstacleMap(const Eigen::Vector3d& center) {
  core::Track map;
  core::Obstacle o;
  o.id = "o";
  o.center = center;
  o.motion = std::make_shared<core::StaticMotion>(center);
  map.obstacles.push_back(o);
  return map;
}

// One prior obstacle's tracker with published bounds and the constant-velocity models alone
// (the periodic models bound themselves by the range): the run-on past a turn is then the
// failure under test. The lost-lock restart and the prediction bound are off; tests turn on
// what they test.
WorldTrackerOptions constantVelocityObstacleOptions(double speed, double range) {
  WorldTrackerOptions options;
  options.obstacle_bounds = {MotionBounds{speed, range}};
  MotionTrackerOptions& motion = options.obstacle_motion;
  motion.enable_back_and_forth = motion.enable_sinusoid = motion.enable_circle = false;
  motion.enable_harmonic = false;
  options.obstacle_reset_margin = std::numeric_limits<double>::infinity();
  options.obstacle_bound_margin = std::numeric_limits<double>::infinity();
  return options;
}

TEST(ChiSquare, KnownQuantiles) {
  // Tabulated chi-square(3) quantiles (e.g. NIST/SEMATECH e-Handbook, table 1.3.6.7.4).
  EXPECT_NEAR(chiSquare3Quantile(0.95), 7.815, 1e-3);
  EXPECT_NEAR(chiSquare3Quantile(0.99), 11.345, 1e-3);
  EXPECT_NEAR(chiSquare3Quantile(0.999), 16.266, 1e-3);
}

TEST(Association, GreedyGlobalNearestNeighbour) {
  Eigen::MatrixXd cost(3, 2);
  // Detection 0 is closest to track 0 (1.0) but detection 1 is even closer to it (0.5), so
  // detection 0 falls back to track 1; detection 2 is outside the gate for both.
  cost << 1.0, 2.0,  //
      0.5, 9.0,      //
      20.0, 30.0;
  const std::vector<int> a = associateNearestNeighbour(cost, 14.0);
  EXPECT_EQ(a[0], 1);
  EXPECT_EQ(a[1], 0);
  EXPECT_EQ(a[2], -1);
}

// Two gates 3 m apart: each detection goes to its own gate, clutter 2 m away is rejected, and
// the trackers converge to the true centres despite a 0.3 m prior map error.
TEST(WorldTracker, PicksRightGateAndRejectsClutter) {
  constexpr double kConvergedError = 0.05;  // m after 3 s of detections
  const Eigen::Vector3d a_true(5.0, 0.0, 2.0), b_true(5.0, 3.0, 2.0);
  const Eigen::Vector3d prior_error(0.2, -0.2, 0.1);
  core::Track map;
  map.gates.push_back(makeGate("a", a_true + prior_error, nullptr, 0.3));
  map.gates.push_back(makeGate("b", b_true - prior_error, nullptr, 0.3));
  WorldTrackerOptions options;
  options.gate_motion.initial_motion_std = 0.2;  // static gates expected
  WorldTracker tracker(map, options);
  std::mt19937 rng(21);
  int clutter_rejected = 0, correct = 0, frames = 0;
  for (int i = 1; i <= 90; ++i) {
    const double t = i / kRate;
    std::vector<PositionMeasurement> frame;
    // Order varies so that association cannot rely on it.
    if (i % 2) {
      frame = {detect(b_true, t, &rng), detect(a_true, t, &rng)};
    } else {
      frame = {detect(a_true, t, &rng), detect(b_true, t, &rng)};
    }
    frame.push_back(detect(Eigen::Vector3d(5.0, 1.5, 4.0), t, &rng));  // clutter between/above
    const std::vector<int> assignment = tracker.updateGates(frame);
    const int expected0 = (i % 2) ? 1 : 0;
    correct += (assignment[0] == expected0) + (assignment[1] == 1 - expected0);
    clutter_rejected += (assignment[2] == -1);
    ++frames;
  }
  EXPECT_EQ(correct, 2 * frames);
  EXPECT_EQ(clutter_rejected, frames);
  EXPECT_LT((tracker.gatePrediction(0)->position(3.0) - a_true).norm(), kConvergedError);
  EXPECT_LT((tracker.gatePrediction(1)->position(3.0) - b_true).norm(), kConvergedError);
  // The predicted track carries the predictions (the planner's input).
  const core::Track predicted = tracker.predictedTrack();
  EXPECT_LT((predicted.gates[0].motion->position(3.0) - a_true).norm(), kConvergedError);
}

// A moving gate stays associated through its motion (the gate follows the prediction), while a
// static clutter point that the gate passes within 1 m of every period is not taken.
TEST(WorldTracker, TracksMovingGateThroughClutter) {
  constexpr double kPredictionError = 0.08;  // m, 0.5 s ahead after 10 s
  // A 99.7% chi-square gate drops 0.3% of true detections by design; allow a few times that.
  constexpr double kMaxMissRate = 0.015;
  const Eigen::Vector3d c(4.0, 0.0, 2.0);
  auto truth = std::make_shared<core::SinusoidMotion>(c, Eigen::Vector3d::UnitY(), 1.0, 3.0, 0.0);
  core::Track map;
  map.gates.push_back(makeGate("g", c, truth, 0.2));
  WorldTracker tracker(map, WorldTrackerOptions());
  std::mt19937 rng(4);
  int misses = 0, clutter_taken = 0, counted = 0;
  const int steps = static_cast<int>(12.0 * kRate);
  for (int i = 1; i <= steps; ++i) {
    const double t = i / kRate;
    std::vector<PositionMeasurement> frame = {detect(truth->position(t), t, &rng),
                                              detect(c + Eigen::Vector3d(0, 0, 1.0), t, &rng)};
    const auto a = tracker.updateGates(frame);
    if (t > 3.0) {
      misses += (a[0] != 0);
      clutter_taken += (a[1] != -1);
      ++counted;
    }
  }
  EXPECT_LE(misses, kMaxMissRate * counted);
  EXPECT_EQ(clutter_taken, 0);
  const double t_end = steps / kRate;
  EXPECT_LT(
      (tracker.gatePrediction(0)->position(t_end + 0.5) - truth->position(t_end + 0.5)).norm(),
      kPredictionError);
}

// The drone sees a gate only intermittently: after a 1.5 s occlusion the prediction must still
// be accurate enough that the first detection after the gap falls inside the association gate.
TEST(WorldTracker, ReassociatesAfterOcclusion) {
  constexpr double kGapPredictionError = 0.1;  // m, prediction over the 1.5 s gap
  const Eigen::Vector3d c(4.0, 0.0, 2.0);
  auto truth =
      std::make_shared<core::BackAndForthMotion>(c, Eigen::Vector3d(0, 1, 0), 1.0, 2.0, 0.0);
  core::Track map;
  map.gates.push_back(makeGate("g", c, truth, 0.2));
  WorldTracker tracker(map, WorldTrackerOptions());
  std::mt19937 rng(6);
  const double gap_start = 10.0, gap_end = 11.5;
  core::TimeFunctionPtr before_gap;
  int associated_after = 0, after = 0;
  for (int i = 1; i <= static_cast<int>(14.0 * kRate); ++i) {
    const double t = i / kRate;
    if (t > gap_start && t < gap_end) continue;
    if (!before_gap && t > gap_start) before_gap = tracker.gatePrediction(0);
    const auto a = tracker.updateGates({detect(truth->position(t), t, &rng)});
    if (t >= gap_end) {
      associated_after += (a[0] == 0);
      ++after;
    }
  }
  ASSERT_TRUE(before_gap);
  double worst = 0.0;
  for (double t = gap_start; t < gap_end; t += 0.05)
    worst = std::max(worst, (before_gap->position(t) - truth->position(t)).norm());
  EXPECT_LT(worst, kGapPredictionError);
  EXPECT_GE(associated_after, after - 1);  // at most the 0.3% gate miss
}

TEST(WorldTracker, ObstacleExtentIsSmoothed) {
  constexpr double kExtentError = 0.02;  // m, after 3 s of noisy extents (5 cm noise)
  constexpr double kCenterError = 0.1;   // m, 0.5 s ahead
  core::Track map;
  core::Obstacle o;
  o.id = "o";
  o.center = Eigen::Vector3d(3.0, 1.0, 1.5);
  o.semi_axes = Eigen::Vector3d(0.5, 0.5, 0.5);  // prior extent, wrong
  o.motion = std::make_shared<core::StaticMotion>(o.center);
  map.obstacles.push_back(o);
  const Eigen::Vector3d axes_true(0.6, 0.4, 0.8);
  auto truth = std::make_shared<core::LinearMotion>(o.center, Eigen::Vector3d(0.0, -0.5, 0.0), 0.0);
  WorldTrackerOptions options;
  options.obstacle_min_extent_share = 0.0;  // the map's extent is the wrong one here
  WorldTracker tracker(map, options);
  std::mt19937 rng(8);
  std::normal_distribution<double> n(0.0, 0.05);
  for (int i = 1; i <= 90; ++i) {
    const double t = i / kRate;
    ObstacleMeasurement m;
    m.center = detect(truth->position(t), t, &rng);
    m.semi_axes = axes_true + core::drawVector3(n, rng);
    ASSERT_EQ(tracker.updateObstacles({m})[0], 0) << t;
  }
  EXPECT_LT((tracker.obstacleSemiAxes(0) - axes_true).norm(), kExtentError);
  EXPECT_LT((tracker.obstaclePrediction(0)->position(3.5) - truth->position(3.5)).norm(),
            kCenterError);
  EXPECT_LT((tracker.predictedTrack().obstacles[0].semi_axes - axes_true).norm(), kExtentError);
}

// Views of a prior obstacle smaller than the map says (its top cut off as the drone closes in,
// not marked truncated): the smoothed extent stays at the published semi-axes, and follows a
// detected extent above them.
TEST(WorldTracker, PriorObstacleExtentStaysAtLeastThePublishedOne) {
  constexpr double kExtentError = 0.02;  // m, after 3 s of noisy extents (2 cm noise)
  const core::Track map = [] {
    core::Track m = oneObstacleMap(Eigen::Vector3d(15.0, 2.0, 2.0));
    m.obstacles[0].semi_axes = Eigen::Vector3d(0.4, 0.4, 0.8);
    return m;
  }();
  const Eigen::Vector3d seen(0.35, 0.45, 0.3);  // x, z below the map's, y above
  for (const double share : {1.0, 0.0}) {
    WorldTrackerOptions options;
    options.obstacle_min_extent_share = share;
    WorldTracker tracker(map, options);
    std::mt19937 rng(9);
    std::normal_distribution<double> n(0.0, 0.02);
    for (int i = 1; i <= 90; ++i) {
      ObstacleMeasurement m;
      m.center = detect(map.obstacles[0].center, i / kRate, &rng);
      m.semi_axes = seen + core::drawVector3(n, rng);
      ASSERT_EQ(tracker.updateObstacles({m})[0], 0);
    }
    const Eigen::Vector3d expected =
        share > 0.0 ? Eigen::Vector3d(seen.cwiseMax(map.obstacles[0].semi_axes)) : seen;
    EXPECT_LT((tracker.obstacleSemiAxes(0) - expected).norm(), kExtentError) << share;
  }
}

// A prior obstacle left unobserved for seconds has a wide covariance; it must still not take a
// detection farther than obstacle_max_offset from its prior centre (clutter 40 m away once
// captured a track and its motion model in the closed loop).
TEST(WorldTracker, PriorObstacleIgnoresDetectionsFarFromItsPriorCentre) {
  const core::Track map = oneObstacleMap(Eigen::Vector3d(2.0, 24.0, 2.0));
  const core::Obstacle& o = map.obstacles[0];
  WorldTrackerOptions options;
  WorldTracker tracker(map, options);
  std::mt19937 rng(3);
  ObstacleMeasurement far;
  far.center = detect(Eigen::Vector3d(40.0, 21.0, 2.0), 6.0, &rng);
  far.semi_axes = Eigen::Vector3d::Constant(0.5);
  EXPECT_EQ(tracker.updateObstacles({far})[0], -1);
  ObstacleMeasurement near = far;
  near.center =
      detect(o.center + Eigen::Vector3d(0.0, options.obstacle_max_offset - 0.5, 0.0), 6.1, &rng);
  EXPECT_EQ(tracker.updateObstacles({near})[0], 0);
}

// An obstacle missing from the prior map gets a spawned track that is confirmed and predicted;
// a one-off clutter detection spawns a tentative track that is never reported and is dropped.
TEST(WorldTracker, SpawnsConfirmsAndDropsObstacleTracks) {
  constexpr double kPredictionError = 0.1;  // m, 0.5 s ahead after 3 s
  core::Track map;                          // no obstacles in the prior
  WorldTrackerOptions options;
  options.spawn_obstacles = true;
  WorldTracker tracker(map, options);
  auto truth = std::make_shared<core::LinearMotion>(Eigen::Vector3d(3, 0, 1.5),
                                                    Eigen::Vector3d(0.0, 0.8, 0.0), 0.0);
  std::mt19937 rng(30);
  for (int i = 1; i <= 90; ++i) {
    const double t = i / kRate;
    std::vector<ObstacleMeasurement> frame(1);
    frame[0].center = detect(truth->position(t), t, &rng);
    frame[0].semi_axes = Eigen::Vector3d(0.4, 0.4, 0.6);
    if (i == 10) {  // clutter far away, once
      ObstacleMeasurement clutter;
      clutter.center = detect(Eigen::Vector3d(-5, 5, 1), t, &rng);
      frame.push_back(clutter);
    }
    const auto a = tracker.updateObstacles(frame);
    ASSERT_EQ(a[0], 0) << t;  // the first detection spawns track 0, the rest follow it
    if (i == 10) {
      EXPECT_EQ(a[1], 1);
      EXPECT_FALSE(tracker.obstacleConfirmed(1));
      EXPECT_EQ(tracker.predictedTrack().obstacles.size(), 1u);  // only the confirmed one
    }
  }
  EXPECT_EQ(tracker.numObstacles(), 1);  // the clutter track was dropped after drop_after
  EXPECT_EQ(tracker.obstacleId(0), "spawned_0");
  EXPECT_TRUE(tracker.obstacleConfirmed(0));
  const core::Track predicted = tracker.predictedTrack();
  ASSERT_EQ(predicted.obstacles.size(), 1u);
  EXPECT_LT((predicted.obstacles[0].motion->position(3.5) - truth->position(3.5)).norm(),
            kPredictionError);
  EXPECT_LT((predicted.obstacles[0].semi_axes - Eigen::Vector3d(0.4, 0.4, 0.6)).norm(), 1e-9);
}

// A prior obstacle seen moving for 1.5 s and then out of view for 4.5 s: its constant-velocity
// prediction runs on, 7 m past the 3 m range the map publishes. When the obstacle is seen
// again inside its range, the lost track restarts from the prior and takes the detection;
// with the restart off, the detection is too far from the prediction to be associated.
TEST(WorldTracker, PriorObstaclePredictedOutOfItsRangeRestarts) {
  constexpr double kSpeed = 1.5, kRange = 3.0;  // m/s, m: published bounds
  constexpr double kSeen = 1.5, kBack = 6.0;    // s: seen until, seen again at
  constexpr double kReacquired = 0.2;   // m: prediction error 0.5 s past 0.5 s of new detections
  constexpr double kResetMargin = 1.0;  // m
  const core::Track map = oneObstacleMap(Eigen::Vector3d(15.0, 2.0, 2.0));
  const core::Obstacle& o = map.obstacles[0];
  const auto away =
      std::make_shared<core::LinearMotion>(o.center, kSpeed * Eigen::Vector3d::UnitY(), 0.0);
  const auto back = std::make_shared<core::StaticMotion>(o.center - 1.0 * Eigen::Vector3d::UnitY());
  for (const bool restart : {false, true}) {
    WorldTrackerOptions options = constantVelocityObstacleOptions(kSpeed, kRange);
    if (restart) options.obstacle_reset_margin = kResetMargin;
    options.obstacle_relock_frames = restart ? 3 : 0;
    WorldTracker tracker(map, options);
    std::mt19937 rng(12);
    auto seen = [&](const core::TimeFunction& truth, double t) {
      ObstacleMeasurement m;
      m.center = detect(truth.position(t), t, &rng);
      m.semi_axes = Eigen::Vector3d::Constant(0.4);
      return tracker.updateObstacles({m})[0];
    };
    for (int i = 1; i <= static_cast<int>(kSeen * kRate); ++i) ASSERT_EQ(seen(*away, i / kRate), 0);
    const double off = (tracker.obstaclePrediction(0)->position(kBack) - o.center).norm();
    ASSERT_GT(off, kRange + kResetMargin + 3.0) << "no run-on";
    EXPECT_EQ(seen(*back, kBack), restart ? 0 : -1);
    EXPECT_EQ(tracker.obstacleResets(), restart ? 1 : 0);
    if (!restart) continue;
    for (int i = 1; i <= 15; ++i) ASSERT_EQ(seen(*back, kBack + i / kRate), 0);
    EXPECT_LT((tracker.obstaclePrediction(0)->position(kBack + 1.0) - back->position(0.0)).norm(),
              kReacquired);
  }
}

// A prior obstacle going back and forth along y within its published 3 m: seen moving out for
// 1.2 s, out of view while it turns at its end, seen again coming back. The constant-velocity
// prediction runs on past the turn and the detections fall outside its association gate. The
// out-of-range restart is off here (in flight the prediction stayed inside range + margin:
// default track seed 1062). With the relock, the third such detection in a row restarts the
// track there and it follows the obstacle again; truncated detections never relock it, and
// truncated ones between whole ones neither count nor break the run (fault soak seed 26).
TEST(WorldTracker, PriorObstacleMissedPastATurnRelocksOnItsDetections) {
  constexpr double kSpeed = 1.5, kRange = 3.0;    // m/s, m: published bounds
  constexpr double kLastSeen = 1.7, kBack = 2.3;  // s: out of view between, turn at 2 s
  constexpr double kEnd = 3.0;                    // s: last detection
  constexpr double kFollowed = 0.3;               // m: 0.25 s prediction error at the end
  constexpr int kRelockFrames = 3;
  const core::Track map = oneObstacleMap(Eigen::Vector3d(15.0, 2.0, 2.0));
  const core::BackAndForthMotion truth(map.obstacles[0].center, Eigen::Vector3d::UnitY(), kRange,
                                       kSpeed, 0.0);
  enum class Cut { kNone, kAll, kEveryOther };
  // Relock off; on; on but every detection after the turn truncated (its centre is not one
  // to restart at); on with every other detection after the turn truncated.
  for (const auto& [relock, cut] :
       {std::pair{0, Cut::kNone}, std::pair{kRelockFrames, Cut::kNone},
        std::pair{kRelockFrames, Cut::kAll}, std::pair{kRelockFrames, Cut::kEveryOther}}) {
    WorldTrackerOptions options = constantVelocityObstacleOptions(kSpeed, kRange);
    options.obstacle_relock_frames = relock;
    WorldTracker tracker(map, options);
    std::mt19937 rng(21);
    auto seen = [&](double t, bool cut) {
      ObstacleMeasurement m;
      m.center = detect(truth.position(t), t, &rng);
      m.semi_axes = Eigen::Vector3d::Constant(0.4);
      m.truncated = cut;
      return tracker.updateObstacles({m})[0];
    };
    for (int i = 1; i <= static_cast<int>(kLastSeen * kRate); ++i)
      ASSERT_EQ(seen(i / kRate, false), 0);
    std::vector<int> back;
    for (int i = 0; i <= static_cast<int>((kEnd - kBack) * kRate); ++i)
      back.push_back(
          seen(kBack + i / kRate, cut == Cut::kAll || (cut == Cut::kEveryOther && i % 2)));
    const double off =
        (tracker.obstaclePrediction(0)->position(kEnd + 0.25) - truth.position(kEnd + 0.25)).norm();
    if (cut == Cut::kEveryOther) {
      // Whole views at frames 0, 2, 4: the third of them relocks; cut views are not taken
      // before it.
      const int relock_frame = 2 * (kRelockFrames - 1);
      for (int i = 0; i < relock_frame; ++i) EXPECT_EQ(back[i], -1) << i;
      EXPECT_EQ(back[relock_frame], 0);
      EXPECT_EQ(tracker.obstacleResets(), 1);
      EXPECT_LT(off, kFollowed);
      continue;
    }
    if (relock == 0 || cut == Cut::kAll) {
      // The failure the relock is for: no detection after the turn is taken.
      EXPECT_EQ(std::count(back.begin(), back.end(), -1), static_cast<long>(back.size()));
      EXPECT_GT(off, 1.0);
      EXPECT_EQ(tracker.obstacleResets(), 0);
      continue;
    }
    for (int i = 0; i < kRelockFrames - 1; ++i) EXPECT_EQ(back[i], -1) << i;
    for (std::size_t i = kRelockFrames - 1; i < back.size(); ++i) EXPECT_EQ(back[i], 0) << i;
    EXPECT_EQ(tracker.obstacleResets(), 1);
    EXPECT_LT(off, kFollowed);
  }
}

// A prior obstacle with a published 3 m range seen moving out at 1.5 m/s for 1 s, then out of
// view for 4 s: the constant-velocity prediction would run on to 7.5 m from the centre. The
// prediction stays within range + obstacle_bound_margin; with the bound off it runs on.
TEST(WorldTracker, PriorObstaclePredictionStaysInsideItsPublishedRange) {
  constexpr double kSpeed = 1.5, kRange = 3.0;  // m/s, m: published bounds
  constexpr double kSeen = 1.0, kLater = 5.0;   // s
  constexpr double kMargin = 0.5;               // m
  constexpr double kBoundTol = 1e-9;            // m: projection onto the sphere
  const core::Track map = oneObstacleMap(Eigen::Vector3d(15.0, 2.0, 2.0));
  const core::Obstacle& o = map.obstacles[0];
  const core::LinearMotion away(o.center, kSpeed * Eigen::Vector3d::UnitY(), 0.0);
  for (const double margin : {kMargin, std::numeric_limits<double>::infinity()}) {
    WorldTrackerOptions options = constantVelocityObstacleOptions(kSpeed, kRange);
    options.obstacle_bound_margin = margin;
    WorldTracker tracker(map, options);
    std::mt19937 rng(5);
    for (int i = 1; i <= static_cast<int>(kSeen * kRate); ++i) {
      ObstacleMeasurement m;
      m.center = detect(away.position(i / kRate), i / kRate, &rng);
      ASSERT_EQ(tracker.updateObstacles({m})[0], 0);
    }
    // While seen, inside its range: the bound changes nothing.
    const double now =
        (tracker.obstaclePrediction(0)->position(kSeen) - away.position(kSeen)).norm();
    EXPECT_LT(now, 0.1);
    const double later = (tracker.obstaclePrediction(0)->position(kLater) - o.center).norm();
    if (std::isfinite(margin))
      EXPECT_LE(later, kRange + kMargin + kBoundTol);
    else
      EXPECT_GT(later, kRange + kMargin + 2.0) << "no run-on without the bound";
  }
}

// Default track seed 1089 in miniature: a prior obstacle going back and forth along y within
// its published 3 m at 1.5 m/s (an 8 s period) is seen moving out for 0.9 s and then turns out
// of view. Its published centre is its motion centre, so the back-and-forth fit at the bounds
// is pinned by that one look and predicts the turn; requiring a turning point in the data (as
// for gates, whose prior centres are metres off) leaves the selection to the one-step scores,
// whose constant-velocity and harmonic filters run on past the turn.
TEST(WorldTracker, PriorObstacleFitAtItsBoundsPredictsTheTurnFromOneLook) {
  constexpr double kSpeed = 1.5, kRange = 3.0;  // m/s, m: published bounds (and the truth)
  constexpr double kLook[2] = {0.8, 1.7};       // s: in view (turn at 2 s)
  constexpr double kAfterTurn = 2.8;            // s: 1.1 s after the last detection
  constexpr double kPinned = 0.25;              // m: 2 x the fit's error here (0.13, seed 31)
  constexpr double kRunOn = 0.85;               // m: half the error without it (1.7)
  const core::Track map = oneObstacleMap(Eigen::Vector3d(15.0, 2.0, 2.0));
  const core::BackAndForthMotion truth(map.obstacles[0].center, Eigen::Vector3d::UnitY(), kRange,
                                       kSpeed, 0.0);
  for (const bool require_turning_point : {false, true}) {
    WorldTrackerOptions options;
    options.obstacle_bounds = {MotionBounds{kSpeed, kRange}};
    options.obstacle_fits_need_turning_point = require_turning_point;
    WorldTracker tracker(map, options);
    std::mt19937 rng(31);
    for (int i = static_cast<int>(std::ceil(kLook[0] * kRate)); i <= kLook[1] * kRate; ++i) {
      ObstacleMeasurement m;
      m.center = detect(truth.position(i / kRate), i / kRate, &rng);
      m.semi_axes = Eigen::Vector3d::Constant(0.4);
      ASSERT_EQ(tracker.updateObstacles({m})[0], 0);
    }
    const double error =
        (tracker.obstaclePrediction(0)->position(kAfterTurn) - truth.position(kAfterTurn)).norm();
    if (require_turning_point) {
      EXPECT_GT(error, kRunOn);
    } else {
      EXPECT_EQ(tracker.obstacleTracker(0).selectedModel(), MotionModel::kBackAndForth);
      EXPECT_LT(error, kPinned);
    }
  }
}

TEST(WorldTrackerOptions, RejectsInvalid) {
  WorldTrackerOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.gate_probability = 1.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("gate_probability"), std::string::npos);
  o = WorldTrackerOptions();
  o.obstacle_motion.min_period = -1.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("obstacle_motion.min_period"), std::string::npos);
  o = WorldTrackerOptions();
  o.obstacle_reset_margin = std::nan("");
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("obstacle_reset_margin"), std::string::npos);
  o = WorldTrackerOptions();
  o.obstacle_bound_margin = -0.1;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("obstacle_bound_margin"), std::string::npos);
  o = WorldTrackerOptions();
  o.obstacle_min_extent_share = 1.5;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("obstacle_min_extent_share"), std::string::npos);
  o = WorldTrackerOptions();
  o.obstacle_relock_frames = -1;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("obstacle_relock_frames"), std::string::npos);
  EXPECT_THROW(WorldTracker(core::Track(), o), std::invalid_argument);
}

}  // namespace
}  // namespace racer::estimation
