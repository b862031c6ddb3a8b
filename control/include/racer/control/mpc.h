#pragma once
// Nonlinear MPC on the drag-aware model of quadrotor_model.h: N steps of dt (default 20 x 50 ms
// = 1 s), inputs collective thrust and body rates within box bounds, reference state and
// feed-forward inputs from a flat trajectory (flat_reference.h), warm-started by shifting the
// previous solution in time.
//
// Cost (tangent-space errors, e_k = x_k (-) x_ref(t + k dt)):
//   J = 1/2 sum_{k=1..N} e_k^T W_k e_k + 1/2 sum_{k=0..N-1} (u_k - u_ref,k)^T R (u_k - u_ref,k)
// with W_k = diag(position, velocity, attitude) and W_N scaled by terminal_weight_scale.
//
// Solvers (Options::solver):
//  - kRiccati (default): Gauss-Newton single-shooting with a Riccati backward pass and
//    box-constrained inputs, i.e. control-limited iLQR (Tassa, Mansard & Todorov, ICRA 2014):
//    per step a 4-D box QP by projected Newton, clamped rows of the feedback gain zeroed, then
//    a backtracking line search on the nonlinear rollout. O(N) per iteration.
//  - kCeres: the same residuals and analytic Jacobians (forward sensitivities) as one dense
//    Ceres problem over all inputs with parameter bounds (Levenberg-Marquardt, DENSE_QR), built
//    once and reused. Kept for comparison; slower (see control/RESULTS.md).

#include <memory>
#include <string>
#include <vector>

#include "racer/control/flat_reference.h"
#include "racer/control/quadrotor_model.h"
#include "racer/core/piecewise_polynomial.h"
#include "racer/core/quadrotor.h"

namespace racer::control {

struct MpcOptions {
  enum class Solver { kRiccati, kCeres };
  Solver solver = Solver::kRiccati;
  int horizon_steps = 20;  ///< N >= 2
  double step = 0.05;      ///< s, dt of the prediction model (horizon = N dt)
  // Weights of 1/2 e^T W e (per component):
  Eigen::Vector3d position_weight{200.0, 200.0, 300.0};  ///< 1/m^2
  Eigen::Vector3d velocity_weight{10.0, 10.0, 10.0};     ///< s^2/m^2
  Eigen::Vector3d attitude_weight{20.0, 20.0, 5.0};      ///< 1/rad^2 (roll, pitch, yaw part)
  double thrust_weight = 0.1;                            ///< 1/N^2, on f - f_ref
  Eigen::Vector3d rate_weight{1.0, 1.0, 1.0};            ///< s^2/rad^2, on omega - omega_ref
  double terminal_weight_scale = 3.0;                    ///< W_N = scale * W, >= 1
  int max_iterations = 3;  ///< Gauss-Newton iterations per solve, >= 1
  /// Stop when the relative cost decrease of an iteration falls below this.
  double relative_cost_tolerance = 1e-4;
  double regularization = 1e-6;  ///< added to the input Hessian's diagonal, >= 0
  bool use_drag_model = true;    ///< false: predict without drag (for comparison)
  double speed_epsilon = 1e-4;   ///< m^2/s^2, smoothing of |v| in the drag term
  /// Input bounds: thrust in [thrust_min, thrust_max] and |omega_i| <= body_rate_max of the
  /// QuadrotorParams, per body axis (a box; the planner keeps |omega| <= body_rate_max).
  bool isValid(std::string* why) const;
};

struct MpcSummary {
  enum class Termination { kConverged, kMaxIterations, kNoProgress, kFailure };
  Termination termination = Termination::kFailure;
  int iterations = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
  double solve_time_ms = 0.0;  ///< wall clock of solve()
  bool warm_started = false;
  std::string message;
};
const char* toString(MpcSummary::Termination termination);

class Mpc {
 public:
  /// Throws std::invalid_argument for invalid params/options.
  Mpc(const core::QuadrotorParams& params, const MpcOptions& options = {});
  ~Mpc();
  Mpc(const Mpc&) = delete;
  Mpc& operator=(const Mpc&) = delete;

  /// Follows a trajectory (shared, immutable; feed-forward via the flatness map, zero yaw).
  void setReference(std::shared_ptr<const core::PiecewisePolynomial> trajectory);
  /// Follows an arbitrary reference (e.g. planning::FlatnessMap samples).
  void setReference(ReferenceFunction reference);
  /// Forgets the warm start.
  void reset();

  /// Solves from state x0 at absolute time t; returns the first input in `command`.
  MpcSummary solve(double t, const ModelState& x0, ModelInput* command);

  /// Solution of the last solve: inputs u_0..u_{N-1} and predicted states x_0..x_N.
  const std::vector<ModelInput>& inputs() const { return inputs_; }
  const std::vector<ModelState>& predictedStates() const { return states_; }
  const std::vector<ReferenceSample>& referenceSamples() const { return reference_; }
  const MpcOptions& options() const { return options_; }
  const QuadrotorModel& model() const { return model_; }

  /// Cost J of an input sequence from x0 against the current reference samples (for tests).
  double cost(const ModelState& x0, const std::vector<ModelInput>& inputs) const;
  /// Samples the reference for a solve at absolute time t (solve() does this itself).
  void sampleReference(double t);
  /// Stacked residuals r = [sqrt(W_k) e_k, k = 1..N ; sqrt(R) (u_k - u_ref,k), k = 0..N-1]
  /// (13 N, cost = |r|^2 / 2) and, when J != nullptr, the exact Jacobian dr/du (13 N x 4 N):
  /// forward sensitivities d x_k / d u_j = A_{k-1} ... A_{j+1} B_j and the attitude error's
  /// inverse right Jacobian. u holds (thrust, omega_x, omega_y, omega_z) per step.
  void residuals(const ModelState& x0, const std::vector<Eigen::Vector4d>& u, Eigen::VectorXd* r,
                 Eigen::MatrixXd* J) const;

 private:
  struct CeresBackend;
  void warmStart(double t);
  double rollout(const ModelState& x0, const std::vector<Eigen::Vector4d>& u,
                 std::vector<ModelState>* states) const;
  MpcSummary solveRiccati(const ModelState& x0);
  MpcSummary solveCeres(const ModelState& x0);
  Eigen::Matrix<double, 9, 1> stateWeight(int k) const;

  core::QuadrotorParams params_;
  MpcOptions options_;
  QuadrotorModel model_;
  FlatReference flat_;
  ReferenceFunction reference_function_;
  Eigen::Vector4d u_min_, u_max_;
  Eigen::Vector4d input_weight_;
  std::vector<ReferenceSample> reference_;  // N + 1 state samples; inputs at step midpoints
  std::vector<Eigen::Vector4d> u_ref_;      // N
  std::vector<Eigen::Vector4d> u_;          // current solution, N
  std::vector<ModelInput> inputs_;
  std::vector<ModelState> states_;
  bool has_solution_ = false;
  double solution_time_ = 0.0;
  std::unique_ptr<CeresBackend> ceres_;
};

}  // namespace racer::control
