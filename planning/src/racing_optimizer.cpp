#include "racer/planning/racing_optimizer.h"

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

namespace racer::planning {
namespace {

constexpr double kMaxLogDuration = 9.0;  // exp(9) ~ 8100 s: beyond any race segment
// Junction velocities and accelerations are optimised in these units so that all variables
// have similar magnitudes (m, log s, ~10 m/s, ~10 m/s^2).
constexpr double kVelocityScale = 10.0;
constexpr double kAccelerationScale = 10.0;
constexpr int kLengthSamplesPerPiece = 20;  // path length of a validated plan

bool fail(std::string* why, const std::string& msg) {
  if (why) *why = msg;
  return false;
}

/// Position, velocity, acceleration, jerk and snap of piece rows 6i..6i+5 at local time tau.
struct PieceState {
  Eigen::Vector3d pos, vel, acc, jerk, snap;
};

PieceState evaluatePiece(const CoefficientMatrix& C, int i, double tau) {
  const auto c = [&](int k) { return C.row(6 * i + k).transpose(); };
  const double t2 = tau * tau, t3 = t2 * tau, t4 = t3 * tau, t5 = t4 * tau;
  PieceState s;
  s.pos = c(0) + c(1) * tau + c(2) * t2 + c(3) * t3 + c(4) * t4 + c(5) * t5;
  s.vel = c(1) + 2.0 * c(2) * tau + 3.0 * c(3) * t2 + 4.0 * c(4) * t3 + 5.0 * c(5) * t4;
  s.acc = 2.0 * c(2) + 6.0 * c(3) * tau + 12.0 * c(4) * t2 + 20.0 * c(5) * t3;
  s.jerk = 6.0 * c(3) + 24.0 * c(4) * tau + 60.0 * c(5) * t2;
  s.snap = 24.0 * c(4) + 120.0 * c(5) * tau;
  return s;
}

/// Adds dF/dC for a sample at local time tau given dF/d(pos, vel, acc, jerk).
void addSampleCoefficientGradient(const PenaltyGradient& g, int i, double tau,
                                  CoefficientMatrix* grad) {
  const double t2 = tau * tau, t3 = t2 * tau, t4 = t3 * tau, t5 = t4 * tau;
  auto row = [&](int k) { return grad->row(6 * i + k); };
  const Eigen::RowVector3d p = g.pos.transpose(), v = g.vel.transpose(), a = g.acc.transpose(),
                           j = g.jerk.transpose();
  row(0) += p;
  row(1) += p * tau + v;
  row(2) += p * t2 + 2.0 * v * tau + 2.0 * a;
  row(3) += p * t3 + 3.0 * v * t2 + 6.0 * a * tau + 6.0 * j;
  row(4) += p * t4 + 4.0 * v * t3 + 12.0 * a * t2 + 24.0 * j * tau;
  row(5) += p * t5 + 5.0 * v * t4 + 20.0 * a * t3 + 60.0 * j * t2;
}

/// H of the ellipsoid inflated by `margin` on every semi-axis; also its smallest semi-axis.
Eigen::Matrix3d inflatedShape(const Eigen::Matrix3d& shape, double margin) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(shape);
  const Eigen::Vector3d axes = eig.eigenvalues().cwiseMax(1e-12).cwiseSqrt().cwiseInverse();
  const Eigen::Vector3d inflated = (axes.array() + margin).matrix();
  return eig.eigenvectors() * inflated.cwiseProduct(inflated).cwiseInverse().asDiagonal() *
         eig.eigenvectors().transpose();
}

double pathLength(const core::PiecewisePolynomial& trajectory) {
  if (trajectory.empty()) return 0.0;
  const auto points =
      trajectory.sample(kLengthSamplesPerPiece * static_cast<int>(trajectory.pieces().size()));
  double length = 0.0;
  for (std::size_t k = 1; k < points.size(); ++k) length += (points[k] - points[k - 1]).norm();
  return length;
}

}  // namespace

const char* toString(RacingTermination t) {
  switch (t) {
    case RacingTermination::kConverged:
      return "converged";
    case RacingTermination::kMaxIterations:
      return "max_iterations";
    case RacingTermination::kFailed:
      return "failed";
    case RacingTermination::kInvalidProblem:
      return "invalid_problem";
    case RacingTermination::kInfeasible:
      return "infeasible";
  }
  return "unknown";
}

bool RacingOptions::isValid(std::string* why) const {
  if (pieces_per_segment < 1 || pieces_per_segment > 50)
    return fail(why, "pieces_per_segment must be in 1..50");
  if (samples_per_piece < 1 || samples_per_piece > 1000)
    return fail(why, "samples_per_piece must be in 1..1000");
  if (!(time_weight >= 0.0) || !std::isfinite(time_weight))
    return fail(why, "time_weight must be >= 0");
  for (double w : {soft_gate_weight, thrust_weight, body_rate_weight, gap_weight, obstacle_weight,
                   floor_weight})
    if (!(w >= 0.0) || !std::isfinite(w)) return fail(why, "penalty weights must be >= 0");
  if (gap_sample_range < 0) return fail(why, "gap_sample_range must be >= 0");
  if (!(obstacle_margin >= 0.0)) return fail(why, "obstacle_margin must be >= 0");
  if (!(speed_max >= 0.0)) return fail(why, "speed_max must be >= 0");
  if (!(floor_tolerance >= 0.0)) return fail(why, "floor_tolerance must be >= 0");
  if (!(limit_margin > 0.0 && limit_margin <= 1.0))
    return fail(why, "limit_margin must be in (0, 1]");
  if (!(initial_speed > 0.0)) return fail(why, "initial_speed must be > 0");
  if (initial_speed_factors.empty()) return fail(why, "initial_speed_factors must not be empty");
  for (double f : initial_speed_factors)
    if (!(f > 0.0)) return fail(why, "initial_speed_factors must be > 0");
  if (!(min_segment_time > 0.0)) return fail(why, "min_segment_time must be > 0");
  if (max_iterations < 1) return fail(why, "max_iterations must be >= 1");
  if (!(function_tolerance >= 0.0) || !(gradient_tolerance >= 0.0))
    return fail(why, "tolerances must be >= 0");
  if (validation_samples_per_piece < 1)
    return fail(why, "validation_samples_per_piece must be >= 1");
  if (!(limit_tolerance >= 0.0)) return fail(why, "limit_tolerance must be >= 0");
  if (!(jerk_continuity_weight >= 0.0) || !std::isfinite(jerk_continuity_weight))
    return fail(why, "jerk_continuity_weight must be >= 0");
  if (!(gate_margin >= 0.0) || !std::isfinite(gate_margin))
    return fail(why, "gate_margin must be >= 0");
  if (!(max_detour_factor == 0.0 || max_detour_factor >= 1.0) || !std::isfinite(max_detour_factor))
    return fail(why, "max_detour_factor must be 0 (off) or >= 1");
  return true;
}

