// Closed-loop integration tests (apps/pipeline.h): render -> detect -> track -> replan -> MPC ->
// simulator on simulated time. Every run is deterministic per seed (no measured latency), so a
// failure reproduces with `racer simulate ... --seed K`.
#include <gtest/gtest.h>

#include <string>

#include "racer/apps/loaders.h"
#include "racer/apps/pipeline.h"
#include "racer/apps/planner_config.h"
#include "racer/apps/yaml_field.h"

namespace racer::apps {
namespace {

const std::string kConfig = RACER_CONFIG_DIR;

// Tolerances of the claims.
constexpr double kMovingGateTolerance = 0.3;  // m, crossing of a 2 m/s back-and-forth gate

ClosedLoopOptions defaultOptions(std::uint32_t seed) {
  ClosedLoopOptions o;
  const PlannerConfig planner = loadPlannerConfig(kConfig + "/planner.yaml");
  o.replanner = planner.replanner;
  o.global = planner.global;
  o.seed = seed;
  o.threads = 2;
  o.log_rate = 0.0;
  return o;
}

core::Track trackFromYaml(const std::string& text) {
  return parseTrack(YamlField(YAML::Load(text), "inline_track.yaml", ""));
}

// Start, one static ring, a ring moving back and forth across the route at 2 m/s (+-1.5 m),
// the finish: about 28 m, prior map off by up to 2 m.
const char* kMovingGateTrack = R"(
name: moving_gate
start: {position: [0.0, 0.0, 1.5], velocity: [0.0, 0.0, 0.0]}
finish: {position: [27.0, 3.0, 1.5]}
gates:
  - {id: A, shape: ring, radius: 1.0, thickness: 0.1, center: [8.0, 0.0, 2.0], yaw_deg: 5,
     prior_uncertainty: 2.0}
  - {id: B, shape: ring, radius: 1.0, thickness: 0.1, center: [18.0, 2.0, 2.0], yaw_deg: 10,
     prior_uncertainty: 2.0,
     motion: {type: back_and_forth, axis: [0.0, 1.0, 0.0], amplitude: 1.5, speed: 2.0, phase: 0.0}}
sequence: [A, B]
obstacles: []
)";

void expectCleanLap(const ClosedLoopSummary& s) {
  EXPECT_TRUE(s.completed) << s.failure;
  EXPECT_EQ(s.gates_passed, s.gates_total);
  EXPECT_TRUE(s.collisions.empty());
  ASSERT_EQ(static_cast<int>(s.crossings.size()), s.gates_total);
  for (int k = 0; k < s.gates_total; ++k) {
    EXPECT_EQ(s.crossings[k].sequence_index, k);  // in order
    EXPECT_TRUE(s.crossings[k].inside) << "gate " << k;
  }
  EXPECT_GT(s.lap_time, 0.0);
}

TEST(ClosedLoop, DefaultTrackSeed1CompletesWithAllGatesAndNoCollision) {
  const core::Track track = loadTrack(kConfig + "/tracks/default.yaml");
  const ClosedLoop loop(track, loadQuadrotor(kConfig + "/quadrotors/racer.yaml"),
                        loadCamera(kConfig + "/cameras/d435_640x480.yaml"), defaultOptions(1));
  const ClosedLoopSummary s = loop.run();
  expectCleanLap(s);
  EXPECT_EQ(s.gates_total, 12);
  EXPECT_GT(s.frames, 0);
  EXPECT_GT(s.detect_ms.count, 0);
  EXPECT_GT(s.replans, 10);  // >= 10 Hz over the lap
}

TEST(ClosedLoop, MovingGateAt2MetresPerSecondIsCrossedWithin30cm) {
  const core::Track track = trackFromYaml(kMovingGateTrack);
  const ClosedLoop loop(track, loadQuadrotor(kConfig + "/quadrotors/racer.yaml"),
                        loadCamera(kConfig + "/cameras/d435_640x480.yaml"), defaultOptions(1));
  const ClosedLoopSummary s = loop.run();
  expectCleanLap(s);
  ASSERT_EQ(s.crossings.size(), 2u);
  EXPECT_LT(s.crossings[1].error, kMovingGateTolerance);
}

TEST(ClosedLoop, ThirtyPercentDroppedFramesStillCompletes) {
  const core::Track track = trackFromYaml(kMovingGateTrack);
  ClosedLoopOptions o = defaultOptions(3);
  o.drop_frames = 0.3;
  const ClosedLoop loop(track, loadQuadrotor(kConfig + "/quadrotors/racer.yaml"),
                        loadCamera(kConfig + "/cameras/d435_640x480.yaml"), o);
  const ClosedLoopSummary s = loop.run();
  expectCleanLap(s);
  // The fault really happened: about 30 % of the frames are gone.
  ASSERT_GT(s.frames, 30);
  EXPECT_NEAR(static_cast<double>(s.frames_dropped) / s.frames, 0.3, 0.1);
}

TEST(ClosedLoop, RunsAreDeterministicPerSeed) {
  const core::Track track = trackFromYaml(kMovingGateTrack);
  const auto quad = loadQuadrotor(kConfig + "/quadrotors/racer.yaml");
  const auto camera = loadCamera(kConfig + "/cameras/d435_640x480.yaml");
  const ClosedLoopSummary a = ClosedLoop(track, quad, camera, defaultOptions(4)).run();
  const ClosedLoopSummary b = ClosedLoop(track, quad, camera, defaultOptions(4)).run();
  EXPECT_EQ(a.completed, b.completed);
  EXPECT_EQ(a.lap_time, b.lap_time);
  ASSERT_EQ(a.crossings.size(), b.crossings.size());
  for (std::size_t k = 0; k < a.crossings.size(); ++k)
    EXPECT_EQ(a.crossings[k].error, b.crossings[k].error);
  EXPECT_EQ(a.replans, b.replans);
}

// DISABLED: fails today (see apps/RESULTS.md: the local replans dive into the ground after the
// split-S gate pair G4/G5 or loop at high speed). Kept so that the claim is checked once fixed:
// run with --gtest_also_run_disabled_tests.
TEST(ClosedLoop, DISABLED_SplitSWithKnownGatesCompletes) {
  const core::Track track = loadTrack(kConfig + "/tracks/split_s.yaml");
  ClosedLoopOptions o = defaultOptions(1);
  o.known_gates = true;
  o.speed_limit = 0.0;  // no perception range to respect
  const ClosedLoop loop(track, loadQuadrotor(kConfig + "/quadrotors/split_s_quadrotor.yaml"),
                        loadCamera(kConfig + "/cameras/d435_640x480.yaml"), o);
  const ClosedLoopSummary s = loop.run();
  expectCleanLap(s);
  EXPECT_EQ(s.frames, 0);  // perception off
}

TEST(ClosedLoop, InvalidOptionsAreRejected) {
  ClosedLoopOptions o;
  std::string why;
  o.drop_frames = 1.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("drop_frames"), std::string::npos);
  o = ClosedLoopOptions();
  o.mpc_rate = 5000.0;  // faster than the 1 kHz simulator
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_TRUE(ClosedLoopOptions().isValid(&why)) << why;
}

}  // namespace
}  // namespace racer::apps
