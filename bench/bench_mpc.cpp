// MPC solve time in closed loop: a 5 m/s circle (radius 5 m) with rotor drag flown in the
// sim/quadrotor simulator, MPC at 100 Hz (warm-started from the previous solve), 20 x 50 ms
// horizon. Only solve() is timed (manual time); the simulator runs between iterations.
// Counters: median_ms / p95_ms over all solves, mean iterations, position RMS after t = 1 s.
#include <benchmark/benchmark.h>

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

#include "racer/control/mpc.h"
#include "racer/sim/quadrotor_sim.h"

namespace {
using racer::control::Mpc;
using racer::control::MpcOptions;

racer::core::QuadrotorParams benchParams() {
  racer::core::QuadrotorParams p;
  p.mass = 0.85;
  p.thrust_min = 0.5;
  p.thrust_max = 25.0;
  p.body_rate_max = 10.0;
  p.drag = {0.3, 0.1, 0.01};
  p.motor_time_constant = 0.02;
  return p;
}

// Quintic Hermite pieces of the circle p = (r cos wt, r sin wt, 2).
std::shared_ptr<const racer::core::PiecewisePolynomial> circleTrajectory(double duration) {
  const double r = 5.0, w = 1.0, h = 0.1;
  auto pva = [&](double t) {
    Eigen::Matrix3d m;
    m.col(0) = Eigen::Vector3d(r * std::cos(w * t), r * std::sin(w * t), 2.0);
    m.col(1) = Eigen::Vector3d(-r * w * std::sin(w * t), r * w * std::cos(w * t), 0.0);
    m.col(2) = Eigen::Vector3d(-r * w * w * std::cos(w * t), -r * w * w * std::sin(w * t), 0.0);
    return m;
  };
  std::vector<racer::core::PolynomialPiece> pieces;
  Eigen::Matrix3d M;
  M << h * h * h, std::pow(h, 4), std::pow(h, 5), 3 * h * h, 4 * h * h * h, 5 * std::pow(h, 4),
      6 * h, 12 * h * h, 20 * h * h * h;
  const Eigen::Matrix3d Minv = M.inverse();
  for (double t = 0.0; t < duration; t += h) {
    const Eigen::Matrix3d a = pva(t), b = pva(t + h);
    racer::core::PolynomialPiece piece;
    piece.duration = h;
    piece.coeffs.resize(3, 6);
    for (int ax = 0; ax < 3; ++ax) {
      const double c0 = a(ax, 0), c1 = a(ax, 1), c2 = 0.5 * a(ax, 2);
      const Eigen::Vector3d c345 =
          Minv * Eigen::Vector3d(b(ax, 0) - (c0 + c1 * h + c2 * h * h),
                                 b(ax, 1) - (c1 + 2 * c2 * h), b(ax, 2) - 2 * c2);
      piece.coeffs.row(ax) << c0, c1, c2, c345.transpose();
    }
    pieces.push_back(piece);
  }
  return std::make_shared<racer::core::PiecewisePolynomial>(0.0, std::move(pieces));
}

void runClosedLoop(benchmark::State& state, MpcOptions::Solver solver) {
  const racer::core::QuadrotorParams params = benchParams();
  MpcOptions options;
  options.solver = solver;
  options.max_iterations = static_cast<int>(state.range(0));
  const double lap = 2.0 * M_PI;
  auto trajectory = circleTrajectory(10.0 * lap);  // 62 s: more than the 2000 x 10 ms flown
  const racer::control::FlatReference flat(params);
  const auto r0 = flat.evaluate(trajectory->position(0), trajectory->velocity(0),
                                trajectory->acceleration(0), trajectory->jerk(0));
  racer::sim::QuadrotorState s0;
  s0.p_world = r0.state.p_world + Eigen::Vector3d(0.2, -0.2, 0.1);  // start a bit off
  s0.v_world = r0.state.v_world;
  s0.world_q_body = r0.state.world_q_body;
  s0.omega_body = r0.input.body_rate;
  s0.thrust = r0.input.thrust;
  racer::sim::QuadrotorSim sim(params, {}, s0);
  Mpc mpc(params, options);
  mpc.setReference(trajectory);
  std::vector<double> ms;
  double iterations = 0.0, sum_sq = 0.0;
  int counted = 0;
  for (auto _ : state) {
    racer::control::ModelState x{sim.state().p_world, sim.state().v_world,
                                 sim.state().world_q_body};
    racer::control::ModelInput u;
    const auto start = std::chrono::steady_clock::now();
    const auto summary = mpc.solve(sim.time(), x, &u);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    state.SetIterationTime(seconds);
    ms.push_back(1e3 * seconds);
    iterations += summary.iterations;
    sim.advance({u.thrust, u.body_rate}, 0.01);
    if (sim.time() >= 1.0) {  // after the initial transient, so that runs of any length compare
      sum_sq += (sim.state().p_world - trajectory->position(sim.time())).squaredNorm();
      ++counted;
    }
  }
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  state.counters["median_ms"] = sorted[sorted.size() / 2];
  state.counters["p95_ms"] = sorted[std::min(sorted.size() - 1, sorted.size() * 95 / 100)];
  state.counters["mean_iterations"] = iterations / ms.size();
  state.counters["position_rms_m"] = std::sqrt(sum_sq / std::max(counted, 1));
}

void BM_MpcRiccati(benchmark::State& state) { runClosedLoop(state, MpcOptions::Solver::kRiccati); }
void BM_MpcCeres(benchmark::State& state) { runClosedLoop(state, MpcOptions::Solver::kCeres); }

// Argument: max iterations per solve.
BENCHMARK(BM_MpcRiccati)
    ->Arg(1)
    ->Arg(3)
    ->Arg(10)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1500);
BENCHMARK(BM_MpcCeres)
    ->Arg(1)
    ->Arg(3)
    ->Arg(10)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1500);

}  // namespace

BENCHMARK_MAIN();