RacingOptions RacingOptions::globalDefaults() {
  // One trajectory through every gate from rest: finer sampling, the validated limits nearly
  // reached (limit_margin 0.97), rho = 1e6 for a time-optimal lap, converged to 1e-10.
  RacingOptions o;
  o.pieces_per_segment = 3;
  o.samples_per_piece = 12;
  o.limit_margin = 0.97;
  o.time_weight = 1.0e6;
  o.initial_speed = 10.0;
  o.max_iterations = 1000;
  o.function_tolerance = 1.0e-10;
  return o;
}

double straightLineLength(const RacingProblem& problem) {
  double length = 0.0;
  Eigen::Vector3d from = problem.start.col(0);
  for (const GateTarget& g : problem.gates) {
    if (!g.center) continue;
    const Eigen::Vector3d to = g.center->position(problem.start_time);
    length += (to - from).norm();
    from = to;
  }
  return length;
}

double straightLineTimeBound(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                             const RacingOptions& options) {
  const double length = straightLineLength(problem);
  const double a_thrust = quadrotor.thrust_max / quadrotor.mass;
  const double a_horizontal =
      std::sqrt(std::max(0.0, a_thrust * a_thrust - quadrotor.gravity * quadrotor.gravity));
  const double bang_bang = a_horizontal > 0.0 ? 2.0 * std::sqrt(length / a_horizontal) : 0.0;
  return std::max(length / options.initial_speed, bang_bang);
}

// ------------------------------------------------------------------------------- RacingCost

double RacingCost::durationFromParameter(double tau, double* dT_dtau) {
  // T = exp(tau): scale-free steps for segments of very different lengths.
  const double duration = std::exp(std::min(tau, kMaxLogDuration));
  if (dT_dtau) *dT_dtau = tau < kMaxLogDuration ? duration : 0.0;
  return duration;
}

double RacingCost::parameterFromDuration(double duration) { return std::log(duration); }

RacingCost::RacingCost(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                       const RacingOptions& options)
    : problem_(problem), quadrotor_(quadrotor), options_(options) {
  num_segments_ = static_cast<int>(problem.gates.size());
  pieces_ = options.pieces_per_segment;
  num_junction_states_ = num_segments_ - 1 + (options.free_tail ? 1 : 0);
  num_parameters_ =
      3 * (pieces_ - 1) * num_segments_ + num_segments_ + 6 * num_junction_states_ +
      (options.gate_constraint == GateConstraintMode::kSoft ? 3 * num_segments_ : 0) +
      (options.gate_constraint == GateConstraintMode::kOpening ? 2 * num_segments_ : 0);
  flatness_.reset(quadrotor);

  // Penalty terms: limits tightened by limit_margin.
  ThrustPenaltyOptions thrust = ThrustPenaltyOptions::fromQuadrotor(quadrotor);
  const double band = (1.0 - options.limit_margin) * quadrotor.thrust_max;
  thrust.thrust_max = quadrotor.thrust_max - band;
  thrust.thrust_min =
      std::min(quadrotor.thrust_min + band, 0.5 * (thrust.thrust_max + quadrotor.thrust_min));
  thrust.weight = options.thrust_weight;
  terms_.push_back(std::make_unique<ThrustPenalty>(thrust));
  BodyRatePenaltyOptions rate = BodyRatePenaltyOptions::fromQuadrotor(quadrotor);
  rate.body_rate_max = quadrotor.body_rate_max * options.limit_margin;
  rate.weight = options.body_rate_weight;
  terms_.push_back(std::make_unique<BodyRatePenalty>(rate));
  for (int n = 0; n < num_segments_; ++n) {
    if (!problem.gates[n].attitude) continue;
    auto gap = GapTiltPenaltyOptions::fromGateAttitude(*problem.gates[n].attitude, n + 1,
                                                       options.gap_sample_range);
    gap.weight = options.gap_weight;
    terms_.push_back(std::make_unique<GapTiltPenalty>(gap));
  }
  for (const auto& obstacle : problem.obstacles) {
    EllipsoidObstaclePenaltyOptions o;
    o.motion = obstacle.motion;
    o.shape = inflatedShape(obstacle.shape, options.obstacle_margin);
    o.threshold = 1.0;
    o.weight = options.obstacle_weight;
    terms_.push_back(std::make_unique<EllipsoidObstaclePenalty>(o));
  }
  if (std::isfinite(options.floor_height)) {
    FloorPenaltyOptions floor;
    floor.height = options.floor_height;
    floor.weight = options.floor_weight;
    terms_.push_back(std::make_unique<FloorPenalty>(floor));
  }
  if (options.speed_max > 0.0) {
    SpeedPenaltyOptions s;
    s.speed_max = options.speed_max;
    terms_.push_back(std::make_unique<SpeedPenalty>(s));
  }
  std::vector<const PenaltyTerm*> term_ptrs;
  for (auto& t : terms_) {
    term_ptrs.push_back(t.get());
  }
  accumulator_.setTerms(term_ptrs);

  minco_.resize(num_segments_);
  for (auto& m : minco_) m.reset(pieces_);
  grad_coeffs_.assign(num_segments_, CoefficientMatrix::Zero(6 * pieces_, 3));
  minco_grad_.resize(num_segments_);
  durations_.assign(num_segments_, 0.0);
  gate_times_.assign(num_segments_, 0.0);
  partial_durations_.assign(num_segments_, 0.0);
  time_shift_grad_.assign(num_segments_, 0.0);
  gate_points_.assign(num_segments_, Eigen::Vector3d::Zero());
  gate_velocities_.assign(num_segments_, Eigen::Vector3d::Zero());
  duration_slopes_.assign(num_segments_, 0.0);
  duration_grad_.assign(num_segments_, 0.0);
  soft_residuals_.assign(num_segments_, Eigen::Vector3d::Zero());
  opening_jacobians_.assign(num_segments_, Eigen::Matrix<double, 3, 2>::Zero());
}

