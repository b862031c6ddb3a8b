#pragma once
// Gate-constrained, time-uniform MINCO racing optimiser (paper §IV). One segment per gate
// ahead, each an M-piece time-uniform MINCO; decision variables are the interior waypoints, the
// segment durations (through a smooth positive map) and the free velocity/acceleration at
// segment ends. With hard gates the end position of segment n is g_n(t_n), so
// d(z_n)_0 / dT_k = g_n'(t_n) for k <= n (paper §IV-C). Cost:
//   sum_n integral |jerk|^2 + rho sum_n T_n + sum_x lambda_x J_x   (paper Eq. unconstrained).
// Solved with L-BFGS (Ceres GradientProblemSolver).

#include <array>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "racer/core/piecewise_polynomial.h"
#include "racer/core/quadrotor.h"
#include "racer/core/time_function.h"
#include "racer/core/track.h"
#include "racer/core/worker_pool.h"
#include "racer/planning/crossing_time_search.h"
#include "racer/planning/flatness.h"
#include "racer/planning/flatness_batch.h"
#include "racer/planning/gate_opening.h"
#include "racer/planning/minco.h"
#include "racer/planning/penalties.h"
#include "racer/planning/trajectory_check.h"

namespace racer::planning {

/// Upper bound of every planner thread count (RacingOptions::evaluation_threads,
/// ReplannerOptions::threads): far above the cores of a flight computer, and small enough that
/// a pool starts at once.
inline constexpr int kMaxPlannerThreads = 64;

/// kHard: the paper's hard constraint at the gate centre; kSoft: lambda |p - g|^2; kOpening:
/// hard, anywhere inside the opening minus a margin (gate_opening.h).
enum class GateConstraintMode { kHard, kSoft, kOpening };

/// Upper bound of RacingOptions::pieces_per_segment.
constexpr int kMaxPiecesPerSegment = 50;

/// Defaults are those of the local replans in config/planner.yaml (a test checks that loading
/// the shipped file gives exactly these); globalDefaults() gives its `global:` settings.
struct RacingOptions {
  int pieces_per_segment = 4;  ///< M (paper competition setting: 4)
  int samples_per_piece = 8;   ///< constraint points per piece (kappa_n = M * this)
  double time_weight = 1.0e4;  ///< rho, cost per second of flight
  GateConstraintMode gate_constraint = GateConstraintMode::kHard;
  double soft_gate_weight = 1.0e4;  ///< lambda_gate of the soft variant, 1/m^2
  /// m kept from the frame by crossing points in kOpening mode (plus GateOpening::extra_margin).
  double gate_margin = 0.4;
  double thrust_weight = 100.0;     ///< lambda_t
  double body_rate_weight = 100.0;  ///< lambda_b
  /// lambda_g and lambda_d. The paper's 1e4 goes with its time weight; G_g and G_d are O(1)
  /// (dimensionless), so they must outweigh rho: we keep lambda / rho = 100.
  double gap_weight = 1.0e6;       ///< lambda_g
  double obstacle_weight = 1.0e6;  ///< lambda_d
  int gap_sample_range = 4;        ///< n_ran: samples each side of an attitude gate
  double obstacle_margin = 0.3;    ///< m added to every semi-axis (drone radius + safety)
  /// m: validation rejects a plan that comes nearer than this to an obstacle's surface (the
  /// penalty is soft, so a plan may end inside obstacle_margin). 0 only keeps the path
  /// outside; flights set the drone's radius (config/planner_flight.yaml).
  double obstacle_clearance = 0.0;
  double speed_max = 0.0;  ///< m/s; 0 disables the speed penalty
  /// Lowest allowed altitude, m (ground clearance, penalised with floor_weight); NaN disables.
  double floor_height = std::numeric_limits<double>::quiet_NaN();
  double floor_weight = 1.0e6;  ///< lambda_z, 1/m^3 per second
  /// m: validation rejects a plan that dips more than this below floor_height (the penalty is
  /// soft, so a small dip is expected).
  double floor_tolerance = 0.2;
  /// m: a start or gate target below floor_height lowers the floor to floor_tolerance below it,
  /// but never below this. Flights set min_height of the plan arbiter + floor_tolerance, so
  /// that what validation accepts the arbiter accepts too (a prior-map gate at z = 0.3 m had
  /// every replan dip to 0.12 m, under the arbiter's 0.15 m: fault soak seed 37). -inf: off.
  double floor_lowest = -std::numeric_limits<double>::infinity();
  /// The penalties use limits scaled by this factor (< 1 leaves room for sampling between
  /// constraint points and for the controller); validation uses the true limits (plus
  /// limit_tolerance). 0.97, as the global plan: a replan warm-started from a plan flown at
  /// 97 % starts feasible instead of deep in the penalties (0.93 cost 3x the iterations along
  /// Split-S). Flights keep 0.93 (config/planner_flight.yaml).
  double limit_margin = 0.97;
  double initial_speed = 6.0;  ///< m/s, for the initial time allocation without warm start
  /// Multi-start without warm start: one solve per factor on initial_speed, best kept
  /// (moving gates make the crossing times multimodal).
  std::vector<double> initial_speed_factors{1.0};
  double min_segment_time = 0.05;  ///< s, lower bound of the initial guess
  /// L-BFGS iterations. Local replans start from a warm start that is already feasible, and
  /// 40 iterations reach plans within 1 % of the converged time along Split-S (bench_replan);
  /// every result is validated, so a cap never hands on an infeasible plan.
  int max_iterations = 40;
  double function_tolerance = 1e-5;  ///< relative cost change that stops L-BFGS
  double gradient_tolerance = 1e-7;  ///< absolute
  int validation_samples_per_piece = 50;
  double limit_tolerance = 0.03;  ///< relative overshoot allowed by validation
  double gate_tolerance = 1e-6;   ///< m, hard gates must be met to this (checked)
  bool free_tail = true;          ///< optimise the end velocity/acceleration (else zero)
  /// Bound the tilt rate (omega_x, omega_y) only: the heading is a free flat output, and the
  /// yaw rate that cancels omega_z is always available, so |omega| = |d z_b / dt|. When false,
  /// body rates are those of zero yaw (Hopf parametrisation), which adds a spurious omega_z at
  /// large tilt.
  bool yaw_free_body_rate = true;
  /// Quality guard: a plan whose path is longer than this times the straight line through the
  /// targets, or whose duration exceeds this times the straight-line time bound (see
  /// straightLineTimeBound), is not usable (a detour or a crawl). Both bounds add one half
  /// turn per target at max(start speed, initial_speed) (stacked or reversed gates). 0 = off.
  double max_detour_factor = 3.0;
  /// lambda_j: cost per (m/s^3)^2 of jerk jump between the segments at each gate. Jerk is the
  /// one derivative time-uniform MINCO segments do not share, so the thrust direction rate
  /// jumps at gates; this drives the jump to ~0. 0 = off (the paper).
  double jerk_continuity_weight = 0.0;
  /// lambda_e: cost per s^3 of max(0, GateTarget::earliest_crossing - t_n)^3 (cubic, as the
  /// penalties). Against rho = 1e4 it leaves about sqrt(rho / (3 lambda_e)) = 0.02 s early.
  double earliest_crossing_weight = 1.0e7;
  /// Penalty continuation: a solve whose validated result is outside the thrust or body-rate
  /// limits or dips below the floor (and is clear of every obstacle) is solved again from
  /// where it ended with every penalty weight times penalty_escalation_factor and twice the
  /// constraint points per piece (up to 64), at most this many times; the first usable
  /// result is kept.
  /// The cubic penalties balance rho at a small violation that grows where a constraint point
  /// misses a peak, so a stiffer, denser restart usually lands inside. 0 = off (the default:
  /// in the closed loop it turned rejected replans into flown ones, 139 instead of 123 of 200
  /// fault-soak runs completed, but 190 / 200 instead of 198 / 200 default-track laps: the
  /// flown plans took the drone into a moving obstacle's path while it waited).
  int penalty_escalations = 0;
  double penalty_escalation_factor = 10.0;  ///< > 1
  /// Threads that share the constraint points of one cost evaluation (segments are split
  /// between them; every sum is formed in one thread's order, so results are identical for any
  /// count). 1 = the calling thread only (local replans: their topology candidates already run
  /// in parallel); the global plan uses 2. Capped at the machine's cores. Under load more than
  /// one can be slower than one: a preempted thread holds the evaluation until it runs again.
  int evaluation_threads = 1;
  /// Crossing-time search before the continuous solve when targets move (seeds for global
  /// plans, a retimed warm start for local replans; crossing_time_search.h).
  CrossingTimeSearchOptions crossing_search;

