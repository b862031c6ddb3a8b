#include "result_validation.h"

#include <cmath>
#include <sstream>

namespace racer::planning {
namespace {

constexpr int kLengthSamplesPerPiece = 20;  // path length of a validated plan

/// Length of the trajectory's path, sampled kLengthSamplesPerPiece times per piece.
double pathLength(const core::PiecewisePolynomial& trajectory) {
  if (trajectory.empty()) return 0.0;
  const auto points =
      trajectory.sample(kLengthSamplesPerPiece * static_cast<int>(trajectory.pieces().size()));
  double length = 0.0;
  for (std::size_t k = 1; k < points.size(); ++k) length += (points[k] - points[k - 1]).norm();
  return length;
}

/// Gate errors and in-plane offsets of the solved trajectory (RacingSummary::gate_errors).
void measureGates(const RacingProblem& problem, const RacingOptions& options,
                  const core::PiecewisePolynomial& trajectory, RacingSummary* summary) {
  for (std::size_t n = 0; n < problem.gates.size(); ++n) {
    const double tn = summary->gate_times[n];
    const Eigen::Vector3d miss = trajectory.position(tn) - problem.gates[n].center->position(tn);
    if (options.gate_constraint == GateConstraintMode::kOpening) {
      // Off the gate plane plus outside the usable opening.
      const GateOpening& o = problem.gates[n].opening;
      const Eigen::Vector2d in_plane = o.axes().transpose() * miss;
      const double off_plane = (miss - o.axes() * in_plane).norm();
      summary->gate_errors.push_back(
          std::hypot(off_plane, openingExcess(o, options.gate_margin, in_plane)));
      summary->gate_offsets.push_back(in_plane.norm());
    } else {
      summary->gate_errors.push_back(miss.norm());
      summary->gate_offsets.push_back(0.0);
    }
  }
}

/// Body-rate jumps at gates: the same state with the jerk of either side.
void measureGateBodyRateJumps(const core::QuadrotorParams& quadrotor, const RacingOptions& options,
                              const core::PiecewisePolynomial& trajectory, int num_gates,
                              RacingSummary* summary) {
  FlatnessMap map(quadrotor);
  const auto& pieces = trajectory.pieces();
  const int M = options.pieces_per_segment;
  for (int n = 0; n + 1 < num_gates; ++n) {
    const core::PolynomialPiece& before = pieces[(n + 1) * M - 1];
    const core::PolynomialPiece& after = pieces[(n + 1) * M];
    const double t = summary->gate_times[n];
    const Eigen::Vector3d v = trajectory.velocity(t), a = trajectory.acceleration(t);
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
      rate[k] = options.yaw_free_body_rate ? map.bodyZRate() : omega;
    }
    summary->gate_body_rate_jumps.push_back((rate[1] - rate[0]).norm());
    summary->max_gate_body_rate_jump =
        std::max(summary->max_gate_body_rate_jump, summary->gate_body_rate_jumps.back());
  }
}

/// Quality guard: a detour or a crawl is not a racing plan even when it is feasible. Returns
/// false (and says why in `message`) for one.
bool passesQualityGuard(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                        const RacingOptions& options, const RacingSummary& summary,
                        std::ostringstream* message) {
  if (!(options.max_detour_factor > 0.0)) return true;
  // Allowance for one half turn per target at the larger of the start speed and
  // initial_speed (a turn of radius v^2 / a: length pi v^2 / a, time pi v / a), so that a
  // gate behind the drone or stacked gates flown in opposite directions are not "detours".
  const double a_thrust = quadrotor.thrust_max / quadrotor.mass;
  const double a_turn =
      std::sqrt(std::max(1e-9, a_thrust * a_thrust - quadrotor.gravity * quadrotor.gravity));
  const double v_ref = std::max(problem.start.col(1).norm(), options.initial_speed);
  const double turns = static_cast<double>(problem.gates.size());
  const double length_bound = options.max_detour_factor * summary.straight_line_length +
                              turns * M_PI * v_ref * v_ref / a_turn;
  const double time_bound =
      options.max_detour_factor * straightLineTimeBound(problem, quadrotor, options) +
      turns * M_PI * v_ref / a_turn;
  bool ok = true;
  if (summary.path_length > length_bound) {
    ok = false;
    *message << "; detour: path " << summary.path_length << " m > bound " << length_bound << " m ("
             << options.max_detour_factor << " x straight line " << summary.straight_line_length
             << " m + turns)";
  }
  if (summary.total_time > time_bound) {
    ok = false;
    *message << "; crawl: " << summary.total_time << " s > bound " << time_bound << " s";
  }
  return ok;
}

// The checks validateResult and penaltiesViolated share: the plan stays obstacle_clearance
// from every predicted obstacle surface, and above floor_height - floor_tolerance.
bool keepsObstacleClearance(const RacingProblem& problem, const RacingOptions& options,
                            const TrajectoryStats& stats) {
  return problem.obstacles.empty() || stats.min_obstacle_clearance >= options.obstacle_clearance;
}

bool keepsFloor(const RacingOptions& options, const TrajectoryStats& stats) {
  return !std::isfinite(options.floor_height) ||
         stats.min_height >= options.floor_height - options.floor_tolerance;
}

}  // namespace

void validateResult(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                    const RacingOptions& options, const std::string& solver_message,
                    RacingResult* result) {
  RacingSummary& summary = result->summary;
  measureGates(problem, options, result->trajectory, &summary);
  summary.stats =
      checkTrajectory(result->trajectory, quadrotor, options.validation_samples_per_piece,
                      problem.obstacles, options.yaw_free_body_rate);
  std::ostringstream message;
  message << toString(summary.termination) << " (" << solver_message << ")";
  bool usable = summary.termination != RacingTermination::kFailed;
  std::string limit_reason;
  if (!withinLimits(summary.stats, quadrotor, options.limit_tolerance, &limit_reason)) {
    usable = false;
    message << "; limits violated: " << limit_reason;
  }
  if (options.gate_constraint != GateConstraintMode::kSoft) {
    for (double e : summary.gate_errors)
      if (!(e <= options.gate_tolerance)) {
        usable = false;
        message << "; gate missed by " << e << " m";
        break;
      }
  }
  if (!keepsObstacleClearance(problem, options, summary.stats)) {
    usable = false;
    message << "; obstacle clearance " << summary.stats.min_obstacle_clearance << " m";
    if (options.obstacle_clearance > 0.0)
      message << " below obstacle_clearance " << options.obstacle_clearance;
  }
  if (!keepsFloor(options, summary.stats)) {
    usable = false;
    message << "; " << summary.stats.min_height << " m above the ground, below floor_height "
            << options.floor_height << " - " << options.floor_tolerance;
  }
  measureGateBodyRateJumps(quadrotor, options, result->trajectory,
                           static_cast<int>(problem.gates.size()), &summary);
  summary.straight_line_length = straightLineLength(problem);
  summary.path_length = pathLength(result->trajectory);
  if (!passesQualityGuard(problem, quadrotor, options, summary, &message)) usable = false;
  if (!usable && summary.termination != RacingTermination::kFailed)
    summary.termination = RacingTermination::kInfeasible;
  summary.usable = usable;
  summary.message = message.str();
}

bool penaltiesViolated(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                       const RacingOptions& options, const RacingSummary& summary) {
  if (!keepsObstacleClearance(problem, options, summary.stats)) return false;
  if (!withinLimits(summary.stats, quadrotor, options.limit_tolerance, nullptr)) return true;
  return !keepsFloor(options, summary.stats);
}

}  // namespace racer::planning
