// Cost of one gate tracker update (default MotionTrackerOptions: 2 CV filters + 16 harmonic
// EKFs with 5 Fourier terms, with validation snapshots) and of taking a prediction, on 30 Hz
// detections of a sinusoidally moving gate with 5 cm noise.
#include <benchmark/benchmark.h>

#include <random>

#include "racer/estimation/motion_tracker.h"

namespace {
using racer::estimation::MotionTracker;
using racer::estimation::MotionTrackerOptions;
using racer::estimation::PositionMeasurement;

void BM_GateTrackerUpdate(benchmark::State& state) {
  MotionTrackerOptions options;
  options.num_harmonics = static_cast<int>(state.range(0));
  options.num_frequency_hypotheses = static_cast<int>(state.range(1));
  const racer::core::SinusoidMotion truth(Eigen::Vector3d(5, 0, 2), Eigen::Vector3d::UnitY(), 1.0,
                                          3.0, 0.0);
  MotionTracker tracker(Eigen::Vector3d(5, 0, 2), 0.3, 0.0, options);
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0.0, 0.05);
  int i = 0;
  for (auto _ : state) {
    PositionMeasurement m;
    m.t = ++i / 30.0;
    m.position_world = truth.position(m.t) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    m.covariance_world = Eigen::Matrix3d::Identity() * 0.0025;
    tracker.update(m);
    benchmark::DoNotOptimize(tracker.prediction()->position(m.t + 1.0));
  }
}
BENCHMARK(BM_GateTrackerUpdate)
    ->Args({5, 16})  // defaults
    ->Args({3, 8})
    ->Args({1, 8})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