double RacingCost::gateMargin(int /*n*/) const { return options_.gate_margin; }

std::vector<double> RacingCost::pack(const RacingSolution& s) const {
  std::vector<double> x(num_parameters_, 0.0);
  for (int n = 0; n < num_segments_; ++n) {
    for (int i = 0; i < pieces_ - 1; ++i)
      for (int k = 0; k < 3; ++k) x[waypointOffset(n) + 3 * i + k] = s.waypoints[n](k, i);
    x[durationOffset() + n] = parameterFromDuration(s.durations[n]);
  }
  for (int n = 0; n < num_junction_states_; ++n) {
    for (int k = 0; k < 3; ++k) {
      x[junctionOffset() + 6 * n + k] = s.velocities[n][k] / kVelocityScale;
      x[junctionOffset() + 6 * n + 3 + k] = s.accelerations[n][k] / kAccelerationScale;
    }
  }
  if (options_.gate_constraint == GateConstraintMode::kSoft)
    for (int n = 0; n < num_segments_; ++n)
      for (int k = 0; k < 3; ++k) x[softGateOffset() + 3 * n + k] = s.gate_points[n][k];
  if (options_.gate_constraint == GateConstraintMode::kOpening)
    for (int n = 0; n < num_segments_; ++n) {
      const Eigen::Vector2d offset =
          n < static_cast<int>(s.gate_offsets.size()) ? s.gate_offsets[n] : Eigen::Vector2d::Zero();
      const Eigen::Vector2d xi = openingParameter(problem_.gates[n].opening, gateMargin(n), offset);
      x[openingParamOffset() + 2 * n] = xi.x();
      x[openingParamOffset() + 2 * n + 1] = xi.y();
    }
  return x;
}

RacingSolution RacingCost::unpack(const double* x) const {
  RacingSolution s;
  for (int n = 0; n < num_segments_; ++n) {
    Eigen::Matrix3Xd q(3, pieces_ - 1);
    for (int i = 0; i < pieces_ - 1; ++i)
      for (int k = 0; k < 3; ++k) q(k, i) = x[waypointOffset(n) + 3 * i + k];
    s.waypoints.push_back(q);
    s.durations.push_back(durationFromParameter(x[durationOffset() + n]));
  }
  for (int n = 0; n < num_segments_; ++n) {
    if (n < num_junction_states_) {
      s.velocities.emplace_back(kVelocityScale *
                                Eigen::Map<const Eigen::Vector3d>(x + junctionOffset() + 6 * n));
      s.accelerations.emplace_back(
          kAccelerationScale * Eigen::Map<const Eigen::Vector3d>(x + junctionOffset() + 6 * n + 3));
    } else {
      s.velocities.push_back(Eigen::Vector3d::Zero());
      s.accelerations.push_back(Eigen::Vector3d::Zero());
    }
    if (options_.gate_constraint == GateConstraintMode::kSoft)
      s.gate_points.emplace_back(Eigen::Map<const Eigen::Vector3d>(x + softGateOffset() + 3 * n));
    if (options_.gate_constraint == GateConstraintMode::kOpening)
      s.gate_offsets.push_back(
          openingOffset(problem_.gates[n].opening, gateMargin(n),
                        Eigen::Map<const Eigen::Vector2d>(x + openingParamOffset() + 2 * n)));
  }
  return s;
}

