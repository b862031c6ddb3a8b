// Per-frame time of the full detector (validation, point grid, ground, segmentation, ring /
// rectangle fits, obstacles) on rendered 640x480 frames with ground and clutter.
// The Stereo* cases render the realistic scene set (sim::realisticScenarioOptions: 2-7 m,
// <= 60 deg, roll, walls, a pole in front, border cuts) with the stereo camera model of
// config/cameras/d435_stereo_640x480.yaml; counters median_ms / p95_ms are per-frame CPU times
// of the calling thread (the detector is single-threaded), so they hold on a shared machine.
// Run: build/bin/bench_detect --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>
#include <time.h>

#include <algorithm>
#include <random>
#include <vector>

#include "racer/perception/gate_detector.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/scenarios.h"

namespace {

using namespace racer;

core::PinholeCamera benchCamera() {
  core::PinholeCamera camera;
  camera.body_T_camera = sim::forwardLookingBodyTCamera();
  return camera;
}

/// A fixed set of seeded scenes (ring 0.5-1.5 m at 2-8 m, 3 poles, 2 spheres, ground), or
/// rectangles, rendered once.
std::vector<sim::DepthImage> renderScenes(core::GateShape shape, int count) {
  const core::PinholeCamera camera = benchCamera();
  sim::ScenarioOptions options;
  options.shape = shape;
  std::mt19937 rng(2024);
  std::vector<sim::DepthImage> frames;
  for (int i = 0; i < count; ++i) {
    sim::Scenario sc;
    if (!sim::makeScenario(options, camera, &rng, &sc)) continue;
    sim::RenderOptions r;
    r.seed = 100 + i;
    r.dropout_probability = 0.005;
    frames.push_back(sim::DepthCamera(camera, r).render(sc.world.scene(0.0), sc.world_T_camera));
  }
  return frames;
}

void runDetector(benchmark::State& state, core::GateShape shape) {
  const core::PinholeCamera camera = benchCamera();
  const std::vector<sim::DepthImage> frames = renderScenes(shape, 16);
  perception::GateDetector detector;
  // Warm-up: first touches of the detector's buffers and PCL's allocations.
  for (const sim::DepthImage& f : frames)
    detector.detect({f.width, f.height, f.depth.data()}, camera);
  std::size_t i = 0, gates = 0;
  double ground = 0, segment = 0, fit = 0;
  for (auto _ : state) {
    const sim::DepthImage& f = frames[i++ % frames.size()];
    const perception::FrameDetections det =
        detector.detect({f.width, f.height, f.depth.data()}, camera);
    gates += det.gates.size();
    ground += det.summary.timings.ground_ms;
    segment += det.summary.timings.segment_ms;
    fit += det.summary.timings.fit_ms;
    benchmark::DoNotOptimize(det.gates.data());
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["gates_per_frame"] = gates / n;
  state.counters["ground_ms"] = ground / n;
  state.counters["segment_ms"] = segment / n;
  state.counters["fit_ms"] = fit / n;
}

double threadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * ts.tv_sec + 1e-6 * ts.tv_nsec;
}

core::PinholeCamera stereoCamera() {
  core::PinholeCamera camera = benchCamera();
  camera.fx = camera.fy = 337.2;
  camera.min_range = 0.3;
  camera.stereo.baseline = 0.05;
  camera.stereo.subpixel = 0.07;
  return camera;
}

std::vector<sim::DepthImage> renderStereoScenes(core::GateShape shape, int count) {
  const core::PinholeCamera camera = stereoCamera();
  const sim::ScenarioOptions options = sim::realisticScenarioOptions(shape);
  std::mt19937 rng(4048);
  std::vector<sim::DepthImage> frames;
  for (int i = 0; i < count; ++i) {
    sim::Scenario sc;
    if (!sim::makeScenario(options, camera, &rng, &sc)) continue;
    sim::RenderOptions r;
    r.seed = 300 + i;
    frames.push_back(sim::DepthCamera(camera, r).render(sc.scene(), sc.world_T_camera));
  }
  return frames;
}

void runStereo(benchmark::State& state, core::GateShape shape) {
  const core::PinholeCamera camera = stereoCamera();
  const std::vector<sim::DepthImage> frames = renderStereoScenes(shape, 32);
  perception::GateDetector detector;
  for (const sim::DepthImage& f : frames)
    detector.detect({f.width, f.height, f.depth.data()}, camera);
  std::size_t i = 0, gates = 0;
  std::vector<double> ms;
  double check = 0, cloud = 0, ground = 0, segment = 0, fit = 0;
  for (auto _ : state) {
    const sim::DepthImage& f = frames[i++ % frames.size()];
    const double t0 = threadCpuMs();
    const perception::FrameDetections det =
        detector.detect({f.width, f.height, f.depth.data()}, camera);
    ms.push_back(threadCpuMs() - t0);
    gates += det.gates.size();
    // Per-stage split (the detector's own wall-clock timings, means per frame).
    const perception::DetectionTimings& t = det.summary.timings;
    check += t.check_ms;
    cloud += t.cloud_ms;
    ground += t.ground_ms;
    segment += t.segment_ms;
    fit += t.fit_ms;
    benchmark::DoNotOptimize(det.gates.data());
  }
  std::sort(ms.begin(), ms.end());
  const double n = static_cast<double>(state.iterations());
  state.counters["gates_per_frame"] = gates / n;
  state.counters["check_ms"] = check / n;
  state.counters["grid_ms"] = cloud / n;
  state.counters["ground_ms"] = ground / n;
  state.counters["segment_ms"] = segment / n;
  state.counters["fit_ms"] = fit / n;
  state.counters["median_ms"] = ms.empty() ? 0.0 : ms[ms.size() / 2];
  state.counters["p95_ms"] = ms.empty() ? 0.0 : ms[std::min(ms.size() - 1, ms.size() * 95 / 100)];
}

void BM_DetectStereoRingScenes(benchmark::State& state) {
  runStereo(state, core::GateShape::kRing);
}
void BM_DetectStereoRectangleScenes(benchmark::State& state) {
  runStereo(state, core::GateShape::kRectangle);
}
BENCHMARK(BM_DetectStereoRingScenes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DetectStereoRectangleScenes)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DetectRingScenes(benchmark::State& state) { runDetector(state, core::GateShape::kRing); }
void BM_DetectRectangleScenes(benchmark::State& state) {
  runDetector(state, core::GateShape::kRectangle);
}
BENCHMARK(BM_DetectRingScenes)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DetectRectangleScenes)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
