#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "racer/planning/racing_optimizer.h"

// The racing cost of paper §IV (eq. 12-16): time-uniform MINCO segments through the gates,
// penalties sampled per piece, and the chain rule to waypoints, durations and free tails.

namespace racer::planning {
namespace {

constexpr double kMaxLogDuration = 9.0;  // exp(9) ~ 8100 s: beyond any race segment
// Junction velocities and accelerations are optimised in these units so that all variables
// have similar magnitudes (m, log s, ~10 m/s, ~10 m/s^2).
constexpr double kVelocityScale = 10.0;
constexpr double kAccelerationScale = 10.0;
// Doubles kept free before and after a thread's journal: a cache line (64 bytes) each side, so
// no other thread's data shares the lines written for every point.
constexpr std::size_t kJournalPadding = 8;

struct PieceState {
  Eigen::Vector3d pos, vel, acc, jerk, snap;
};

// Inlined into the per-point loops: called, its result went through memory (scalar stores read
// back as packets, a store-forwarding stall per point).
[[gnu::always_inline]] inline PieceState evaluatePiece(const CoefficientMatrix& C, int i,
                                                       double tau) {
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

/// Piece of constraint point j (K points per piece, M pieces; the last point ends the last
/// piece) and its place in that piece, in pieces [0, 1].
struct PointInPiece {
  int piece;
  double step;
};
PointInPiece pointInPiece(int j, int K, int M) {
  const int i = std::min(j / K, M - 1);
  return {i, static_cast<double>(j - i * K) / K};
}

/// Adds dF/dC for a sample at local time tau given dF/d(pos, vel, acc, jerk).
template <typename Matrix>
void addSampleCoefficientGradient(const PenaltyGradient& g, int i, double tau, Matrix* grad) {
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

}  // namespace

// ------------------------------------------------------------------------------- RacingCost

double RacingCost::durationFromParameter(double tau, double* dT_dtau) {
  // T = exp(tau): scale-free steps for segments of very different lengths.
  const double duration = std::exp(std::min(tau, kMaxLogDuration));
  if (dT_dtau) *dT_dtau = tau < kMaxLogDuration ? duration : 0.0;
  return duration;
}

double RacingCost::parameterFromDuration(double duration) { return std::log(duration); }

RacingCost::RacingCost(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                       const RacingOptions& options, core::WorkerPool* pool)
    : problem_(problem), quadrotor_(quadrotor), options_(options), pool_(pool) {
  num_segments_ = static_cast<int>(problem.gates.size());
  pieces_ = options.pieces_per_segment;
  num_junction_states_ = num_segments_ - 1 + (options.free_tail ? 1 : 0);
  num_parameters_ =
      3 * (pieces_ - 1) * num_segments_ + num_segments_ + 6 * num_junction_states_ +
      (options.gate_constraint == GateConstraintMode::kSoft ? 3 * num_segments_ : 0) +
      (options.gate_constraint == GateConstraintMode::kOpening ? 2 * num_segments_ : 0);
  scratch_.resize(pool != nullptr && options.evaluation_threads > 1 ? pool->threads() : 1);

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
  for (BatchScratch& scratch : scratch_) scratch.flatness.reset(quadrotor);
  if (scratch_.size() > 1) {
    // The threaded merge's journals and per-segment statistics (one thread adds straight
    // into accumulator_ and needs none of them).
    const std::size_t journal_rows =
        static_cast<std::size_t>(options.pieces_per_segment * options.samples_per_piece + 1);
    for (BatchScratch& scratch : scratch_) {
      scratch.penalties.setTerms(term_ptrs);
      scratch.journal.assign(journal_rows * term_ptrs.size() + 2 * kJournalPadding, 0.0);
    }
    segment_penalties_.assign(num_segments_, accumulator_);
    cost_journal_.assign(static_cast<std::size_t>(num_segments_) * journal_rows * term_ptrs.size(),
                         0.0);
    segment_ok_.assign(num_segments_, 1);
  }

  minco_.resize(num_segments_);
  for (auto& m : minco_) m.reset(pieces_);
  grad_coeffs_.assign(num_segments_, CoefficientMatrix::Zero(6 * pieces_, 3));
  minco_grad_.resize(num_segments_);
  durations_.assign(num_segments_, 0.0);
  gate_times_.assign(num_segments_, 0.0);
  partial_durations_.assign(num_segments_, 0.0);
  time_shift_grad_.assign(num_segments_, 0.0);
  earliest_slopes_.assign(num_segments_, 0.0);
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
  const bool want_gradient = gradient != nullptr;
  if (!updateGates(x)) return false;
  if (!updateSegments(x)) return false;
  if (!accumulatePenalties(want_gradient)) return false;
  addJerkContinuity(want_gradient);
  double total = energy_ + time_cost_ + accumulator_.total() + jerk_cost_ + earliest_cost_;
  if (options_.gate_constraint == GateConstraintMode::kSoft) total += softGateCost();
  if (!std::isfinite(total)) return false;
  *cost = total;
  if (!gradient) return true;
  return assembleGradient(gradient);
}

bool RacingCost::updateGates(const double* x) {
  const bool soft = options_.gate_constraint == GateConstraintMode::kSoft;
  const bool opening = options_.gate_constraint == GateConstraintMode::kOpening;
  double t = problem_.start_time;
  earliest_cost_ = 0.0;
  for (int n = 0; n < num_segments_; ++n) {
    durations_[n] = durationFromParameter(x[durationOffset() + n], &duration_slopes_[n]);
    if (!std::isfinite(durations_[n]) || !(durations_[n] > 0.0)) return false;
    t += durations_[n];
    gate_times_[n] = t;
    // Earliest crossing: lambda_e max(0, t_e - t_n)^3, a function of t_n only.
    double slope = 0.0;
    const double early = problem_.gates[n].earliest_crossing - t;
    earliest_cost_ += options_.earliest_crossing_weight * cubicPenalty(early, &slope);
    earliest_slopes_[n] = -options_.earliest_crossing_weight * slope;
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
  return true;
}

bool RacingCost::updateSegments(const double* x) {
  // MINCO per segment, energy and time cost; the energy partials seed the coefficient
  // gradient.
  energy_ = 0.0;
  time_cost_ = 0.0;
  soft_gate_cost_ = 0.0;
  const auto junctionState = [&](int n, int which, double scale) -> Eigen::Vector3d {
    return n < num_junction_states_
               ? Eigen::Vector3d(scale * Eigen::Map<const Eigen::Vector3d>(x + junctionOffset() +
                                                                           6 * n + 3 * which))
               : Eigen::Vector3d::Zero();
  };
  BoundaryState head = problem_.start;
  for (int n = 0; n < num_segments_; ++n) {
    BoundaryState tail;
    tail << gate_points_[n], junctionState(n, 0, kVelocityScale),
        junctionState(n, 1, kAccelerationScale);
    const Eigen::Map<const Eigen::Matrix3Xd> q(x + waypointOffset(n), 3, pieces_ - 1);
    if (!minco_[n].setParameters(head, tail, q, durations_[n])) return false;
    energy_ += minco_[n].energy();
    time_cost_ += options_.time_weight * durations_[n];
    head = tail;
    grad_coeffs_[n].setZero();
    partial_durations_[n] = options_.time_weight;
    time_shift_grad_[n] = 0.0;
    minco_[n].addEnergyPartials(&grad_coeffs_[n], &partial_durations_[n]);
  }
  return true;
}

bool RacingCost::accumulatePenalties(bool want_gradient) {
  // Penalties at kappa + 1 constraint points per segment (paper Eq. inequality_cost). Segments
  // are independent given the MINCO coefficients, so the evaluation threads share them out.
  // Every sum is formed in one thread's order (per-segment sums continue from their slots,
  // penalty costs are replayed point by point), so the result does not depend on the threads
  // and is the serial one to the last bit.
  accumulator_.clear();
  if (scratch_.size() == 1) {
    // One thread: the segments in order add straight into the totals, which is that order.
    for (int n = 0; n < num_segments_; ++n)
      if (!accumulateSegment(n, want_gradient, &scratch_[0], &accumulator_)) return false;
    return true;
  }
  pool_->run(num_segments_, [&](int n, int slot) {
    segment_ok_[n] = accumulateSegment(n, want_gradient, &scratch_[slot], nullptr);
  });
  // The costs in the order one thread adds them: segment by segment, point by point.
  const int terms = static_cast<int>(accumulator_.terms().size());
  const int points = pieces_ * options_.samples_per_piece + 1;
  for (int n = 0; n < num_segments_; ++n) {
    if (!segment_ok_[n]) return false;
    accumulator_.mergeStatistics(segment_penalties_[n]);
    for (int j = 0; j < points; ++j)
      accumulator_.addCosts(&cost_journal_[(static_cast<std::size_t>(n) * points + j) * terms]);
  }
  return true;
}

bool RacingCost::accumulateSegment(int n, bool want_gradient, BatchScratch* scratch,
                                   PenaltyAccumulator* totals) {
  // In batches of FlatnessBatch::kPoints: flat outputs of the whole batch, then penalties, then
  // the flatness gradients of the whole batch, then the chain rule to the coefficients.
  const int M = pieces_;
  const int K = options_.samples_per_piece;
  const int kappa = M * K;
  constexpr int kBatch = FlatnessBatch::kPoints;
  const bool yaw_free = options_.yaw_free_body_rate;
  const double h = durations_[n] / M;
  const double segment_start = n == 0 ? problem_.start_time : gate_times_[n - 1];
  const CoefficientMatrix& C = minco_[n].coefficients();
  // Sums of this segment in the thread's own scratch, continued from and written back to the
  // segment's slots once (the same additions in the same order as in place); the penalty
  // costs go to the thread's journal, one row per point, copied to the segment's rows at the
  // end (written point by point into the shared rows, the other thread's neighbouring rows
  // made both threads half as fast).
  // With `totals` (one thread), costs and statistics go straight into it and no journal is
  // kept.
  PenaltyAccumulator& penalties = totals != nullptr ? *totals : scratch->penalties;
  if (totals == nullptr) penalties.clear();
  const int terms = static_cast<int>(penalties.terms().size());
  double* journal = totals != nullptr ? nullptr : scratch->journal.data() + kJournalPadding;
  if (want_gradient) scratch->grad_coeffs = grad_coeffs_[n];
  double partial_duration = partial_durations_[n], time_shift = time_shift_grad_[n];
  FlatnessBatch& flatness = scratch->flatness;
  for (int first = 0; first <= kappa; first += kBatch) {
    const int count = std::min(kBatch, kappa + 1 - first);
    for (int b = 0; b < count; ++b) {
      const int j = first + b;
      const PointInPiece at = pointInPiece(j, K, M);
      const PieceState s = evaluatePiece(C, at.piece, at.step * h);
      PenaltySample& sample = scratch->samples[b];
      sample.segment = n;
      sample.samples_in_segment = kappa;
      sample.index = j;
      sample.t = segment_start + durations_[n] * j / kappa;
      sample.pos = s.pos;
      sample.vel = s.vel;
      sample.acc = s.acc;
      sample.jerk = s.jerk;
      scratch->snaps[b] = s.snap;
      flatness.setPoint(b, s.vel, s.acc, s.jerk);
    }
    flatness.forward();
    bool any_active = false;
    if (want_gradient) flatness.clearGradients();
    for (int b = 0; b < count; ++b) {
      PenaltySample& sample = scratch->samples[b];
      sample.flat.thrust = flatness.thrust(b);
      sample.flat.quat = flatness.quat(b);
      // Yaw-free body rate: the penalty sees z_b' (|z_b'| = tilt rate), so its omega gradient
      // is d/d(z_b') and goes back through that input of the map.
      sample.flat.omega = yaw_free ? flatness.bodyZRate(b) : flatness.omega(b);
      const double factor = trapezoidWeight(first + b, kappa) * durations_[n] / kappa;
      PenaltyGradient& g = scratch->gradients[b];
      g.setZero();
      double& unscaled = scratch->unscaled[b];
      unscaled = penalties.accumulate(
          sample, factor, want_gradient ? &g : nullptr,
          journal != nullptr ? journal + static_cast<std::size_t>(first + b) * terms : nullptr);
      if (!std::isfinite(unscaled)) return false;
      if (!want_gradient || unscaled == 0.0) continue;
      any_active = true;
      flatness.setGradient(b, g.thrust, g.quat, yaw_free ? Eigen::Vector3d::Zero() : g.omega,
                           yaw_free ? g.omega : Eigen::Vector3d::Zero());
    }
    if (!any_active) continue;
    flatness.backward();
    for (int b = 0; b < count; ++b) {
      const double unscaled = scratch->unscaled[b];
      if (unscaled == 0.0) continue;
      const PenaltySample& sample = scratch->samples[b];
      PenaltyGradient& g = scratch->gradients[b];
      g.vel += flatness.gradVel(b);
      g.acc += flatness.gradAcc(b);
      g.jerk += flatness.gradJerk(b);
      const int j = first + b;
      const PointInPiece at = pointInPiece(j, K, M);
      addSampleCoefficientGradient(g, at.piece, at.step * h, &scratch->grad_coeffs);
      // tau = step T_n / M with C fixed; factor = w T_n / kappa; t = t_{n-1} + T_n j / kappa.
      partial_duration += (g.pos.dot(sample.vel) + g.vel.dot(sample.acc) + g.acc.dot(sample.jerk) +
                           g.jerk.dot(scratch->snaps[b])) *
                              at.step / M +
                          unscaled * trapezoidWeight(j, kappa) / kappa + g.t * j / kappa;
      time_shift += g.t;  // d t / d T_k = 1 for every earlier segment k < n
    }
  }
  if (journal != nullptr) {
    std::copy(journal, journal + static_cast<std::size_t>(kappa + 1) * terms,
              cost_journal_.begin() + static_cast<std::ptrdiff_t>(n) * (kappa + 1) * terms);
    segment_penalties_[n] = penalties;
  }
  if (want_gradient) {
    grad_coeffs_[n] = scratch->grad_coeffs;
    partial_durations_[n] = partial_duration;
    time_shift_grad_[n] = time_shift;
  }
  return true;
}

void RacingCost::addJerkContinuity(bool want_gradient) {
  // Jerk continuity at gates: lambda_j |j_n(T_n) - j_{n+1}(0)|^2.
  jerk_cost_ = 0.0;
  if (!(options_.jerk_continuity_weight > 0.0)) return;
  const int M = pieces_;
  for (int n = 0; n + 1 < num_segments_; ++n) {
    const double h = durations_[n] / M;
    const PieceState left = evaluatePiece(minco_[n].coefficients(), M - 1, h);
    const Eigen::Vector3d right_jerk = 6.0 * minco_[n + 1].coefficients().row(3).transpose();
    const Eigen::Vector3d jump = left.jerk - right_jerk;
    jerk_cost_ += options_.jerk_continuity_weight * jump.squaredNorm();
    if (!want_gradient) continue;
    PenaltyGradient gj;
    gj.setZero();
    gj.jerk = 2.0 * options_.jerk_continuity_weight * jump;
    addSampleCoefficientGradient(gj, M - 1, h, &grad_coeffs_[n]);
    grad_coeffs_[n + 1].row(3) -= 6.0 * gj.jerk.transpose();
    partial_durations_[n] += gj.jerk.dot(left.snap) / M;  // tau = T_n / M at the end
  }
}

double RacingCost::softGateCost() {
  // Soft gates: lambda |sigma(t_n) - g_n(t_n)|^2.
  for (int n = 0; n < num_segments_; ++n) {
    soft_residuals_[n] = gate_points_[n] - problem_.gates[n].center->position(gate_times_[n]);
    soft_gate_cost_ += options_.soft_gate_weight * soft_residuals_[n].squaredNorm();
  }
  return soft_gate_cost_;
}

bool RacingCost::assembleGradient(double* gradient) {
  // Back through MINCO, then the chain rule to the flat parameter vector.
  const int N = num_segments_, M = pieces_;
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
    const double d_gate_time = gateEndGradient(n, d_pos, gradient) + earliest_slopes_[n];
    for (int k = 0; k <= n; ++k) dT[k] += d_gate_time;
  }
  for (int n = 0; n < N; ++n) gradient[durationOffset() + n] = dT[n] * duration_slopes_[n];
  for (int a = 0; a < num_parameters_; ++a)
    if (!std::isfinite(gradient[a])) return false;
  return true;
}

double RacingCost::gateEndGradient(int n, const Eigen::Vector3d& d_pos, double* gradient) const {
  // End position of segment n: hard -> g_n(t_n) moves with every T_k, k <= n (paper §IV-C);
  // soft -> free variable plus lambda |p - g_n(t_n)|^2; opening -> centre plus U d(xi_n).
  if (options_.gate_constraint == GateConstraintMode::kSoft) {
    const Eigen::Vector3d d_residual = 2.0 * options_.soft_gate_weight * soft_residuals_[n];
    for (int k = 0; k < 3; ++k) gradient[softGateOffset() + 3 * n + k] = d_pos[k] + d_residual[k];
    return -d_residual.dot(gate_velocities_[n]);
  }
  if (options_.gate_constraint == GateConstraintMode::kOpening) {
    const Eigen::Vector2d d_xi = opening_jacobians_[n].transpose() * d_pos;
    gradient[openingParamOffset() + 2 * n] = d_xi.x();
    gradient[openingParamOffset() + 2 * n + 1] = d_xi.y();
  }
  return d_pos.dot(gate_velocities_[n]);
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
  summary->earliest_crossing_cost = earliest_cost_;
  summary->penalty_costs.clear();
  for (std::size_t i = 0; i < accumulator_.terms().size(); ++i)
    summary->penalty_costs.emplace_back(accumulator_.terms()[i]->name(), accumulator_.costs()[i]);
  summary->gate_times = gate_times_;
  summary->total_time = 0.0;
  for (double d : durations_) summary->total_time += d;
}

}  // namespace racer::planning