bool RacingCost::evaluate(const double* x, double* cost, double* gradient) {
  const int N = num_segments_, M = pieces_;
  const bool soft = options_.gate_constraint == GateConstraintMode::kSoft;
  const bool opening = options_.gate_constraint == GateConstraintMode::kOpening;
  std::vector<double>& dT_dtau = duration_slopes_;
  double t = problem_.start_time;
  for (int n = 0; n < N; ++n) {
    durations_[n] = durationFromParameter(x[durationOffset() + n], &dT_dtau[n]);
    if (!std::isfinite(durations_[n]) || !(durations_[n] > 0.0)) return false;
    t += durations_[n];
    gate_times_[n] = t;
    const core::KinematicState g = problem_.gates[n].center->evaluate(t);
    gate_velocities_[n] = g.velocity;
    gate_points_[n] =
        soft ? Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(x + softGateOffset() + 3 * n))
             : g.position;
    if (opening) {
      // Crossing point c(t_n) + U d(xi_n): the opening is rigid with the centre (gate attitude
      // static), so d(point)/dt_n = c'(t_n) as for the centre constraint.
      const GateOpening& o = problem_.gates[n].opening;
      Eigen::Matrix2d dd_dxi;
      const Eigen::Vector2d d = openingOffset(
          o, gateMargin(n), Eigen::Map<const Eigen::Vector2d>(x + openingParamOffset() + 2 * n),
          &dd_dxi);
      gate_points_[n] += o.axes() * d;
      opening_jacobians_[n] = o.axes() * dd_dxi;
    }
  }
  auto junctionVel = [&](int n) -> Eigen::Vector3d {
    return n < num_junction_states_
               ? Eigen::Vector3d(kVelocityScale *
                                 Eigen::Map<const Eigen::Vector3d>(x + junctionOffset() + 6 * n))
               : Eigen::Vector3d::Zero();
  };
  auto junctionAcc = [&](int n) -> Eigen::Vector3d {
    return n < num_junction_states_
               ? Eigen::Vector3d(kAccelerationScale * Eigen::Map<const Eigen::Vector3d>(
                                                          x + junctionOffset() + 6 * n + 3))
               : Eigen::Vector3d::Zero();
  };

  // MINCO per segment, energy and time cost.
  energy_ = 0.0;
  time_cost_ = 0.0;
  soft_gate_cost_ = 0.0;
  accumulator_.clear();
  BoundaryState head = problem_.start;
  for (int n = 0; n < N; ++n) {
    BoundaryState tail;
    tail << gate_points_[n], junctionVel(n), junctionAcc(n);
    const Eigen::Map<const Eigen::Matrix3Xd> q(x + waypointOffset(n), 3, M - 1);
    if (!minco_[n].setParameters(head, tail, q, durations_[n])) return false;
    energy_ += minco_[n].energy();
    time_cost_ += options_.time_weight * durations_[n];
    head = tail;
    grad_coeffs_[n].setZero();
    partial_durations_[n] = options_.time_weight;
    time_shift_grad_[n] = 0.0;
    minco_[n].addEnergyPartials(&grad_coeffs_[n], &partial_durations_[n]);
  }

  // Penalties at kappa + 1 constraint points per segment (paper Eq. inequality_cost).
  const int K = options_.samples_per_piece;
  const int kappa = M * K;
  PenaltySample sample;
  PenaltyGradient g;
  double segment_start = problem_.start_time;
  for (int n = 0; n < N; ++n) {
    const double h = durations_[n] / M;
    const CoefficientMatrix& C = minco_[n].coefficients();
    sample.segment = n;
    sample.samples_in_segment = kappa;
    for (int j = 0; j <= kappa; ++j) {
      const int i = std::min(j / K, M - 1);
      const double step = static_cast<double>(j - i * K) / K;  // in pieces
      const double tau = step * h;
      const PieceState s = evaluatePiece(C, i, tau);
      sample.t = segment_start + durations_[n] * j / kappa;
      sample.pos = s.pos;
      sample.vel = s.vel;
      sample.acc = s.acc;
      sample.jerk = s.jerk;
      sample.index = j;
      flatness_.forward(s.vel, s.acc, s.jerk, 0.0, 0.0, &sample.flat.thrust, &sample.flat.quat,
                        &sample.flat.omega);
      // Yaw-free body rate: the penalty sees z_b' (|z_b'| = tilt rate), so its omega gradient
      // is d/d(z_b') and goes back through that input of the map.
      if (options_.yaw_free_body_rate) sample.flat.omega = flatness_.bodyZRate();
      const double weight = trapezoidWeight(j, kappa);
      const double factor = weight * durations_[n] / kappa;
      g.setZero();
      const double unscaled = accumulator_.accumulate(sample, factor, gradient ? &g : nullptr);
      if (!std::isfinite(unscaled)) return false;
      if (!gradient || unscaled == 0.0) continue;
      if (options_.yaw_free_body_rate) {
        Eigen::Vector3d g_vel, g_acc, g_jerk;
        flatness_.backward(g.thrust, g.quat, Eigen::Vector3d::Zero(), g.omega, &g_vel, &g_acc,
                           &g_jerk, nullptr, nullptr);
        g.vel += g_vel;
        g.acc += g_acc;
        g.jerk += g_jerk;
      } else {
        backpropagateFlatOutputs(flatness_, &g);
      }
      addSampleCoefficientGradient(g, i, tau, &grad_coeffs_[n]);
      // tau = step T_n / M with C fixed; factor = w T_n / kappa; t = t_{n-1} + T_n j / kappa.
      partial_durations_[n] +=
          (g.pos.dot(s.vel) + g.vel.dot(s.acc) + g.acc.dot(s.jerk) + g.jerk.dot(s.snap)) * step /
              M +
          unscaled * weight / kappa + g.t * j / kappa;
      time_shift_grad_[n] += g.t;  // d t / d T_k = 1 for every earlier segment k < n
    }
    segment_start += durations_[n];
  }

  // Jerk continuity at gates: lambda_j |j_n(T_n) - j_{n+1}(0)|^2.
  jerk_cost_ = 0.0;
  if (options_.jerk_continuity_weight > 0.0) {
    for (int n = 0; n + 1 < N; ++n) {
      const double h = durations_[n] / M;
      const PieceState left = evaluatePiece(minco_[n].coefficients(), M - 1, h);
      const Eigen::Vector3d right_jerk = 6.0 * minco_[n + 1].coefficients().row(3).transpose();
      const Eigen::Vector3d jump = left.jerk - right_jerk;
      jerk_cost_ += options_.jerk_continuity_weight * jump.squaredNorm();
      if (!gradient) continue;
      PenaltyGradient gj;
      gj.setZero();
      gj.jerk = 2.0 * options_.jerk_continuity_weight * jump;
      addSampleCoefficientGradient(gj, M - 1, h, &grad_coeffs_[n]);
      grad_coeffs_[n + 1].row(3) -= 6.0 * gj.jerk.transpose();
      partial_durations_[n] += gj.jerk.dot(left.snap) / M;  // tau = T_n / M at the end
    }
  }
  double total = energy_ + time_cost_ + accumulator_.total() + jerk_cost_;
  // Soft gates: lambda |sigma(t_n) - g_n(t_n)|^2.
  std::vector<Eigen::Vector3d>& soft_residual = soft_residuals_;
  if (soft) {
    for (int n = 0; n < N; ++n) {
      soft_residual[n] = gate_points_[n] - problem_.gates[n].center->position(gate_times_[n]);
      soft_gate_cost_ += options_.soft_gate_weight * soft_residual[n].squaredNorm();
    }
    total += soft_gate_cost_;
  }
  if (!std::isfinite(total)) return false;
  *cost = total;
  if (!gradient) return true;

  // Back through MINCO, then assemble the flat gradient.
  std::fill(gradient, gradient + num_parameters_, 0.0);
  for (int n = 0; n < N; ++n)
    minco_[n].propagateGradient(grad_coeffs_[n], partial_durations_[n], &minco_grad_[n]);
  std::vector<double>& dT = duration_grad_;
  std::fill(dT.begin(), dT.end(), 0.0);
  double shift = 0.0;  // sum over later segments of their explicit-time gradient
  for (int n = N - 1; n >= 0; --n) {
    dT[n] += minco_grad_[n].durations[0] + shift;
    shift += time_shift_grad_[n];
  }
  for (int n = 0; n < N; ++n) {
    const MincoGradient& mg = minco_grad_[n];
    for (int i = 0; i < M - 1; ++i)
      for (int k = 0; k < 3; ++k) gradient[waypointOffset(n) + 3 * i + k] = mg.waypoints(k, i);
    Eigen::Vector3d d_vel = mg.tail.col(1), d_acc = mg.tail.col(2), d_pos = mg.tail.col(0);
    if (n + 1 < N) {
      d_vel += minco_grad_[n + 1].head.col(1);
      d_acc += minco_grad_[n + 1].head.col(2);
      d_pos += minco_grad_[n + 1].head.col(0);
    }
    if (n < num_junction_states_) {
      for (int k = 0; k < 3; ++k) {
        gradient[junctionOffset() + 6 * n + k] = d_vel[k] * kVelocityScale;
        gradient[junctionOffset() + 6 * n + 3 + k] = d_acc[k] * kAccelerationScale;
      }
    }
    // End position of segment n: hard -> g_n(t_n) moves with every T_k, k <= n (paper §IV-C);
    // soft -> free variable plus lambda |p - g_n(t_n)|^2.
    double d_gate_time = 0.0;
    if (soft) {
      const Eigen::Vector3d d_residual = 2.0 * options_.soft_gate_weight * soft_residual[n];
      for (int k = 0; k < 3; ++k) gradient[softGateOffset() + 3 * n + k] = d_pos[k] + d_residual[k];
      d_gate_time = -d_residual.dot(gate_velocities_[n]);
    } else {
      d_gate_time = d_pos.dot(gate_velocities_[n]);
      if (opening) {
        const Eigen::Vector2d d_xi = opening_jacobians_[n].transpose() * d_pos;
        gradient[openingParamOffset() + 2 * n] = d_xi.x();
        gradient[openingParamOffset() + 2 * n + 1] = d_xi.y();
      }
    }
    for (int k = 0; k <= n; ++k) dT[k] += d_gate_time;
  }
  for (int n = 0; n < N; ++n) gradient[durationOffset() + n] = dT[n] * dT_dtau[n];
  for (int a = 0; a < num_parameters_; ++a)
    if (!std::isfinite(gradient[a])) return false;
  return true;
}

