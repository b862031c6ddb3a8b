// The paper's planner experiments as library calls: their claims, checked on every build.
#include "racer/harness/planner_experiments.h"

#include <gtest/gtest.h>

#include <string>

#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"

namespace racer::harness {
namespace {

const std::string kConfig = RACER_CONFIG_DIR;

// What `racer experiment` uses.
core::QuadrotorParams quadrotor() {
  return io::loadQuadrotor(kConfig + "/quadrotors/split_s_quadrotor.yaml");
}

TEST(Topologies, ChoosesAUsableCandidateThatGoesAroundTheObstacle) {
  const planning::ReplanOutcome outcome = topologies(quadrotor());
  ASSERT_TRUE(outcome.accepted) << outcome.reason;
  ASSERT_GE(outcome.candidates.size(), 2u);
  bool found = false;
  for (const planning::TopologyCandidate& c : outcome.candidates)
    if (c.name == outcome.reason) found = c.usable;
  EXPECT_TRUE(found) << "chosen " << outcome.reason << " is not a usable candidate";
  // The gates are 10 m apart on a line through the obstacle's centre, 15 m from the start:
  // any path around it is longer than the straight line.
  EXPECT_GT(chosenLength(outcome), 15.0);
}

TEST(NarrowGap, EveryAcceptedReplanWithTheConstraintFitsTheSlot) {
  const io::PlannerConfig config = io::loadPlannerConfig(kConfig + "/planner.yaml");
  const ReplanExperiment e = narrowGap(quadrotor(), config.global, config.replanner);
  ASSERT_TRUE(e.ok) << e.message;
  EXPECT_NEAR(e.slot, 0.45 * e.span, 1e-12);
  EXPECT_LE(e.global_extent_in_slot, e.slot);
  ASSERT_EQ(e.series.size(), 2u);
  const ReplanSeries& with_gap = e.series.front();
  EXPECT_EQ(with_gap.variant, "se3_gap");
  EXPECT_GT(with_gap.accepted, 0);
  EXPECT_EQ(with_gap.fit_slot, with_gap.accepted);
  for (const ReplanSample& s : with_gap.samples) {
    if (s.accepted) {
      EXPECT_LE(s.extent_in_slot, e.slot) << "t " << s.t;
    }
  }
}

}  // namespace
}  // namespace racer::harness
