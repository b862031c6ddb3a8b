// Cost of one MotionTracker update (all models of the bank, validation snapshots, model
// selection) plus taking its prediction, on 30 Hz detections with 5 cm noise of a gate moving
// back and forth (triangle wave, 1.5 m, 3 s period). Variants: the default bank (explicit models
// and harmonic EKFs), the explicit
// models only (static, CV, back-and-forth, sinusoid, circle), and one periodic window model.
#include <benchmark/benchmark.h>

#include <random>

#include "racer/estimation/motion_models.h"
#include "racer/estimation/motion_tracker.h"

namespace {
using racer::estimation::MotionTracker;
using racer::estimation::MotionTrackerOptions;
using racer::estimation::PositionMeasurement;

constexpr double kRate = 30.0;      // Hz
constexpr double kNoiseStd = 0.05;  // m

PositionMeasurement detect(const racer::core::TimeFunction& truth, int i, std::mt19937* rng) {
  std::normal_distribution<double> noise(0.0, kNoiseStd);
  PositionMeasurement m;
  m.t = i / kRate;
  m.position_world = truth.position(m.t) + Eigen::Vector3d(noise(*rng), noise(*rng), noise(*rng));
  m.covariance_world = Eigen::Matrix3d::Identity() * kNoiseStd * kNoiseStd;
  return m;
}

const racer::core::BackAndForthMotion kTruth(Eigen::Vector3d(21.6, 3.6, 2.2),
                                             Eigen::Vector3d(-0.37, 0.93, 0.0), 1.5, 2.0, 0.0);

void runTracker(benchmark::State& state, const MotionTrackerOptions& options) {
  MotionTracker tracker(Eigen::Vector3d(21.6, 3.6, 2.2), 0.3, 0.0, options);
  std::mt19937 rng(1);
  int i = 0;
  // Warm up past the window length so that the window is full, as in a long run.
  for (; i < static_cast<int>(options.window_duration * kRate); ++i)
    tracker.update(detect(kTruth, i + 1, &rng));
  for (auto _ : state) {
    tracker.update(detect(kTruth, ++i, &rng));
    benchmark::DoNotOptimize(tracker.prediction()->position(i / kRate + 1.0));
  }
}

void BM_MotionTrackerDefault(benchmark::State& state) { runTracker(state, MotionTrackerOptions()); }
BENCHMARK(BM_MotionTrackerDefault)->Unit(benchmark::kMicrosecond);

void BM_MotionTrackerExplicitModels(benchmark::State& state) {
  MotionTrackerOptions options;
  options.enable_harmonic = false;
  runTracker(state, options);
}
BENCHMARK(BM_MotionTrackerExplicitModels)->Unit(benchmark::kMicrosecond);

void BM_MotionTrackerHarmonicOnly(benchmark::State& state) {
  MotionTrackerOptions options;  // the bank before the explicit models: CV + harmonic EKFs
  options.enable_static = options.enable_back_and_forth = options.enable_sinusoid =
      options.enable_circle = false;
  runTracker(state, options);
}
BENCHMARK(BM_MotionTrackerHarmonicOnly)->Unit(benchmark::kMicrosecond);

void BM_PeriodicWindowFilterUpdate(benchmark::State& state) {
  const auto shape = static_cast<racer::estimation::PeriodicShape>(state.range(0));
  const MotionTrackerOptions options;
  racer::estimation::PeriodicWindowFilter filter(shape, 0.0, Eigen::Vector3d(21.6, 3.6, 2.2), 0.3,
                                                 options);
  std::mt19937 rng(1);
  int i = 0;
  for (auto _ : state) {
    const PositionMeasurement m = detect(kTruth, ++i, &rng);
    filter.predictTo(m.t);
    benchmark::DoNotOptimize(filter.update(m.position_world, m.covariance_world));
  }
}
BENCHMARK(BM_PeriodicWindowFilterUpdate)
    ->Arg(0)  // back-and-forth
    ->Arg(1)  // sinusoid
    ->Arg(2)  // circle
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