core::PiecewisePolynomial RacingCost::trajectory() const {
  std::vector<core::PolynomialPiece> pieces;
  for (const auto& m : minco_) {
    const core::PiecewisePolynomial seg = m.trajectory();
    pieces.insert(pieces.end(), seg.pieces().begin(), seg.pieces().end());
  }
  return core::PiecewisePolynomial(problem_.start_time, std::move(pieces));
}

void RacingCost::fillBreakdown(RacingSummary* summary) const {
  summary->energy = energy_;
  summary->time_cost = time_cost_;
  summary->soft_gate_cost = soft_gate_cost_;
  summary->jerk_continuity_cost = jerk_cost_;
  summary->penalty_costs.clear();
  for (std::size_t i = 0; i < accumulator_.terms().size(); ++i)
    summary->penalty_costs.emplace_back(accumulator_.terms()[i]->name(), accumulator_.costs()[i]);
  summary->gate_times = gate_times_;
  summary->total_time = 0.0;
  for (double d : durations_) summary->total_time += d;
}

// --------------------------------------------------------------------------- initial guess

RacingSolution initialGuess(const RacingProblem& problem, const RacingOptions& options) {
  const int N = static_cast<int>(problem.gates.size());
  const int M = options.pieces_per_segment;
  RacingSolution s;
  Eigen::Vector3d from = problem.start.col(0);
  double t = problem.start_time;
  std::vector<Eigen::Vector3d> points;
  for (int n = 0; n < N; ++n) {
    // Fixed-point on the arrival time so that moving gates are aimed at where they will be.
    double duration = options.min_segment_time;
    Eigen::Vector3d to = problem.gates[n].center->position(t + duration);
    for (int it = 0; it < 3; ++it) {
      duration = std::max(options.min_segment_time, (to - from).norm() / options.initial_speed);
      to = problem.gates[n].center->position(t + duration);
    }
    Eigen::Matrix3Xd q(3, M - 1);
    for (int i = 1; i < M; ++i) q.col(i - 1) = from + (to - from) * static_cast<double>(i) / M;
    s.durations.push_back(duration);
    s.waypoints.push_back(q);
    points.push_back(to);
    from = to;
    t += duration;
  }
  for (int n = 0; n < N; ++n) {
    const Eigen::Vector3d prev = n == 0 ? Eigen::Vector3d(problem.start.col(0)) : points[n - 1];
    Eigen::Vector3d dir = problem.gates[n].normal;
    const Eigen::Vector3d travel = points[n] - prev;
    if (dir.dot(travel) < 0.0) dir = -dir;
    if (!(dir.norm() > 0.5)) dir = travel.normalized();
    s.velocities.push_back(options.initial_speed * dir.normalized());
    s.accelerations.push_back(Eigen::Vector3d::Zero());
    s.gate_points.push_back(points[n]);
    s.gate_offsets.push_back(Eigen::Vector2d::Zero());
  }
  return s;
}