  bool isValid(std::string* why) const;
  /// Settings of the global plan through every gate (config/planner.yaml `global:`).
  static RacingOptions globalDefaults();
};

/// What segment n must reach at its end.
struct GateTarget {
  core::TimeFunctionPtr center;                       ///< g_n(t), absolute clock
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();  ///< flying direction, for initial guesses
  std::optional<core::GateAttitude> attitude;         ///< SE(3) narrow gap
  GateOpening opening;  ///< free opening (kOpening mode); kPoint = centre only
  /// Absolute s: the plan should not cross before this (penalised with
  /// RacingOptions::earliest_crossing_weight; -inf = no bound). The runtime sets it for a moving
  /// gate whose motion is not yet identified, so that the crossing leaves time to correct.
  double earliest_crossing = -std::numeric_limits<double>::infinity();
};

struct RacingProblem {
  BoundaryState start = BoundaryState::Zero();  ///< columns p, v, a at start_time
  double start_time = 0.0;
  std::vector<GateTarget> gates;              ///< N >= 1
  std::vector<ObstaclePrediction> obstacles;  ///< shapes without the margin
};

/// A full set of decision values: initial guess, warm start or solution.
struct RacingSolution {
  std::vector<double> durations;               ///< T_n, N
  std::vector<Eigen::Matrix3Xd> waypoints;     ///< Q_n, 3 x (M-1) each
  std::vector<Eigen::Vector3d> velocities;     ///< at the end of each segment, N
  std::vector<Eigen::Vector3d> accelerations;  ///< at the end of each segment, N
  std::vector<Eigen::Vector3d> gate_points;    ///< soft mode: end positions, N
  /// Opening mode: in-plane crossing offsets from the centres (m, along GateOpening axes), N.
  std::vector<Eigen::Vector2d> gate_offsets;
};

enum class RacingTermination { kConverged, kMaxIterations, kFailed, kInvalidProblem, kInfeasible };
const char* toString(RacingTermination t);

struct RacingSummary {
  RacingTermination termination = RacingTermination::kFailed;
  /// Solved and validated: safe to hand to the controller.
  bool usable = false;
  std::string message;
  int iterations = 0;
  int evaluations = 0;
  double compute_ms = 0.0;
  double total_time = 0.0;  ///< s, sum of durations
  double cost = 0.0, energy = 0.0, time_cost = 0.0, soft_gate_cost = 0.0;
  std::vector<std::pair<std::string, double>> penalty_costs;  ///< lambda_x J_x by term
  std::vector<double> gate_times;                             ///< absolute
  /// m: hard |sigma(t_n) - g_n(t_n)|; soft the same (not enforced); opening: distance of
  /// sigma(t_n) from the opening minus the margin (0 inside).
  std::vector<double> gate_errors;
  /// |in-plane offset of sigma(t_n) from the gate centre|, m (opening mode; 0 otherwise).
  std::vector<double> gate_offsets;
  /// |tilt rate after - before| at each gate followed by another segment, rad/s (the body-rate
  /// jump that a jerk discontinuity causes).
  std::vector<double> gate_body_rate_jumps;
  double max_gate_body_rate_jump = 0.0;
  double jerk_continuity_cost = 0.0;
  double earliest_crossing_cost = 0.0;  ///< lambda_e sum_n max(0, earliest_n - t_n)^3
  double path_length = 0.0;             ///< m, of the validated trajectory
  double straight_line_length = 0.0;    ///< m, start -> targets in straight lines
  TrajectoryStats stats;                ///< dense validation
};

struct RacingResult {
  core::PiecewisePolynomial trajectory;  ///< starts at problem.start_time
  RacingSolution solution;
  RacingSummary summary;
};

/// The objective with its analytic gradient over a flat parameter vector (exposed for tests
/// and for solvers). Not thread-safe per instance; create one per thread.
class RacingCost {
 public:
  /// `pool` (may be null: serial) runs the segments' constraint points when
  /// options.evaluation_threads > 1; it must outlive the cost.
  RacingCost(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
             const RacingOptions& options, core::WorkerPool* pool = nullptr);

