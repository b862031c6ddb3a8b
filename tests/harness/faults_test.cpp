// Fault injection of the soak: the per-seed profile, the failing executor, false detections.
#include "racer/harness/faults.h"

#include <gtest/gtest.h>

#include <cmath>
#include <deque>

namespace racer::harness {
namespace {

constexpr int kSeeds = 2000;

TEST(FaultMix, DeterministicPerSeedAndWithinItsBounds) {
  const FaultMixBounds bounds;
  int jumps = 0;
  for (std::uint32_t seed = 1; seed <= kSeeds; ++seed) {
    const FaultProfile f = drawFaultMix(seed);
    const FaultProfile again = drawFaultMix(seed);
    ASSERT_EQ(f.drop_frames, again.drop_frames);
    ASSERT_EQ(f.jump_offset, again.jump_offset);
    ASSERT_EQ(f.stream_seed, again.stream_seed);
    ASSERT_GE(f.drop_frames, 0.0);
    ASSERT_LE(f.drop_frames, bounds.max_drop_frames);
    ASSERT_LE(f.extra_detection_latency, bounds.max_extra_latency);
    ASSERT_LE(f.false_gate_rate, bounds.max_false_gate_rate);
    ASSERT_LE(f.planner_failure_rate, bounds.max_planner_failure_rate);
    if (f.jump_time >= 0.0) {
      ++jumps;
      ASSERT_GE(f.jump_time, bounds.min_jump_time);
      ASSERT_LE(f.jump_time, bounds.max_jump_time);
      ASSERT_GE(f.jump_offset.norm(), bounds.min_jump - 1e-12);
      ASSERT_LE(f.jump_offset.norm(), bounds.max_jump + 1e-12);
    } else {
      ASSERT_EQ(f.jump_offset.norm(), 0.0);
    }
  }
  // Binomial(2000, 0.25): std 19.4 runs; 5 std either side.
  EXPECT_NEAR(jumps, bounds.odometry_jump_probability * kSeeds, 5 * 19.4);
  EXPECT_NE(drawFaultMix(1).drop_frames, drawFaultMix(2).drop_frames);
}

TEST(FaultMix, InvalidBoundsNameTheField) {
  FaultMixBounds b;
  b.min_jump = 3.0;  // above max_jump
  std::string why;
  EXPECT_FALSE(b.isValid(&why));
  EXPECT_NE(why.find("min_jump"), std::string::npos) << why;
  EXPECT_THROW(drawFaultMix(1, b), std::invalid_argument);
}

// An executor that solves every candidate at once with an accepted outcome.
class AcceptingExecutor final : public runtime::PlanExecutor {
 public:
  void setReference(const core::PiecewisePolynomial&, const std::vector<double>&) override {}
  bool idle() const override { return queue_.empty(); }
  void submit(runtime::PlanCandidate candidate, double now) override {
    candidate.outcome.accepted = true;
    queue_.push_back({std::move(candidate), 0.0, now});
  }
  std::optional<runtime::SolvedCandidate> poll(double) override {
    if (queue_.empty()) return std::nullopt;
    runtime::SolvedCandidate s = std::move(queue_.front());
    queue_.pop_front();
    return s;
  }

 private:
  std::deque<runtime::SolvedCandidate> queue_;
};

double failedShare(double rate, int polls) {
  const runtime::ExecutorFactory inner = [](const core::QuadrotorParams&,
                                            const planning::ReplannerOptions&) {
    return std::unique_ptr<runtime::PlanExecutor>(new AcceptingExecutor);
  };
  auto executor = withPlannerFailures(inner, rate, 42)(core::QuadrotorParams{}, {});
  int failed = 0;
  for (int k = 0; k < polls; ++k) {
    executor->submit(runtime::PlanCandidate{}, 0.0);
    const std::optional<runtime::SolvedCandidate> s = executor->poll(0.0);
    EXPECT_TRUE(s.has_value());
    if (!s->candidate.outcome.accepted) {
      ++failed;
      EXPECT_EQ(s->candidate.outcome.reason, "injected planner failure");
    }
  }
  return double(failed) / polls;
}

TEST(PlannerFailures, FailTheConfiguredShareOfReplans) {
  constexpr int kPolls = 4000;
  EXPECT_EQ(failedShare(0.0, 100), 0.0);
  EXPECT_EQ(failedShare(1.0, 100), 1.0);
  // Binomial(4000, 0.3): std of the share 0.0072; 5 std.
  EXPECT_NEAR(failedShare(0.3, kPolls), 0.3, 5 * 0.0072);
  EXPECT_THROW(withPlannerFailures({}, 1.5, 1), std::invalid_argument);
}

TEST(FalseGateDetection, LiesInTheFieldOfViewThreeToEightMetresAhead) {
  core::PinholeCamera camera;
  std::mt19937_64 rng(7);
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  world_T_body.translation() = Eigen::Vector3d(1, 2, 3);
  for (int k = 0; k < 500; ++k) {
    const estimation::GateMeasurement m =
        falseGateDetection(rng, 0.5, world_T_body, camera, estimation::DetectionNoise{});
    // Identity body_T_camera: camera frame = body frame shifted by the translation.
    const Eigen::Vector3d p_camera = m.position.position_world - world_T_body.translation();
    ASSERT_GE(p_camera.z(), 3.0);
    ASSERT_LE(p_camera.z(), 8.0);
    const double u = camera.fx * p_camera.x() / p_camera.z() + camera.cx;
    const double v = camera.fy * p_camera.y() / p_camera.z() + camera.cy;
    ASSERT_GE(u, 0.0);
    ASSERT_LE(u, camera.width);
    ASSERT_GE(v, 0.0);
    ASSERT_LE(v, camera.height);
    ASSERT_EQ(m.position.t, 0.5);
    ASSERT_TRUE(m.position.covariance_world.allFinite());
  }
}

}  // namespace
}  // namespace racer::harness
