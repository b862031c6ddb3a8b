// One optimiser iteration of MINCO (paper §V-A.1 ablation): set parameters, energy, energy
// gradient w.r.t. the coefficients, and propagation to waypoints, durations and boundary
// states. General MINCO over N*M pieces with unequal durations vs N time-uniform MINCOs of M
// pieces. Counters: us_per_piece.
#include <benchmark/benchmark.h>

#include <random>
#include <string>
#include <vector>

#include "racer/planning/minco.h"

namespace {

using racer::planning::BoundaryState;
using racer::planning::CoefficientMatrix;
using racer::planning::MincoGradient;

struct RandomSegment {
  BoundaryState head, tail;
  Eigen::Matrix3Xd waypoints;
  Eigen::VectorXd durations;
};

RandomSegment makeSegment(int pieces, std::mt19937* rng) {
  std::uniform_real_distribution<double> pos(-5, 5), dur(0.5, 2.0);
  RandomSegment s;
  s.head = BoundaryState::NullaryExpr([&] { return pos(*rng); });
  s.tail = BoundaryState::NullaryExpr([&] { return pos(*rng); });
  s.waypoints = Eigen::Matrix3Xd::NullaryExpr(3, pieces - 1, [&] { return pos(*rng); });
  s.durations = Eigen::VectorXd::NullaryExpr(pieces, [&] { return dur(*rng); });
  return s;
}

void BM_MincoIteration(benchmark::State& state) {
  const int segments = static_cast<int>(state.range(0));
  const int pieces_per_segment = static_cast<int>(state.range(1));
  const int pieces = segments * pieces_per_segment;
  std::mt19937 rng(42);
  const RandomSegment s = makeSegment(pieces, &rng);
  racer::planning::Minco minco;
  minco.reset(pieces);
  CoefficientMatrix gc(6 * pieces, 3);
  Eigen::VectorXd gt(pieces);
  MincoGradient grad;
  for (auto _ : state) {
    minco.setParameters(s.head, s.tail, s.waypoints, s.durations);
    double energy = minco.energy();
    gc.setZero();
    gt.setZero();
    minco.addEnergyPartials(&gc, &gt);
    minco.propagateGradient(gc, gt, &grad);
    benchmark::DoNotOptimize(energy);
    benchmark::DoNotOptimize(grad.durations.data());
  }
  state.counters["us_per_piece"] = benchmark::Counter(
      static_cast<double>(pieces) * 1e-6,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

void BM_UniformMincoIteration(benchmark::State& state) {
  const int segments = static_cast<int>(state.range(0));
  const int pieces = static_cast<int>(state.range(1));
  std::mt19937 rng(42);
  std::vector<RandomSegment> data;
  std::vector<racer::planning::UniformMinco> minco(segments);
  std::vector<MincoGradient> grad(segments);
  for (int n = 0; n < segments; ++n) {
    data.push_back(makeSegment(pieces, &rng));
    minco[n].reset(pieces);
  }
  CoefficientMatrix gc(6 * pieces, 3);
  for (auto _ : state) {
    for (int n = 0; n < segments; ++n) {
      minco[n].setParameters(data[n].head, data[n].tail, data[n].waypoints,
                             data[n].durations.sum());
      double energy = minco[n].energy();
      gc.setZero();
      double gt = 0.0;
      minco[n].addEnergyPartials(&gc, &gt);
      minco[n].propagateGradient(gc, gt, &grad[n]);
      benchmark::DoNotOptimize(energy);
      benchmark::DoNotOptimize(grad[n].durations.data());
    }
  }
  state.counters["us_per_piece"] = benchmark::Counter(
      static_cast<double>(segments * pieces) * 1e-6,
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

// Registered interleaved (general, uniform) per (N, M) so that each pair runs back to back
// under the same machine load; compare them as a ratio.
const bool kRegistered = [] {
  for (int n : {2, 3, 4, 5}) {
    for (int m : {2, 4, 6, 8, 10}) {
      const std::string suffix = "/N:" + std::to_string(n) + "/M:" + std::to_string(m);
      benchmark::RegisterBenchmark(("BM_MincoIteration" + suffix).c_str(), BM_MincoIteration)
          ->Args({n, m});
      benchmark::RegisterBenchmark(("BM_UniformMincoIteration" + suffix).c_str(),
                                   BM_UniformMincoIteration)
          ->Args({n, m});
    }
  }
  return true;
}();

}  // namespace

BENCHMARK_MAIN();