  int numParameters() const { return num_parameters_; }
  int numSegments() const { return num_segments_; }
  /// cost and (if gradient != nullptr) its gradient; false when not finite.
  bool evaluate(const double* x, double* cost, double* gradient);

  std::vector<double> pack(const RacingSolution& solution) const;
  RacingSolution unpack(const double* x) const;
  /// Trajectory of the last evaluate().
  core::PiecewisePolynomial trajectory() const;
  /// Cost breakdown of the last evaluate().
  void fillBreakdown(RacingSummary* summary) const;

  /// Smooth positive map R -> R_+ for durations (T = exp(tau), capped) and its inverse.
  static double durationFromParameter(double tau, double* dT_dtau = nullptr);
  static double parameterFromDuration(double duration);

 private:
  int waypointOffset(int n) const { return 3 * (pieces_ - 1) * n; }
  int durationOffset() const { return 3 * (pieces_ - 1) * num_segments_; }
  int junctionOffset() const { return durationOffset() + num_segments_; }
  int softGateOffset() const { return junctionOffset() + 6 * num_junction_states_; }
  int openingParamOffset() const { return softGateOffset(); }  // kSoft and kOpening exclude
  double gateMargin(int n) const;
  // Steps of evaluate(): durations and gate points; MINCO per segment with energy and time
  // cost; sampled penalties (segments in parallel); jerk jumps at gates; soft-gate cost; the
  // chain rule to x.
  bool updateGates(const double* x);
  bool updateSegments(const double* x);
  bool accumulatePenalties(bool want_gradient);
  struct BatchScratch;
  /// Penalties of segment n in `scratch`; with `totals` (one thread) they are added to it
  /// directly, else kept in the segment's journal rows and statistics for the merge.
  bool accumulateSegment(int n, bool want_gradient, BatchScratch* scratch,
                         PenaltyAccumulator* totals);
  void addJerkContinuity(bool want_gradient);
  double softGateCost();
  bool assembleGradient(double* gradient);
  /// Writes the gradient of segment n's end-position variables; returns d cost / d t_n.
  double gateEndGradient(int n, const Eigen::Vector3d& d_pos, double* gradient) const;

