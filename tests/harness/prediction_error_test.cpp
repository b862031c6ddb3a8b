#include "racer/harness/prediction_error.h"

#include <gtest/gtest.h>

#include <memory>

namespace racer::harness {
namespace {

constexpr double kTolerance = 1e-12;

TEST(PredictionScorer, ScoresEachKeptPredictionAtItsHorizon) {
  // The object moves along x at 1 m/s; the prediction says it stands still where it was.
  PredictionScorer scorer({"A"}, {0.25, 1.0}, /*sample_period=*/0.1);
  auto truth = [](double t) { return Eigen::Vector3d(t, 0.0, 0.0); };
  for (int k = 0; k <= 300; ++k) {
    const double t = k * 0.01;
    scorer.score(t, [&](int) { return truth(t); });
    if (k % 5 == 0)  // every 0.05 s: only every other one is kept (sample_period 0.1 s)
      scorer.record(t, 0, std::make_shared<core::StaticMotion>(truth(t)));
  }
  const std::vector<PredictionErrors> results = scorer.results();
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[0].horizon, 0.25);
  ASSERT_FALSE(results[0].errors.empty());
  for (double e : results[0].errors) EXPECT_NEAR(e, 0.25, kTolerance);
  for (double e : results[1].errors) EXPECT_NEAR(e, 1.0, kTolerance);
  // Kept at 0, 0.1, ..., 3.0 s (31); due by 3.0 s: those made by 2.75 s and by 2.0 s.
  EXPECT_EQ(results[0].errors.size(), 28u);
  EXPECT_EQ(results[1].errors.size(), 21u);
}

TEST(PredictionScorer, PerfectPredictionScoresZero) {
  PredictionScorer scorer({"A", "B"}, {0.5});
  const auto motion = std::make_shared<core::SinusoidMotion>(
      Eigen::Vector3d(1, 2, 3), Eigen::Vector3d::UnitZ(), 0.8, 4.0, 0.0);
  for (int k = 0; k <= 200; ++k) {
    const double t = k * 0.01;
    scorer.score(t, [&](int) { return motion->position(t); });
    scorer.record(t, 1, motion);
  }
  const std::vector<PredictionErrors> results = scorer.results();
  EXPECT_TRUE(results[0].errors.empty());  // A: never recorded
  ASSERT_FALSE(results[1].errors.empty());
  for (double e : results[1].errors) EXPECT_NEAR(e, 0.0, 1e-9);
}

TEST(PredictionScorer, RejectsBadHorizons) {
  EXPECT_THROW(PredictionScorer({"A"}, {0.0}), std::invalid_argument);
  EXPECT_THROW(PredictionScorer({"A"}, {0.5}, -1.0), std::invalid_argument);
}

}  // namespace
}  // namespace racer::harness
