#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "racer/harness/closed_loop.h"

namespace racer::harness {
namespace {

// Sampling every 0.01 s over 60 s meets the analytic extremes of these motions to within the
// sampling of the phase (speed and excursion are smooth, extreme at sampled instants or within
// 0.005 s of one: relative error < (2 pi 0.005 / P)^2 / 2 < 1e-4 for P >= 4 s).
constexpr double kBoundTolerance = 1e-3;

core::Track movingTrack() {
  core::Track track;
  auto gate = [](const std::string& id, const Eigen::Vector3d& center) {
    core::Gate g;
    g.id = id;
    g.center = center;
    g.motion = std::make_shared<core::StaticMotion>(center);
    g.prior_uncertainty = 1.0;
    return g;
  };
  core::Gate still = gate("S", {5, 0, 2});
  core::Gate slide = gate("B", {10, 0, 2});
  slide.motion = std::make_shared<core::BackAndForthMotion>(slide.center, Eigen::Vector3d::UnitY(),
                                                            1.5, 2.0, 0.3);
  core::Gate swing = gate("W", {15, 0, 2});
  swing.motion =
      std::make_shared<core::SinusoidMotion>(swing.center, Eigen::Vector3d::UnitZ(), 0.8, 4.0, 0.0);
  core::Gate turn = gate("C", {20, 0, 2});
  turn.motion =
      std::make_shared<core::CircleMotion>(turn.center, Eigen::Vector3d::UnitX(), 0.7, 5.0, 0.0);
  track.gates = {still, slide, swing, turn};
  track.sequence = {0, 1, 2, 3};
  core::Obstacle obstacle;
  obstacle.id = "O";
  obstacle.center = {12, 2, 2};
  obstacle.motion = std::make_shared<core::SinusoidMotion>(obstacle.center,
                                                           Eigen::Vector3d::UnitX(), 2.5, 5.0, 1.0);
  track.obstacles = {obstacle};
  return track;
}

bool isStatic(const core::TimeFunctionPtr& motion) {
  return dynamic_cast<const core::StaticMotion*>(motion.get()) != nullptr;
}

TEST(PriorMap, LearntMotionMapKeepsOnlyPublishedBounds) {
  const core::Track truth = movingTrack();
  const core::Track prior = priorMap(truth, 3, /*prior_motion=*/false);
  ASSERT_EQ(prior.gates.size(), truth.gates.size());
  for (const core::Gate& g : prior.gates) EXPECT_TRUE(isStatic(g.motion)) << g.id;
  EXPECT_FALSE(prior.gates[0].motion_bound.has_value());
  EXPECT_FALSE(prior.gates[0].isMoving());
  struct Expected {
    int gate;
    double excursion, speed;
  };
  const double kTwoPi = 2.0 * M_PI;
  for (const Expected& e : {Expected{1, 1.5, 2.0}, Expected{2, 0.8, kTwoPi * 0.8 / 4.0},
                            Expected{3, 0.7, kTwoPi * 0.7 / 5.0}}) {
    const core::Gate& g = prior.gates[e.gate];
    ASSERT_TRUE(g.motion_bound.has_value()) << g.id;
    EXPECT_TRUE(g.isMoving()) << g.id;
    EXPECT_NEAR(g.motion_bound->max_excursion, e.excursion, kBoundTolerance * e.excursion) << g.id;
    EXPECT_NEAR(g.motion_bound->max_speed, e.speed, kBoundTolerance * e.speed) << g.id;
  }
  ASSERT_TRUE(prior.obstacles[0].motion_bound.has_value());
  EXPECT_TRUE(isStatic(prior.obstacles[0].motion));
  EXPECT_NEAR(prior.obstacles[0].motion_bound->max_excursion, 2.5, kBoundTolerance * 2.5);
}

TEST(PriorMap, PriorMotionAblationKeepsThePatternShiftedByThePriorError) {
  const core::Track truth = movingTrack();
  const core::Track prior = priorMap(truth, 3, /*prior_motion=*/true);
  for (std::size_t i = 0; i < truth.gates.size(); ++i) {
    const Eigen::Vector3d offset = prior.gates[i].center - truth.gates[i].center;
    EXPECT_LE(offset.norm(), truth.gates[i].prior_uncertainty + 1e-12);
    for (double t : {0.0, 1.3, 2.7})
      EXPECT_LT(
          (prior.gates[i].motion->position(t) - truth.gates[i].motion->position(t) - offset).norm(),
          1e-12);
  }
  EXPECT_FALSE(isStatic(prior.obstacles[0].motion));
}

}  // namespace
}  // namespace racer::harness
