// Per-frame time of the sim depth renderer (640x480, 2 threads) on a cluttered racing scene.
// Run: build/bin/bench_render --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <memory>

#include "racer/sim/depth_camera.h"
#include "racer/sim/world.h"

namespace {

racer::sim::World clutteredWorld() {
  using racer::core::Gate;
  racer::sim::World world;
  Gate ring;
  ring.id = "ring";
  ring.shape = racer::core::GateShape::kRing;
  ring.radius = 1.0;
  ring.thickness = 0.05;
  ring.center = {5.0, 0.3, 1.8};
  ring.yaw_deg = 20.0;
  world.addGate(ring);
  Gate rect;
  rect.id = "rect";
  rect.shape = racer::core::GateShape::kRectangle;
  rect.size = {1.5, 1.5};
  rect.thickness = 0.1;
  rect.center = {8.0, -3.0, 1.6};
  rect.yaw_deg = -10.0;
  world.addGate(rect);
  racer::core::Obstacle obstacle;
  obstacle.center = {4.0, -2.0, 1.0};
  obstacle.semi_axes = {0.4, 0.3, 0.6};
  world.addObstacle(obstacle);
  world.addPole({3.0, 2.0}, 0.05, 2.5);
  world.addPole({6.0, -1.0}, 0.08, 3.0);
  world.addPole({7.0, 2.5}, 0.05, 2.0);
  world.addSphere({3.5, 1.2, 0.8}, 0.3);
  world.addSphere({6.5, 1.5, 2.2}, 0.5);
  return world;
}

void BM_RenderClutteredScene(benchmark::State& state) {
  racer::core::PinholeCamera camera;  // 640x480, ~87 deg HFOV
  racer::sim::RenderOptions options;
  options.threads = static_cast<int>(state.range(0));
  options.dropout_probability = 0.01;
  if (state.range(1) == 0) {  // geometry only
    options.noise_k = 0.0;
    options.dropout_probability = 0.0;
  }
  const racer::sim::DepthCamera renderer(camera, options);
  const racer::sim::World world = clutteredWorld();
  const racer::sim::Scene scene = world.scene(0.0);
  const Eigen::Isometry3d world_T_camera = racer::sim::lookAt({0.0, 0.0, 1.5}, {5.0, 0.0, 1.5});
  racer::sim::DepthImage image;
  renderer.render(scene, world_T_camera, &image);  // warm-up, allocates buffers
  for (auto _ : state) {
    renderer.render(scene, world_T_camera, &image);
    benchmark::DoNotOptimize(image.depth.data());
  }
  state.SetLabel("640x480");
}
// Args: {threads, noise and dropouts on}.
BENCHMARK(BM_RenderClutteredScene)
    ->Args({1, 1})
    ->Args({2, 1})
    ->Args({2, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