  const RacingProblem& problem_;
  core::QuadrotorParams quadrotor_;
  RacingOptions options_;
  int num_segments_ = 0, pieces_ = 0, num_junction_states_ = 0, num_parameters_ = 0;

  /// What one evaluation thread works in (a cache line apart from the others'): the
  /// constraint points of one batch (flat outputs, samples, their snap and penalty gradients)
  /// and the sums of the segment in hand.
  struct alignas(64) BatchScratch {
    FlatnessBatch flatness;
    std::array<PenaltySample, FlatnessBatch::kPoints> samples;
    std::array<Eigen::Vector3d, FlatnessBatch::kPoints> snaps;
    std::array<PenaltyGradient, FlatnessBatch::kPoints> gradients;
    std::array<double, FlatnessBatch::kPoints> unscaled{};
    PenaltyAccumulator penalties;
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor, 6 * kMaxPiecesPerSegment, 3>
        grad_coeffs;
    std::vector<double> journal;  // weighted cost per point and term of the segment in hand
  };
  core::WorkerPool* pool_ = nullptr;
  std::vector<BatchScratch> scratch_;                  // one per evaluation thread
  std::vector<PenaltyAccumulator> segment_penalties_;  // constraint statistics per segment
  std::vector<double> cost_journal_;                   // weighted cost per segment, point and term
  std::vector<char> segment_ok_;
  std::vector<std::unique_ptr<PenaltyTerm>> terms_;
  PenaltyAccumulator accumulator_;
  std::vector<UniformMinco> minco_;
  // Per-evaluation scratch (allocated once).
  std::vector<CoefficientMatrix> grad_coeffs_;
  std::vector<MincoGradient> minco_grad_;
  std::vector<double> durations_, gate_times_, partial_durations_, time_shift_grad_;
  std::vector<Eigen::Vector3d> gate_points_, gate_velocities_, soft_residuals_;
  std::vector<Eigen::Matrix<double, 3, 2>> opening_jacobians_;  // d gate point / d xi
  std::vector<double> duration_slopes_, duration_grad_;         // dT/dtau, dcost/dT
  double energy_ = 0.0, time_cost_ = 0.0, soft_gate_cost_ = 0.0, jerk_cost_ = 0.0;
  double earliest_cost_ = 0.0;
  std::vector<double> earliest_slopes_;  // d(earliest cost) / d t_n
};

/// Length of the straight lines start -> target 0 -> ... -> target N-1 (targets where they are
/// at the start time), m.
double straightLineLength(const RacingProblem& problem);
/// Time lower-bound scale for flying `length` metres from speed v0: the larger of
/// length / initial_speed and the rest-to-rest bang-bang time 2 sqrt(length / a) with the
/// largest horizontal acceleration a of the quadrotor, s.
double straightLineTimeBound(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                             const RacingOptions& options);

/// Builds the initial guess without warm start: straight lines between gate centres at
/// initial_speed, end velocities along the gate normals, zero accelerations.
RacingSolution initialGuess(const RacingProblem& problem, const RacingOptions& options);

/// The floor the optimiser uses for `problem` when it is not options.floor_height: the floor
/// is never above where the plan has to be, so it drops to floor_tolerance below the start or
/// the lowest gate target (a prior map can put a gate lower than the floor, and a plan that
/// must cross it would otherwise always be rejected); for gate targets not below
/// floor_lowest. Nothing when the floor can stay (or there is none).
std::optional<double> loweredFloor(const RacingProblem& problem, const RacingOptions& options);

class RacingOptimizer {
 public:
  RacingOptimizer(const core::QuadrotorParams& quadrotor, const RacingOptions& options);
  /// Solves from `warm_start` (must match N and M) or from initialGuess(). Never throws on
  /// infeasible input: the summary says why and `usable` is false.
  RacingResult solve(const RacingProblem& problem,
                     const RacingSolution* warm_start = nullptr) const;

  const RacingOptions& options() const { return options_; }
  const core::QuadrotorParams& quadrotor() const { return quadrotor_; }

 private:
  /// One solve per initial_speed_factors entry (no warm start); the best is kept.
  RacingResult solveMultiStart(const RacingProblem& problem) const;
  /// Penalty continuation of a solved result (RacingOptions::penalty_escalations); cost and x
  /// are the solve's, x is left at the kept result.
  void escalatePenalties(const RacingProblem& problem, RacingCost* cost, std::vector<double>* x,
                         RacingResult* result) const;
  /// The pool of the evaluation threads, or null for one thread.
  core::WorkerPool* evaluationPool() const;

  core::QuadrotorParams quadrotor_;
  RacingOptions options_;
  core::LazyWorkerPool pool_;  // evaluation threads (options_.evaluation_threads)
};

}  // namespace racer::planning