// ------------------------------------------------------------------------ RacingOptimizer

namespace {

constexpr int kMaxGuessSlowdowns = 12;
constexpr double kGuessSlowdown = 1.3;
constexpr int kMaxRestarts = 8;
constexpr double kCoincident = 1e-6;  // m

class CeresObjective final : public ceres::FirstOrderFunction {
 public:
  explicit CeresObjective(RacingCost* cost) : cost_(cost) {}
  bool Evaluate(const double* x, double* value, double* gradient) const override {
    ++evaluations;
    return cost_->evaluate(x, value, gradient);
  }
  int NumParameters() const override { return cost_->numParameters(); }
  mutable int evaluations = 0;

 private:
  RacingCost* cost_;
};

}  // namespace

RacingOptimizer::RacingOptimizer(const core::QuadrotorParams& quadrotor,
                                 const RacingOptions& options)
    : quadrotor_(quadrotor), options_(options) {}

RacingResult RacingOptimizer::solve(const RacingProblem& problem,
                                    const RacingSolution* warm_start) const {
  const auto t_begin = std::chrono::steady_clock::now();
  RacingResult result;
  RacingSummary& summary = result.summary;
  auto finish = [&]() -> RacingResult& {
    summary.compute_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_begin)
            .count();
    return result;
  };
  std::string why;
  if (!options_.isValid(&why)) {
    summary.termination = RacingTermination::kInvalidProblem;
    summary.message = "options: " + why;
    return finish();
  }
  // The floor is never above where the plan has to be: it drops to floor_tolerance below the
  // start or the lowest gate target (a prior map can put a gate lower than the floor, and a
  // plan that must cross it would otherwise always be rejected).
  if (std::isfinite(options_.floor_height)) {
    double lowest = problem.start(2, 0);
    for (const GateTarget& gate : problem.gates)
      if (gate.center) lowest = std::min(lowest, gate.center->position(problem.start_time).z());
    const double highest_floor = lowest - options_.floor_tolerance;
    if (std::isfinite(highest_floor) && options_.floor_height > highest_floor) {
      RacingOptions lowered = options_;
      lowered.floor_height = highest_floor;
      return RacingOptimizer(quadrotor_, lowered).solve(problem, warm_start);
    }
  }
  if (!quadrotor_.isValid(&why)) {
    summary.termination = RacingTermination::kInvalidProblem;
    summary.message = "quadrotor: " + why;
    return finish();
  }
  if (problem.gates.empty() || !problem.start.allFinite() || !std::isfinite(problem.start_time)) {
    summary.termination = RacingTermination::kInvalidProblem;
    summary.message = problem.gates.empty() ? "no gates ahead" : "start state is not finite";
    return finish();
  }
  for (const auto& g : problem.gates) {
    if (!g.center) {
      summary.termination = RacingTermination::kInvalidProblem;
      summary.message = "gate without a position function";
      return finish();
    }
  }
  // Consecutive targets at one place (both static) would need a zero-length segment.
  for (std::size_t n = 0; n < problem.gates.size(); ++n) {
    const core::TimeFunction& a = *problem.gates[n].center;
    const bool a_static = dynamic_cast<const core::StaticMotion*>(&a) != nullptr;
    const Eigen::Vector3d from = n == 0 ? Eigen::Vector3d(problem.start.col(0))
                                        : problem.gates[n - 1].center->position(problem.start_time);
    const bool prev_static = n == 0 || dynamic_cast<const core::StaticMotion*>(
                                           problem.gates[n - 1].center.get()) != nullptr;
    if (a_static && prev_static && (a.position(problem.start_time) - from).norm() < kCoincident) {
      summary.termination = RacingTermination::kInfeasible;
      summary.message = "target " + std::to_string(n) + " coincides with " +
                        (n == 0 ? std::string("the start") : "target " + std::to_string(n - 1));
      return finish();
    }
  }
  // A quadrotor that cannot hover cannot fly any trajectory within its limits.
  if (quadrotor_.thrust_max <= quadrotor_.mass * quadrotor_.gravity) {
    summary.termination = RacingTermination::kInfeasible;
    std::ostringstream out;
    out << "thrust_max " << quadrotor_.thrust_max << " N cannot hover " << quadrotor_.mass
        << " kg (needs " << quadrotor_.mass * quadrotor_.gravity << " N)";
    summary.message = out.str();
    return finish();
  }

  if (!warm_start && options_.initial_speed_factors.size() > 1) {
    // Multi-start over the initial time allocation: moving gates make the cost multimodal in
    // the crossing times; keep the best usable result (else the lowest cost).
    RacingResult best;
    bool have = false;
    for (double factor : options_.initial_speed_factors) {
      RacingOptions single = options_;
      single.initial_speed = options_.initial_speed * factor;
      single.initial_speed_factors = {1.0};
      RacingResult r = RacingOptimizer(quadrotor_, single).solve(problem);
      const bool better =
          !have || (r.summary.usable && !best.summary.usable) ||
          (r.summary.usable == best.summary.usable && r.summary.cost < best.summary.cost);
      summary.iterations += r.summary.iterations;
      summary.evaluations += r.summary.evaluations;
      if (better) {
        best = std::move(r);
        have = true;
      }
    }
    best.summary.iterations = summary.iterations;
    best.summary.evaluations = summary.evaluations;
    result = std::move(best);
    return finish();
  }

  RacingCost cost(problem, quadrotor_, options_);
  RacingSolution guess = warm_start ? *warm_start : initialGuess(problem, options_);
  const bool guess_ok = static_cast<int>(guess.durations.size()) == cost.numSegments() &&
                        static_cast<int>(guess.waypoints.size()) == cost.numSegments() &&
                        guess.waypoints[0].cols() == options_.pieces_per_segment - 1;
  if (!guess_ok) guess = initialGuess(problem, options_);
  if (options_.gate_constraint == GateConstraintMode::kSoft &&
      guess.gate_points.size() != problem.gates.size())
    guess.gate_points = initialGuess(problem, options_).gate_points;
  if (guess.gate_offsets.size() != problem.gates.size())
    guess.gate_offsets.assign(problem.gates.size(), Eigen::Vector2d::Zero());
  // Slow the guess down until the penalties no longer dominate: cubic penalties of a far
  // infeasible start give gradients that no line search can use.
  for (int k = 0; k < kMaxGuessSlowdowns; ++k) {
    std::vector<double> probe = cost.pack(guess);
    double probe_cost = 0.0;
    RacingSummary breakdown;
    const bool ok = cost.evaluate(probe.data(), &probe_cost, nullptr);
    cost.fillBreakdown(&breakdown);
    double penalties = 0.0;
    for (const auto& term : breakdown.penalty_costs) penalties += term.second;
    if (ok && penalties <= breakdown.energy + breakdown.time_cost) break;
    for (auto& d : guess.durations) d *= kGuessSlowdown;
    for (auto& v : guess.velocities) v /= kGuessSlowdown;
    for (auto& a : guess.accelerations) a /= kGuessSlowdown * kGuessSlowdown;
  }
  std::vector<double> x = cost.pack(guess);
  double initial_cost = 0.0;
  if (!cost.evaluate(x.data(), &initial_cost, nullptr)) {
    // Fall back to the plain initial guess once.
    guess = initialGuess(problem, options_);
    x = cost.pack(guess);
    if (!cost.evaluate(x.data(), &initial_cost, nullptr)) {
      summary.termination = RacingTermination::kFailed;
      summary.message = "the initial guess gives a non-finite cost";
      return finish();
    }
  }

  auto* objective = new CeresObjective(&cost);
  ceres::GradientProblem gradient_problem(objective);  // takes ownership
  ceres::GradientProblemSolver::Options solver_options;
  solver_options.line_search_direction_type = ceres::LBFGS;
  solver_options.max_num_iterations = options_.max_iterations;
  solver_options.function_tolerance = options_.function_tolerance;
  solver_options.gradient_tolerance = options_.gradient_tolerance;
  solver_options.parameter_tolerance = 1e-10;
  solver_options.logging_type = ceres::SILENT;
  ceres::GradientProblemSolver::Summary ceres_summary;
  // L-BFGS can stall on a tiny line-search step where the penalties switch on; restarting
  // drops the stale curvature pairs. Restarts share the iteration budget.
  int iterations_left = options_.max_iterations;
  for (int restart = 0; restart <= kMaxRestarts && iterations_left > 0; ++restart) {
    solver_options.max_num_iterations = iterations_left;
    const double cost_before = ceres_summary.final_cost;
    ceres::Solve(solver_options, gradient_problem, x.data(), &ceres_summary);
    const int used = std::max(1, static_cast<int>(ceres_summary.iterations.size()) - 1);
    iterations_left -= used;
    summary.iterations += used;
    const bool stalled = ceres_summary.termination_type == ceres::CONVERGENCE &&
                         ceres_summary.message.find("Parameter tolerance") != std::string::npos;
    if (!stalled || (restart > 0 && ceres_summary.final_cost >= cost_before)) break;
  }

  summary.evaluations = objective->evaluations;
  double final_cost = 0.0;
  const bool finite = cost.evaluate(x.data(), &final_cost, nullptr);
  summary.cost = final_cost;
  if (!finite) {
    summary.termination = RacingTermination::kFailed;
    summary.message = "solver ended at a non-finite cost";
    return finish();
  }
  if (ceres_summary.termination_type == ceres::CONVERGENCE) {
    summary.termination = RacingTermination::kConverged;
  } else if (ceres_summary.termination_type == ceres::NO_CONVERGENCE) {
    summary.termination = RacingTermination::kMaxIterations;
  } else {
    summary.termination = RacingTermination::kFailed;
  }
  cost.fillBreakdown(&summary);
  result.solution = cost.unpack(x.data());
  result.trajectory = cost.trajectory();

  // Dense validation: gates, limits, finiteness. Only a validated result is usable.
  for (std::size_t n = 0; n < problem.gates.size(); ++n) {
    const double tn = summary.gate_times[n];
    const Eigen::Vector3d miss =
        result.trajectory.position(tn) - problem.gates[n].center->position(tn);
    if (options_.gate_constraint == GateConstraintMode::kOpening) {
      // Off the gate plane plus outside the usable opening.
      const GateOpening& o = problem.gates[n].opening;
      const Eigen::Vector2d in_plane = o.axes().transpose() * miss;
      const double off_plane = (miss - o.axes() * in_plane).norm();
      summary.gate_errors.push_back(
          std::hypot(off_plane, openingExcess(o, options_.gate_margin, in_plane)));
      summary.gate_offsets.push_back(in_plane.norm());
    } else {
      summary.gate_errors.push_back(miss.norm());
      summary.gate_offsets.push_back(0.0);
    }
  }
  summary.stats =
      checkTrajectory(result.trajectory, quadrotor_, options_.validation_samples_per_piece,
                      problem.obstacles, options_.yaw_free_body_rate);
  std::ostringstream message;
  message << toString(summary.termination) << " (" << ceres_summary.message << ")";
  bool usable = summary.termination != RacingTermination::kFailed;
  std::string limit_reason;
  if (!withinLimits(summary.stats, quadrotor_, options_.limit_tolerance, &limit_reason)) {
    usable = false;
    message << "; limits violated: " << limit_reason;
  }
  if (options_.gate_constraint != GateConstraintMode::kSoft) {
    for (double e : summary.gate_errors)
      if (!(e <= options_.gate_tolerance)) {
        usable = false;
        message << "; gate missed by " << e << " m";
        break;
      }
  }
  if (!problem.obstacles.empty() && !(summary.stats.min_obstacle_clearance >= 0.0)) {
    usable = false;
    message << "; obstacle clearance " << summary.stats.min_obstacle_clearance << " m";
  }
  if (std::isfinite(options_.floor_height) &&
      !(summary.stats.min_height >= options_.floor_height - options_.floor_tolerance)) {
    usable = false;
    message << "; " << summary.stats.min_height << " m above the ground, below floor_height "
            << options_.floor_height << " - " << options_.floor_tolerance;
  }
  // Body-rate jumps at gates: the same state with the jerk of either side.
  {
    FlatnessMap map(quadrotor_);
    const auto& pieces = result.trajectory.pieces();
    const int M = options_.pieces_per_segment;
    for (std::size_t n = 0; n + 1 < problem.gates.size(); ++n) {
      const core::PolynomialPiece& before = pieces[(n + 1) * M - 1];
      const core::PolynomialPiece& after = pieces[(n + 1) * M];
      const double t = summary.gate_times[n];
      const Eigen::Vector3d v = result.trajectory.velocity(t),
                            a = result.trajectory.acceleration(t);
      Eigen::Vector3d rate[2];
      const core::PolynomialPiece* sides[2] = {&before, &after};
      for (int k = 0; k < 2; ++k) {
        const double tau = k == 0 ? before.duration : 0.0;
        Eigen::Vector3d jerk = Eigen::Vector3d::Zero();
        const auto& c = sides[k]->coeffs;
        for (int d = 3; d < c.cols(); ++d)
          jerk += d * (d - 1) * (d - 2) * std::pow(tau, d - 3) * c.col(d);
        double thrust;
        Eigen::Vector4d quat;
        Eigen::Vector3d omega;
        map.forward(v, a, jerk, 0.0, 0.0, &thrust, &quat, &omega);
        rate[k] = options_.yaw_free_body_rate ? map.bodyZRate() : omega;
      }
      summary.gate_body_rate_jumps.push_back((rate[1] - rate[0]).norm());
      summary.max_gate_body_rate_jump =
          std::max(summary.max_gate_body_rate_jump, summary.gate_body_rate_jumps.back());
    }
  }
  // Quality guard: a detour or a crawl is not a racing plan even when it is feasible.
  summary.straight_line_length = straightLineLength(problem);
  summary.path_length = pathLength(result.trajectory);
  if (options_.max_detour_factor > 0.0) {
    // Allowance for one half turn per target at the larger of the start speed and
    // initial_speed (a turn of radius v^2 / a: length pi v^2 / a, time pi v / a), so that a
    // gate behind the drone or stacked gates flown in opposite directions are not "detours".
    const double a_thrust = quadrotor_.thrust_max / quadrotor_.mass;
    const double a_turn =
        std::sqrt(std::max(1e-9, a_thrust * a_thrust - quadrotor_.gravity * quadrotor_.gravity));
    const double v_ref = std::max(problem.start.col(1).norm(), options_.initial_speed);
    const double turns = static_cast<double>(problem.gates.size());
    const double length_bound = options_.max_detour_factor * summary.straight_line_length +
                                turns * M_PI * v_ref * v_ref / a_turn;
    const double time_bound =
        options_.max_detour_factor * straightLineTimeBound(problem, quadrotor_, options_) +
        turns * M_PI * v_ref / a_turn;
    if (summary.path_length > length_bound) {
      usable = false;
      message << "; detour: path " << summary.path_length << " m > bound " << length_bound << " m ("
              << options_.max_detour_factor << " x straight line " << summary.straight_line_length
              << " m + turns)";
    }
    if (summary.total_time > time_bound) {
      usable = false;
      message << "; crawl: " << summary.total_time << " s > bound " << time_bound << " s";
    }
  }
  if (!usable && summary.termination != RacingTermination::kFailed)
    summary.termination = RacingTermination::kInfeasible;
  summary.usable = usable;
  summary.message = message.str();
  return finish();
}

}  // namespace racer::planning
