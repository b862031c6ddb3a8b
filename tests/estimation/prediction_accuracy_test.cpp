// Prediction error of the gate tracker 0.2 / 0.5 / 1.0 s ahead for the motion classes of core,
// 30 Hz detections with 5 cm (1 sigma, per axis) Gaussian noise, fixed seeds.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>

#include "racer/core/random.h"
#include "racer/estimation/motion_tracker.h"

namespace racer::estimation {
namespace {

constexpr double kRate = 30.0;                    // Hz, detection rate
constexpr double kNoiseStd = 0.05;                // m, per-axis detection noise
constexpr double kWarmup = 8.0;                   // s of detections before errors are counted
constexpr double kDuration = 28.0;                // s, total run
constexpr double kHorizons[3] = {0.2, 0.5, 1.0};  // s ahead
constexpr double kPriorStd = 0.3;  // m, prior map error std (prior offset drawn with it)

struct Errors {
  double rms[3] = {0, 0, 0};
  MotionModel final_model = MotionModel::kConstantVelocity;
};

Errors runPrediction(const core::TimeFunction& truth, const MotionTrackerOptions& options,
                     unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, kNoiseStd);
  std::normal_distribution<double> prior_noise(0.0, kPriorStd);
  const Eigen::Vector3d prior = truth.position(0.0) + core::drawVector3(prior_noise, rng);
  MotionTracker tracker(prior, kPriorStd, 0.0, options);
  double sum_sq[3] = {0, 0, 0};
  int count = 0;
  const int steps = static_cast<int>(kDuration * kRate);
  for (int i = 1; i <= steps; ++i) {
    PositionMeasurement m;
    m.t = i / kRate;
    m.position_world = truth.position(m.t) + core::drawVector3(noise, rng);
    m.covariance_world = Eigen::Matrix3d::Identity() * kNoiseStd * kNoiseStd;
    EXPECT_TRUE(tracker.update(m));
    if (m.t < kWarmup || m.t + kHorizons[2] > kDuration) continue;
    const core::TimeFunctionPtr prediction = tracker.prediction();
    for (int h = 0; h < 3; ++h)
      sum_sq[h] += (prediction->position(m.t + kHorizons[h]) - truth.position(m.t + kHorizons[h]))
                       .squaredNorm();
    ++count;
  }
  Errors e;
  for (int h = 0; h < 3; ++h) e.rms[h] = std::sqrt(sum_sq[h] / count);
  e.final_model = tracker.selectedModel();
  return e;
}

struct Case {
  const char* name;
  std::function<core::TimeFunctionPtr()> make;
  double max_rms[3];  // m at 0.2 / 0.5 / 1.0 s
};

const Eigen::Vector3d kCenter(6.0, -1.0, 2.0);

// Tolerances: the reference harmonic filter (the bank before the explicit models) reached 0.06 m
// (sinusoid) and 0.07 m (back-and-forth) RMS 1.0 s ahead; these bounds must beat it. Static /
// linear bounds are a few noise-averaged centimetres (the CV estimate of a static point averages
// ~100 detections).
const Case kCases[] = {
    {"static", [] { return std::make_shared<core::StaticMotion>(kCenter); }, {0.03, 0.03, 0.03}},
    {"linear",
     [] {
       return std::make_shared<core::LinearMotion>(kCenter, Eigen::Vector3d(0.8, -0.5, 0.2), 0.0);
     },
     {0.04, 0.05, 0.07}},
    {"back_and_forth",
     [] {
       return std::make_shared<core::BackAndForthMotion>(kCenter, Eigen::Vector3d::UnitY(), 1.0,
                                                         2.0, 0.3);
     },
     {0.06, 0.06, 0.065}},
    {"sinusoid",
     [] {
       return std::make_shared<core::SinusoidMotion>(kCenter, Eigen::Vector3d(0.0, 1.0, 0.3), 1.0,
                                                     3.0, 0.4);
     },
     {0.04, 0.045, 0.05}},
};

TEST(PredictionAccuracy, BeatsReferenceAtAllHorizons) {
  const MotionTrackerOptions options;
  MotionTrackerOptions cv_only;
  cv_only.enable_harmonic = cv_only.enable_static = cv_only.enable_back_and_forth =
      cv_only.enable_sinusoid = cv_only.enable_circle = false;
  std::printf("| motion | model | RMS 0.2 s | RMS 0.5 s | RMS 1.0 s | CV-only 1.0 s |\n");
  std::printf("|---|---|---|---|---|---|\n");
  unsigned seed = 11;
  for (const Case& c : kCases) {
    const auto truth = c.make();
    const Errors e = runPrediction(*truth, options, seed);
    const Errors cv = runPrediction(*truth, cv_only, seed);
    ++seed;
    std::printf("| %s | %s | %.3f m | %.3f m | %.3f m | %.3f m |\n", c.name,
                toString(e.final_model), e.rms[0], e.rms[1], e.rms[2], cv.rms[2]);
    for (int h = 0; h < 3; ++h)
      EXPECT_LT(e.rms[h], c.max_rms[h]) << c.name << " at " << kHorizons[h] << " s";
  }
}

// Robustness: the periodic cases over several seeds; the worst run must still beat the reference.
TEST(PredictionAccuracy, PeriodicMotionAcrossSeeds) {
  constexpr int kSeeds = 6;
  constexpr double kWorstRms = 0.05;  // m, 1.0 s ahead; reference 0.06 (sinusoid), 0.07 (b&f)
  const MotionTrackerOptions options;
  for (int c = 2; c < 4; ++c) {
    const auto truth = kCases[c].make();
    double worst = 0.0;
    for (int s = 0; s < kSeeds; ++s)
      worst = std::max(worst, runPrediction(*truth, options, 100 + s).rms[2]);
    std::printf("%s: worst RMS 1.0 s ahead over %d seeds: %.3f m\n", kCases[c].name, kSeeds, worst);
    EXPECT_LT(worst, kWorstRms) << kCases[c].name;
  }
}

// The sinusoid model must actually be selected for a sinusoid and the CV model must lose to it
// there (otherwise the bank is doing nothing); with the harmonic EKFs on as well, a periodic
// model still wins.
TEST(PredictionAccuracy, SelectsPeriodicModelForOscillation) {
  MotionTrackerOptions options;
  options.enable_harmonic = false;
  const core::SinusoidMotion truth(kCenter, Eigen::Vector3d::UnitX(), 0.8, 2.5, 0.0);
  const Errors e = runPrediction(truth, options, 3);
  EXPECT_EQ(e.final_model, MotionModel::kSinusoid);
  const MotionTrackerOptions with_harmonic;  // the default bank
  const MotionModel m = runPrediction(truth, with_harmonic, 3).final_model;
  EXPECT_TRUE(m == MotionModel::kSinusoid || m == MotionModel::kHarmonic) << toString(m);
  MotionTrackerOptions cv_only;
  cv_only.enable_harmonic = cv_only.enable_static = cv_only.enable_back_and_forth =
      cv_only.enable_sinusoid = cv_only.enable_circle = false;
  const Errors cv = runPrediction(truth, cv_only, 3);
  EXPECT_GT(cv.rms[2], 5.0 * e.rms[2]);
}

}  // namespace
}  // namespace racer::estimation
