// Closed-loop MPC tests in the sim/quadrotor simulator (simulated time, fixed seeds).
#include "racer/control/mpc.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>

#include "racer/sim/quadrotor_sim.h"

namespace racer::control {
namespace {

constexpr double kControlPeriod = 0.01;  // s: MPC at 100 Hz, simulator at 1 kHz

core::QuadrotorParams testParams() {
  core::QuadrotorParams p;
  p.mass = 0.85;
  p.gravity = 9.81;
  p.thrust_min = 0.5;
  p.thrust_max = 25.0;
  p.body_rate_max = 10.0;
  p.drag = {0.3, 0.1, 0.01};
  p.motor_time_constant = 0.02;
  return p;
}

using Flat = std::function<Eigen::Matrix<double, 3, 3>(double)>;  // columns p, v, a

// Quintic Hermite interpolation of an analytic curve: each piece matches p, v, a at both ends.
core::PiecewisePolynomial hermiteTrajectory(const Flat& curve, double t0, double t1, double h) {
  std::vector<core::PolynomialPiece> pieces;
  const int n = static_cast<int>(std::ceil((t1 - t0) / h - 1e-9));
  for (int i = 0; i < n; ++i) {
    const double ta = t0 + i * h, T = h;
    const Eigen::Matrix3d a = curve(ta), b = curve(ta + T);
    core::PolynomialPiece piece;
    piece.duration = T;
    piece.coeffs.resize(3, 6);
    Eigen::Matrix3d M;  // rows: p, v, a at tau = T for c3, c4, c5
    M << T * T * T, T * T * T * T, T * T * T * T * T, 3 * T * T, 4 * T * T * T, 5 * T * T * T * T,
        6 * T, 12 * T * T, 20 * T * T * T;
    const Eigen::Matrix3d Minv = M.inverse();
    for (int ax = 0; ax < 3; ++ax) {
      const double c0 = a(ax, 0), c1 = a(ax, 1), c2 = 0.5 * a(ax, 2);
      const Eigen::Vector3d rhs(b(ax, 0) - (c0 + c1 * T + c2 * T * T), b(ax, 1) - (c1 + 2 * c2 * T),
                                b(ax, 2) - 2 * c2);
      const Eigen::Vector3d c345 = Minv * rhs;
      piece.coeffs.row(ax) << c0, c1, c2, c345.transpose();
    }
    pieces.push_back(piece);
  }
  return core::PiecewisePolynomial(t0, std::move(pieces));
}

struct FlightResult {
  double position_rms = 0.0;
  double max_error = 0.0;
  double final_error = 0.0;
  double median_solve_ms = 0.0;
  int collisions = 0;
};

sim::QuadrotorState simStateFrom(const ReferenceSample& r) {
  sim::QuadrotorState s;
  s.p_world = r.state.p_world;
  s.v_world = r.state.v_world;
  s.world_q_body = r.state.world_q_body;
  s.omega_body = r.input.body_rate;
  s.thrust = r.input.thrust;
  return s;
}

FlightResult fly(const core::QuadrotorParams& params, const MpcOptions& options,
                 std::shared_ptr<const core::PiecewisePolynomial> trajectory,
                 const sim::QuadrotorState& initial, double duration, double skip = 0.0,
                 const sim::QuadrotorSimOptions& sim_options = {}) {
  Mpc mpc(params, options);
  mpc.setReference(trajectory);
  sim::QuadrotorSim sim(params, sim_options, initial, trajectory->startTime());
  double sum_sq = 0.0;
  int count = 0;
  FlightResult result;
  std::vector<double> solve_ms;
  const int steps = static_cast<int>(std::lround(duration / kControlPeriod));
  for (int i = 0; i < steps; ++i) {
    const double t = sim.time();
    ModelState x;
    x.p_world = sim.state().p_world;
    x.v_world = sim.state().v_world;
    x.world_q_body = sim.state().world_q_body;
    ModelInput u;
    const MpcSummary summary = mpc.solve(t, x, &u);
    EXPECT_NE(summary.termination, MpcSummary::Termination::kFailure) << summary.message;
    solve_ms.push_back(summary.solve_time_ms);
    sim.advance({u.thrust, u.body_rate}, kControlPeriod);
    const double error = (sim.state().p_world - trajectory->position(sim.time())).norm();
    if (sim.time() - trajectory->startTime() >= skip) {
      sum_sq += error * error;
      ++count;
      result.max_error = std::max(result.max_error, error);
    }
    result.final_error = error;
  }
  result.position_rms = std::sqrt(sum_sq / std::max(count, 1));
  std::nth_element(solve_ms.begin(), solve_ms.begin() + solve_ms.size() / 2, solve_ms.end());
  result.median_solve_ms = solve_ms[solve_ms.size() / 2];
  result.collisions = static_cast<int>(sim.collisions().size());
  return result;
}

std::shared_ptr<const core::PiecewisePolynomial> constantTrajectory(const Eigen::Vector3d& p,
                                                                    double duration) {
  core::PolynomialPiece piece;
  piece.duration = duration;
  piece.coeffs = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, 6);
  piece.coeffs.col(0) = p;
  return std::make_shared<core::PiecewisePolynomial>(0.0,
                                                     std::vector<core::PolynomialPiece>{piece});
}

TEST(Mpc, HoverHoldsPositionFromPerturbedStart) {
  constexpr double kHoverRms = 0.01;          // m, after the first second
  constexpr double kHoverFinalError = 0.005;  // m
  const core::QuadrotorParams params = testParams();
  const Eigen::Vector3d target(0.0, 0.0, 2.0);
  sim::QuadrotorState s;
  s.p_world = target + Eigen::Vector3d(0.05, -0.05, 0.03);
  s.v_world = Eigen::Vector3d(0.2, 0.1, -0.1);
  s.world_q_body = expQuaternion(Eigen::Vector3d(0.05, -0.03, 0.02));
  s.thrust = params.mass * params.gravity;
  const FlightResult r = fly(params, MpcOptions(), constantTrajectory(target, 10.0), s, 4.0, 1.0);
  std::printf("hover: RMS %.4f m (after 1 s), final %.4f m, median solve %.3f ms\n", r.position_rms,
              r.final_error, r.median_solve_ms);
  EXPECT_LT(r.position_rms, kHoverRms);
  EXPECT_LT(r.final_error, kHoverFinalError);
}

TEST(Mpc, PositionStepConvergesWithoutLargeOvershoot) {
  constexpr double kFinalError = 0.02;    // m after 4 s
  constexpr double kMaxOvershoot = 0.15;  // m beyond the target along the step
  const core::QuadrotorParams params = testParams();
  const Eigen::Vector3d start(0, 0, 2), target(2.0, -1.0, 3.0);
  sim::QuadrotorState s;
  s.p_world = start;
  s.thrust = params.mass * params.gravity;
  Mpc mpc(params, MpcOptions());
  mpc.setReference(constantTrajectory(target, 10.0));
  sim::QuadrotorSim sim(params, {}, s);
  const Eigen::Vector3d dir = (target - start).normalized();
  double overshoot = 0.0, max_speed = 0.0;
  for (int i = 0; i < 400; ++i) {
    ModelState x{sim.state().p_world, sim.state().v_world, sim.state().world_q_body};
    ModelInput u;
    mpc.solve(sim.time(), x, &u);
    EXPECT_GE(u.thrust, params.thrust_min);
    EXPECT_LE(u.thrust, params.thrust_max);
    EXPECT_LE(u.body_rate.cwiseAbs().maxCoeff(), params.body_rate_max + 1e-12);
    sim.advance({u.thrust, u.body_rate}, kControlPeriod);
    overshoot = std::max(overshoot, (sim.state().p_world - target).dot(dir));
    max_speed = std::max(max_speed, sim.state().v_world.norm());
  }
  const double final_error = (sim.state().p_world - target).norm();
  std::printf("step: final error %.4f m, overshoot %.3f m, max speed %.2f m/s\n", final_error,
              overshoot, max_speed);
  EXPECT_LT(final_error, kFinalError);
  EXPECT_LT(overshoot, kMaxOvershoot);
  EXPECT_GT(max_speed, 0.5);  // it actually moved
}

// 5 m/s circle of radius 5 m (5 m/s^2 centripetal), with rotor drag in the simulator and the
// model, from the reference state at t = 0; two laps.
Flat circle(double radius, double speed, double height) {
  const double w = speed / radius;
  return [=](double t) {
    Eigen::Matrix3d m;
    m.col(0) = Eigen::Vector3d(radius * std::cos(w * t), radius * std::sin(w * t), height);
    m.col(1) = Eigen::Vector3d(-radius * w * std::sin(w * t), radius * w * std::cos(w * t), 0.0);
    m.col(2) =
        Eigen::Vector3d(-radius * w * w * std::cos(w * t), -radius * w * w * std::sin(w * t), 0.0);
    return m;
  };
}

TEST(Mpc, TracksFiveMetrePerSecondCircle) {
  constexpr double kCircleRms = 0.1;  // m (the requirement)
  const core::QuadrotorParams params = testParams();
  const double lap = 2.0 * M_PI * 5.0 / 5.0;
  auto trajectory = std::make_shared<const core::PiecewisePolynomial>(
      hermiteTrajectory(circle(5.0, 5.0, 2.0), 0.0, 2.0 * lap + 2.0, 0.1));
  const FlatReference flat(params);
  const ReferenceSample r0 = flat.evaluate(trajectory->position(0), trajectory->velocity(0),
                                           trajectory->acceleration(0), trajectory->jerk(0));
  const FlightResult drag_aware =
      fly(params, MpcOptions(), trajectory, simStateFrom(r0), 2.0 * lap);
  MpcOptions no_drag;
  no_drag.use_drag_model = false;
  const FlightResult unaware = fly(params, no_drag, trajectory, simStateFrom(r0), 2.0 * lap);
  std::printf(
      "circle 5 m/s: RMS %.4f m, max %.4f m, median solve %.3f ms | drag-unaware RMS %.4f m\n",
      drag_aware.position_rms, drag_aware.max_error, drag_aware.median_solve_ms,
      unaware.position_rms);
  EXPECT_LT(drag_aware.position_rms, kCircleRms);
  EXPECT_LT(drag_aware.position_rms, unaware.position_rms);
  EXPECT_EQ(drag_aware.collisions, 0);
}

// The same circle entered from hover at rest 0.5 m off the start point (the reference speeds up
// from 0 to 5 m/s over 2 s), in seeded gusty wind that neither the model nor the reference know.
TEST(Mpc, TracksCircleFromRestInGustyWind) {
  constexpr double kCircleRms = 0.1;  // m, over the whole flight after the first second
  const core::QuadrotorParams params = testParams();
  const double radius = 5.0, speed = 5.0, ramp = 2.0;
  // Arc length s(t): speed ramps with a smooth quintic blend over [0, ramp], then constant.
  auto arc = [=](double t, double* ds, double* dds) {
    if (t >= ramp) {
      *ds = speed;
      *dds = 0.0;
      return speed * (t - 0.5 * ramp);
    }
    const double x = t / ramp;
    const double blend = x * x * x * (10 - 15 * x + 6 * x * x);  // 0 -> 1, flat ends
    const double dblend = 30 * x * x * (1 - x) * (1 - x) / ramp;
    *ds = speed * blend;
    *dds = speed * dblend;
    // Integral of speed * blend: speed * ramp * (x^4 (5/2 - 3 x + x^2)).
    return speed * ramp * x * x * x * x * (2.5 - 3 * x + x * x);
  };
  Flat curve = [=](double t) {
    double ds, dds;
    const double s = arc(t, &ds, &dds), th = s / radius, w = ds / radius, dw = dds / radius;
    Eigen::Matrix3d m;
    m.col(0) = Eigen::Vector3d(radius * std::cos(th), radius * std::sin(th), 2.0);
    m.col(1) = Eigen::Vector3d(-radius * w * std::sin(th), radius * w * std::cos(th), 0.0);
    m.col(2) = Eigen::Vector3d(-radius * (dw * std::sin(th) + w * w * std::cos(th)),
                               radius * (dw * std::cos(th) - w * w * std::sin(th)), 0.0);
    return m;
  };
  const double duration = ramp + 2.0 * 2.0 * M_PI * radius / speed;
  auto trajectory = std::make_shared<const core::PiecewisePolynomial>(
      hermiteTrajectory(curve, 0.0, duration + 2.0, 0.05));
  sim::QuadrotorState s;
  s.p_world = trajectory->position(0.0) + Eigen::Vector3d(-0.3, 0.3, -0.3);
  s.thrust = params.mass * params.gravity;
  sim::QuadrotorSimOptions gusty;
  gusty.wind.enabled = true;
  gusty.wind.gust_std = 1.0;  // m/s per axis
  gusty.wind.gust_time_constant = 1.0;
  gusty.wind.seed = 7;
  const FlightResult r = fly(params, MpcOptions(), trajectory, s, duration, 1.0, gusty);
  std::printf(
      "circle from rest, gusts 1 m/s: RMS %.4f m (after 1 s), max %.4f m, median solve %.3f ms\n",
      r.position_rms, r.max_error, r.median_solve_ms);
  EXPECT_LT(r.position_rms, kCircleRms);
  EXPECT_EQ(r.collisions, 0);
}

// Both solvers minimise the same cost: run to convergence from the same start they must reach
// (nearly) the same optimum, and a few warm-started iterations must decrease the cost.
TEST(Mpc, RiccatiAndCeresReachTheSameOptimum) {
  constexpr double kRelativeCostAgreement = 1e-3;
  const core::QuadrotorParams params = testParams();
  auto trajectory = std::make_shared<const core::PiecewisePolynomial>(
      hermiteTrajectory(circle(5.0, 5.0, 2.0), 0.0, 5.0, 0.1));
  ModelState x0;
  x0.p_world = trajectory->position(0.5) + Eigen::Vector3d(0.3, -0.2, 0.1);
  x0.v_world = trajectory->velocity(0.5);
  x0.world_q_body = expQuaternion(Eigen::Vector3d(0.1, 0.05, 0.0));
  MpcOptions riccati;
  riccati.max_iterations = 50;
  riccati.relative_cost_tolerance = 1e-10;
  MpcOptions ceres_options = riccati;
  ceres_options.solver = MpcOptions::Solver::kCeres;
  Mpc a(params, riccati), b(params, ceres_options);
  a.setReference(trajectory);
  b.setReference(trajectory);
  ModelInput ua, ub;
  const MpcSummary sa = a.solve(0.5, x0, &ua), sb = b.solve(0.5, x0, &ub);
  std::printf(
      "riccati: %d it, cost %.6f -> %.6f, %.3f ms | ceres: %d it, cost %.6f -> %.6f, %.3f ms\n",
      sa.iterations, sa.initial_cost, sa.final_cost, sa.solve_time_ms, sb.iterations,
      sb.initial_cost, sb.final_cost, sb.solve_time_ms);
  EXPECT_NEAR(sa.initial_cost, sb.initial_cost, 1e-9 * sa.initial_cost);
  EXPECT_LT(sa.final_cost, 0.5 * sa.initial_cost);
  EXPECT_NEAR(sa.final_cost, sb.final_cost, kRelativeCostAgreement * sb.final_cost);
  EXPECT_NEAR(a.cost(x0, a.inputs()), sa.final_cost, 1e-9 * sa.final_cost);
}

// The stacked residual Jacobian (used by the Ceres backend; the Riccati pass uses the same
// per-step pieces) against central differences, away from the optimum (large attitude errors).
TEST(Mpc, ResidualJacobianMatchesFiniteDifferences) {
  constexpr double kFdStep = 1e-6;
  constexpr double kFdTolerance = 1e-5;  // residuals O(10..100): FD rounding ~1e-16 * 100 / h
  const core::QuadrotorParams params = testParams();
  MpcOptions options;
  options.horizon_steps = 8;
  Mpc mpc(params, options);
  mpc.setReference(std::make_shared<const core::PiecewisePolynomial>(
      hermiteTrajectory(circle(5.0, 5.0, 2.0), 0.0, 3.0, 0.1)));
  mpc.sampleReference(0.3);
  ModelState x0;
  x0.p_world = Eigen::Vector3d(4.0, 1.0, 2.5);
  x0.v_world = Eigen::Vector3d(1.0, 3.0, -0.5);
  x0.world_q_body = expQuaternion(Eigen::Vector3d(0.6, -0.4, 0.8));
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<Eigen::Vector4d> u(options.horizon_steps);
  for (auto& uk : u)
    uk = Eigen::Vector4d(9.0 + 4 * unit(rng), 3 * unit(rng), 3 * unit(rng), unit(rng));
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  mpc.residuals(x0, u, &r, &J);
  ASSERT_EQ(J.rows(), 13 * options.horizon_steps);
  ASSERT_EQ(J.cols(), 4 * options.horizon_steps);
  for (int j = 0; j < J.cols(); ++j) {
    auto up = u, um = u;
    up[j / 4](j % 4) += kFdStep;
    um[j / 4](j % 4) -= kFdStep;
    Eigen::VectorXd rp, rm;
    mpc.residuals(x0, up, &rp, nullptr);
    mpc.residuals(x0, um, &rm, nullptr);
    const Eigen::VectorXd column = (rp - rm) / (2 * kFdStep);
    EXPECT_LT((column - J.col(j)).norm(), kFdTolerance * (1.0 + J.col(j).norm())) << "column " << j;
  }
  // cost = |r|^2 / 2.
  std::vector<ModelInput> inputs;
  for (const auto& uk : u) inputs.push_back(ModelInput::fromVector(uk));
  EXPECT_NEAR(mpc.cost(x0, inputs), 0.5 * r.squaredNorm(), 1e-9 * r.squaredNorm());
}

TEST(MpcOptions, RejectsInvalid) {
  MpcOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.horizon_steps = 1;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("horizon_steps"), std::string::npos);
  o = MpcOptions();
  o.position_weight.x() = 0.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_THROW(Mpc(testParams(), o), std::invalid_argument);
  Mpc mpc(testParams(), MpcOptions());
  ModelInput u;
  EXPECT_EQ(mpc.solve(0.0, ModelState(), &u).termination, MpcSummary::Termination::kFailure);
}

}  // namespace
}  // namespace racer::control
