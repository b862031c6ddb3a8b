// Cost of one constraint point in the planner's inner loop (paper §IV-B): the drag-aware
// flatness map forward, forward + backward, and the full chain forward -> thrust/body-rate/gap
// penalties (PenaltyAccumulator) -> backward. Inputs cycle through 1024 random samples with a
// fixed seed. Counters: ns_per_sample.
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "racer/planning/flatness.h"
#include "racer/planning/penalties.h"
#include "racer/planning/penalty.h"

namespace {

using racer::planning::FlatnessMap;

struct Input {
  Eigen::Vector3d vel, acc, jerk;
  double yaw, yaw_rate;
};

const std::vector<Input>& inputs() {
  static const std::vector<Input> in = [] {
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<Input> v(1024);
    for (auto& s : v) {
      s.vel = 10 * Eigen::Vector3d(u(rng), u(rng), u(rng));
      s.acc = 8 * Eigen::Vector3d(u(rng), u(rng), u(rng));
      s.jerk = 40 * Eigen::Vector3d(u(rng), u(rng), u(rng));
      s.yaw = 3 * u(rng);
      s.yaw_rate = u(rng);
    }
    return v;
  }();
  return in;
}

racer::core::QuadrotorParams quad(bool drag) {
  racer::core::QuadrotorParams q;
  q.mass = 0.9;
  q.thrust_min = 2.0;
  q.thrust_max = 20.0;
  q.body_rate_max = 6.0;
  if (drag) q.drag = {0.3, 0.2, 0.02};
  return q;
}

void setCounters(benchmark::State& state) {
  state.counters["ns_per_sample"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * 1e-9,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_FlatnessForward(benchmark::State& state) {
  FlatnessMap map(quad(state.range(0) != 0));
  const auto& in = inputs();
  size_t k = 0;
  double thrust;
  Eigen::Vector4d quat;
  Eigen::Vector3d omega;
  for (auto _ : state) {
    const Input& s = in[k++ & 1023];
    map.forward(s.vel, s.acc, s.jerk, s.yaw, s.yaw_rate, &thrust, &quat, &omega);
    benchmark::DoNotOptimize(thrust);
    benchmark::DoNotOptimize(quat);
    benchmark::DoNotOptimize(omega);
  }
  setCounters(state);
}
BENCHMARK(BM_FlatnessForward)->ArgName("drag")->Arg(0)->Arg(1);

void BM_FlatnessForwardBackward(benchmark::State& state) {
  FlatnessMap map(quad(state.range(0) != 0));
  const auto& in = inputs();
  size_t k = 0;
  double thrust, gyaw, gyaw_rate;
  Eigen::Vector4d quat;
  Eigen::Vector3d omega, gv, ga, gj;
  const Eigen::Vector4d gq(0.1, -0.2, 0.3, 0.4);
  const Eigen::Vector3d gw(0.5, -0.6, 0.7);
  for (auto _ : state) {
    const Input& s = in[k++ & 1023];
    map.forward(s.vel, s.acc, s.jerk, s.yaw, s.yaw_rate, &thrust, &quat, &omega);
    map.backward(2.0 * thrust, gq, gw, &gv, &ga, &gj, &gyaw, &gyaw_rate);
    benchmark::DoNotOptimize(gv);
    benchmark::DoNotOptimize(ga);
    benchmark::DoNotOptimize(gj);
    benchmark::DoNotOptimize(gyaw);
  }
  setCounters(state);
}
BENCHMARK(BM_FlatnessForwardBackward)->ArgName("drag")->Arg(0)->Arg(1);

// forward + thrust, body-rate and gap penalties + backward, as the optimiser does per sample.
void BM_ConstraintPointChain(benchmark::State& state) {
  using namespace racer::planning;
  const auto q = quad(true);
  FlatnessMap map(q);
  const ThrustPenalty thrust(ThrustPenaltyOptions::fromQuadrotor(q));
  const BodyRatePenalty rate(BodyRatePenaltyOptions::fromQuadrotor(q));
  const GapTiltPenalty gap(GapTiltPenaltyOptions{});
  PenaltyAccumulator acc({&thrust, &rate, &gap});
  const auto& in = inputs();
  size_t k = 0;
  PenaltySample s;
  s.segment = 1;
  s.index = 0;
  s.samples_in_segment = 16;
  PenaltyGradient g;
  for (auto _ : state) {
    const Input& x = in[k++ & 1023];
    s.vel = x.vel;
    s.acc = x.acc;
    s.jerk = x.jerk;
    map.forward(x.vel, x.acc, x.jerk, x.yaw, x.yaw_rate, &s.flat.thrust, &s.flat.quat,
                &s.flat.omega);
    g.setZero();
    acc.accumulate(s, 0.01, &g);
    backpropagateFlatOutputs(map, &g);
    benchmark::DoNotOptimize(g);
  }
  benchmark::DoNotOptimize(acc.total());
  setCounters(state);
}
BENCHMARK(BM_ConstraintPointChain);

}  // namespace

BENCHMARK_MAIN();
