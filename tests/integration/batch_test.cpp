// harness::runBatch: the batch of `racer simulate --seeds` gives, seed by seed, what single runs
// give, whatever order its workers finish in, and reports each run once as it ends.
#include "racer/harness/batch.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

#include "racer/apps/simulate_setup.h"
#include "racer/io/loaders.h"

namespace racer::apps {
namespace {

const std::string kConfig = RACER_CONFIG_DIR;
constexpr std::uint32_t kFirstSeed = 3, kLastSeed = 5;

class Batch : public ::testing::Test {
 protected:
  Batch()
      : track_(loadTrack(kConfig + "/tracks/sample.yaml")),
        quadrotor_(loadQuadrotor(kConfig + "/quadrotors/racer.yaml")),
        camera_(loadCamera(kConfig + "/cameras/d435_640x480.yaml")),
        options_(closedLoopOptions(kConfig, "")) {
    options_.sim.log_rate = 0.0;
  }
  core::Track track_;
  core::QuadrotorParams quadrotor_;
  core::PinholeCamera camera_;
  harness::ClosedLoopOptions options_;
};

TEST_F(Batch, EqualsSingleRunsSeedBySeedAndReportsEachRunOnce) {
  harness::BatchOptions batch;
  batch.first_seed = kFirstSeed;
  batch.last_seed = kLastSeed;
  batch.threads = 2;
  std::set<std::uint32_t> seen;
  std::vector<int> done;
  const harness::BatchSummary b = harness::runBatch(
      track_, quadrotor_, camera_, options_, batch,
      [&](std::uint32_t seed, const harness::RunSummary&, const harness::BatchProgress& p) {
        EXPECT_TRUE(seen.insert(seed).second) << "seed " << seed << " reported twice";
        EXPECT_EQ(p.total, 3);
        EXPECT_GE(p.seconds_left, 0.0);
        done.push_back(p.done);
      });
  EXPECT_EQ(seen, (std::set<std::uint32_t>{3, 4, 5}));
  EXPECT_EQ(done, (std::vector<int>{1, 2, 3}));
  ASSERT_EQ(b.runs, 3);
  ASSERT_EQ(b.wall_s.size(), 3u);

  int completed = 0, collisions = 0;
  std::vector<double> laps;
  for (std::uint32_t seed = kFirstSeed; seed <= kLastSeed; ++seed) {
    harness::ClosedLoopOptions o = options_;
    o.sim.seed = seed;
    o.sim.threads = 1;
    const harness::RunSummary s = harness::ClosedLoop(track_, quadrotor_, camera_, o).run();
    completed += s.completed;
    collisions += static_cast<int>(s.collisions.size());
    if (s.completed) laps.push_back(s.lap_time);
  }
  EXPECT_EQ(b.completed, completed);
  EXPECT_EQ(b.collisions, collisions);
  // Laps in seed order and bit-equal: each run is deterministic per seed.
  EXPECT_EQ(b.lap_times, laps);
  int failures = 0;
  for (const auto& [cause, n] : b.failures_by_cause) failures += n;
  EXPECT_EQ(failures, b.runs - b.completed);
  EXPECT_FALSE(b.prediction_errors.empty());
  for (std::size_t k = 1; k < b.prediction_errors.size(); ++k) {
    const auto& a = b.prediction_errors[k - 1];
    const auto& c = b.prediction_errors[k];
    EXPECT_TRUE(a.id < c.id || (a.id == c.id && a.horizon < c.horizon)) << "not sorted at " << k;
  }
}

TEST(BatchOptions, RangesNameTheField) {
  std::string why;
  harness::BatchOptions o;
  o.first_seed = 5;
  o.last_seed = 4;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("last_seed"), std::string::npos) << why;
  o.last_seed = 5 + harness::BatchOptions::kMaxSeeds;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("seeds"), std::string::npos) << why;
  o.last_seed = 5;
  o.threads = 0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("threads"), std::string::npos) << why;
  o.threads = 2;
  EXPECT_TRUE(o.isValid(&why)) << why;
}

TEST(FailureCause, DropsTheRunsNumbers) {
  EXPECT_EQ(harness::failureCause("missed gate G2 (sequence 1) by 1.62 m"),
            "missed gate G2 (sequence 1)");
  EXPECT_EQ(harness::failureCause("collision with O1 at t=3.20 s"), "collision with O1");
  EXPECT_EQ(harness::failureCause("timeout after 60 s"), "timeout");
  EXPECT_EQ(harness::failureCause(""), "incomplete");
}

}  // namespace
}  // namespace racer::apps
