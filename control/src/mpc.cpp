#include "racer/control/mpc.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace racer::control {
namespace {
using Vec4 = Eigen::Vector4d;
using Mat4 = Eigen::Matrix4d;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat9 = Eigen::Matrix<double, 9, 9>;
using Mat49 = Eigen::Matrix<double, 4, 9>;

bool fail(std::string* why, const char* msg) {
  if (why) *why = msg;
  return false;
}
bool positive3(const Eigen::Vector3d& w) { return w.allFinite() && (w.array() > 0.0).all(); }

// Solves H d = -rhs on the free set with d_i = fixed_i on the clamped set (mask true = free):
// rows/columns of clamped entries are replaced by the identity (fixed-size, no allocation).
Vec4 solveOnFreeSet(const Mat4& H, const Vec4& rhs, const Vec4& fixed, const bool free[4]) {
  Mat4 Hm = H;
  Vec4 b = -rhs;
  for (int i = 0; i < 4; ++i) {
    if (free[i]) continue;
    for (int j = 0; j < 4; ++j)
      if (free[j]) b(j) -= H(j, i) * fixed(i);
  }
  for (int i = 0; i < 4; ++i) {
    if (free[i]) continue;
    Hm.row(i).setZero();
    Hm.col(i).setZero();
    Hm(i, i) = 1.0;
    b(i) = fixed(i);
  }
  return Hm.ldlt().solve(b);
}

// Box QP min 1/2 d^T H d + g^T d, lo <= d <= hi, H positive definite: projected Newton with an
// active set and a backtracking projected line search (Tassa et al. 2014, Alg. 1, 4-D case).
Vec4 boxQp(const Mat4& H, const Vec4& g, const Vec4& lo, const Vec4& hi, bool free[4]) {
  auto objective = [&](const Vec4& d) { return 0.5 * d.dot(H * d) + g.dot(d); };
  Vec4 d = Vec4::Zero().cwiseMax(lo).cwiseMin(hi);
  for (int i = 0; i < 4; ++i) free[i] = true;
  for (int it = 0; it < 10; ++it) {
    const Vec4 grad = H * d + g;
    bool changed = false;
    for (int i = 0; i < 4; ++i) {
      const bool clamped =
          (d(i) <= lo(i) + 1e-12 && grad(i) > 0.0) || (d(i) >= hi(i) - 1e-12 && grad(i) < 0.0);
      if (free[i] == clamped) changed = true;
      free[i] = !clamped;
    }
    Vec4 fixed = d;
    Vec4 target = solveOnFreeSet(H, g, fixed, free);
    const double f0 = objective(d);
    double step = 1.0;
    Vec4 candidate = d;
    bool improved = false;
    for (int ls = 0; ls < 10; ++ls, step *= 0.5) {
      candidate = (d + step * (target - d)).cwiseMax(lo).cwiseMin(hi);
      if (objective(candidate) <= f0 - 1e-14 * std::abs(f0)) {
        improved = true;
        break;
      }
    }
    if (!improved) break;
    const double moved = (candidate - d).norm();
    d = candidate;
    if (!changed && moved < 1e-10) break;
  }
  // Final free set for the feedback gain.
  const Vec4 grad = H * d + g;
  for (int i = 0; i < 4; ++i)
    free[i] = !((d(i) <= lo(i) + 1e-9 && grad(i) > 0.0) || (d(i) >= hi(i) - 1e-9 && grad(i) < 0.0));
  return d;
}
}  // namespace

const char* toString(MpcSummary::Termination t) {
  switch (t) {
    case MpcSummary::Termination::kConverged:
      return "converged";
    case MpcSummary::Termination::kMaxIterations:
      return "max_iterations";
    case MpcSummary::Termination::kNoProgress:
      return "no_progress";
    case MpcSummary::Termination::kFailure:
      return "failure";
  }
  return "unknown";
}

bool MpcOptions::isValid(std::string* why) const {
  if (horizon_steps < 2 || horizon_steps > 200)
    return fail(why, "horizon_steps: must be in 2..200");
  if (!(std::isfinite(step) && step > 0.0 && step <= 0.5))
    return fail(why, "step: must be in (0, 0.5] s");
  if (!positive3(position_weight)) return fail(why, "position_weight: must be > 0");
  if (!velocity_weight.allFinite() || (velocity_weight.array() < 0.0).any())
    return fail(why, "velocity_weight: must be >= 0");
  if (!attitude_weight.allFinite() || (attitude_weight.array() < 0.0).any())
    return fail(why, "attitude_weight: must be >= 0");
  if (!(std::isfinite(thrust_weight) && thrust_weight > 0.0))
    return fail(why, "thrust_weight: must be > 0");
  if (!positive3(rate_weight)) return fail(why, "rate_weight: must be > 0");
  if (!(std::isfinite(terminal_weight_scale) && terminal_weight_scale >= 1.0))
    return fail(why, "terminal_weight_scale: must be >= 1");
  if (max_iterations < 1 || max_iterations > 100)
    return fail(why, "max_iterations: must be in 1..100");
  if (!(std::isfinite(relative_cost_tolerance) && relative_cost_tolerance >= 0.0))
    return fail(why, "relative_cost_tolerance: must be >= 0");
  if (!(std::isfinite(regularization) && regularization >= 0.0))
    return fail(why, "regularization: must be >= 0");
  if (!(std::isfinite(speed_epsilon) && speed_epsilon > 0.0))
    return fail(why, "speed_epsilon: must be > 0");
  return true;
}

// ---------------------------------------------------------------------------------------------
// Ceres backend: one residual block over all N inputs (4N parameters) evaluating
// Mpc::residuals (analytic Jacobian by forward sensitivities).

struct Mpc::CeresBackend {
  class Cost final : public ceres::CostFunction {
   public:
    Cost(const Mpc* mpc, const ModelState* x0) : mpc_(mpc), x0_(x0) {
      const int n = mpc->options_.horizon_steps;
      set_num_residuals(13 * n);
      mutable_parameter_block_sizes()->push_back(4 * n);
    }
    bool Evaluate(double const* const* parameters, double* residuals,
                  double** jacobians) const override {
      const int n = mpc_->options_.horizon_steps;
      std::vector<Vec4> u(n);
      for (int k = 0; k < n; ++k) u[k] = Eigen::Map<const Vec4>(parameters[0] + 4 * k);
      Eigen::VectorXd r;
      Eigen::MatrixXd J;
      const bool need_j = jacobians && jacobians[0];
      mpc_->residuals(*x0_, u, &r, need_j ? &J : nullptr);
      Eigen::Map<Eigen::VectorXd>(residuals, 13 * n) = r;
      if (need_j)
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            jacobians[0], 13 * n, 4 * n) = J;
      return true;
    }

   private:
    const Mpc* mpc_;
    const ModelState* x0_;
  };

  CeresBackend(Mpc* mpc) {
    const int n = mpc->options_.horizon_steps;
    parameters.assign(4 * n, 0.0);
    ceres::Problem::Options problem_options;
    problem_options.enable_fast_removal = false;
    problem = std::make_unique<ceres::Problem>(problem_options);
    problem->AddResidualBlock(new Cost(mpc, &x0), nullptr, parameters.data());
    for (int k = 0; k < n; ++k)
      for (int i = 0; i < 4; ++i) {
        problem->SetParameterLowerBound(parameters.data(), 4 * k + i, mpc->u_min_(i));
        problem->SetParameterUpperBound(parameters.data(), 4 * k + i, mpc->u_max_(i));
      }
    solver_options.linear_solver_type = ceres::DENSE_QR;
    solver_options.minimizer_type = ceres::TRUST_REGION;
    solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    solver_options.max_num_iterations = mpc->options_.max_iterations;
    solver_options.function_tolerance = mpc->options_.relative_cost_tolerance;
    solver_options.logging_type = ceres::SILENT;
    solver_options.minimizer_progress_to_stdout = false;
    solver_options.num_threads = 1;
  }

  ModelState x0;
  std::vector<double> parameters;
  std::unique_ptr<ceres::Problem> problem;
  ceres::Solver::Options solver_options;
};

// ---------------------------------------------------------------------------------------------

Mpc::Mpc(const core::QuadrotorParams& params, const MpcOptions& options)
    : params_(params),
      options_(options),
      model_(params, options.speed_epsilon),
      flat_(params, options.speed_epsilon) {
  std::string why;
  if (!params.isValid(&why)) throw std::invalid_argument("QuadrotorParams." + why);
  if (!options.isValid(&why)) throw std::invalid_argument("MpcOptions." + why);
  if (!options.use_drag_model) {
    model_.disableDrag();
    core::QuadrotorParams no_drag = params;
    no_drag.drag = core::DragParams();
    flat_ = FlatReference(no_drag, options.speed_epsilon);
  }
  const double r = params.body_rate_max;
  u_min_ = Vec4(params.thrust_min, -r, -r, -r);
  u_max_ = Vec4(params.thrust_max, r, r, r);
  input_weight_ = Vec4(options.thrust_weight, options.rate_weight.x(), options.rate_weight.y(),
                       options.rate_weight.z());
  const int n = options.horizon_steps;
  reference_.resize(n + 1);
  u_ref_.assign(n, Vec4::Zero());
  u_.assign(n, Vec4::Zero());
  inputs_.resize(n);
  states_.resize(n + 1);
  if (options.solver == MpcOptions::Solver::kCeres) ceres_ = std::make_unique<CeresBackend>(this);
}

Mpc::~Mpc() = default;

void Mpc::setReference(std::shared_ptr<const core::PiecewisePolynomial> trajectory) {
  if (!trajectory || trajectory->empty())
    throw std::invalid_argument("Mpc::setReference: empty trajectory");
  reference_function_ = flat_.forTrajectory(std::move(trajectory));
}

void Mpc::setReference(ReferenceFunction reference) { reference_function_ = std::move(reference); }

void Mpc::reset() { has_solution_ = false; }

Vec9 Mpc::stateWeight(int k) const {
  Vec9 w;
  w << options_.position_weight, options_.velocity_weight, options_.attitude_weight;
  return k == options_.horizon_steps ? Vec9(options_.terminal_weight_scale * w) : w;
}

void Mpc::sampleReference(double t) {
  const int n = options_.horizon_steps;
  const double dt = options_.step;
  for (int k = 0; k <= n; ++k) reference_[k] = reference_function_(t + k * dt);
  // Inputs act over [t_k, t_k + dt]: feed-forward from the step midpoint.
  for (int k = 0; k < n; ++k) u_ref_[k] = reference_function_(t + (k + 0.5) * dt).input.vector();
}

void Mpc::warmStart(double t) {
  const int n = options_.horizon_steps;
  const double dt = options_.step;
  const bool usable = has_solution_ && t >= solution_time_ && t - solution_time_ < n * dt;
  std::vector<Vec4> shifted(n);
  for (int k = 0; k < n; ++k) {
    if (usable) {
      // The previous solution is piecewise constant on its own grid: shift it by t - t_prev and
      // extend its last input past the end.
      const int j =
          std::min(n - 1, static_cast<int>(std::floor((t + k * dt - solution_time_) / dt + 1e-9)));
      shifted[k] = u_[std::max(j, 0)];
    } else {
      shifted[k] = u_ref_[k];
    }
    shifted[k] = shifted[k].cwiseMax(u_min_).cwiseMin(u_max_);
  }
  u_ = std::move(shifted);
}

double Mpc::rollout(const ModelState& x0, const std::vector<Vec4>& u,
                    std::vector<ModelState>* states) const {
  const int n = options_.horizon_steps;
  double cost = 0.0;
  ModelState x = x0;
  if (states) (*states)[0] = x0;
  for (int k = 0; k < n; ++k) {
    x = model_.step(x, ModelInput::fromVector(u[k]), options_.step);
    if (states) (*states)[k + 1] = x;
    const Vec9 e = stateDifference(x, reference_[k + 1].state);
    const Vec4 du = u[k] - u_ref_[k];
    cost +=
        0.5 * (e.dot(stateWeight(k + 1).cwiseProduct(e)) + du.dot(input_weight_.cwiseProduct(du)));
  }
  return cost;
}

void Mpc::residuals(const ModelState& x0, const std::vector<Vec4>& u, Eigen::VectorXd* r,
                    Eigen::MatrixXd* J) const {
  const int n = options_.horizon_steps;
  const double dt = options_.step;
  std::vector<StateJacobian> A(J ? n : 0);
  std::vector<InputJacobian> B(J ? n : 0);
  std::vector<Mat9> G(J ? n : 0);  // d e_k / d dx_k
  const Vec4 sqrt_r = input_weight_.cwiseSqrt();
  r->resize(13 * n);
  ModelState x = x0;
  for (int k = 0; k < n; ++k) {
    x = model_.step(x, ModelInput::fromVector(u[k]), dt, J ? &A[k] : nullptr, J ? &B[k] : nullptr);
    const Vec9 e = stateDifference(x, reference_[k + 1].state);
    const Vec9 sqrt_w = stateWeight(k + 1).cwiseSqrt();
    r->segment<9>(9 * k) = sqrt_w.cwiseProduct(e);
    r->segment<4>(9 * n + 4 * k) = sqrt_r.cwiseProduct(u[k] - u_ref_[k]);
    if (J) {
      G[k].setIdentity();
      G[k].block<3, 3>(6, 6) = inverseRightJacobian(e.tail<3>());
      G[k] = sqrt_w.asDiagonal() * G[k];
    }
  }
  if (!J) return;
  J->setZero(13 * n, 4 * n);
  for (int j = 0; j < n; ++j) {
    Eigen::Matrix<double, 9, 4> S = B[j];  // d dx_{j+1} / d u_j
    for (int k = j; k < n; ++k) {
      if (k > j) S = A[k] * S;
      J->block<9, 4>(9 * k, 4 * j) = G[k] * S;
    }
    J->block<4, 4>(9 * n + 4 * j, 4 * j) = sqrt_r.asDiagonal();
  }
}

double Mpc::cost(const ModelState& x0, const std::vector<ModelInput>& inputs) const {
  std::vector<Vec4> u(inputs.size());
  for (size_t k = 0; k < inputs.size(); ++k) u[k] = inputs[k].vector();
  return rollout(x0, u, nullptr);
}

MpcSummary Mpc::solve(double t, const ModelState& x0, ModelInput* command) {
  const auto start = std::chrono::steady_clock::now();
  MpcSummary summary;
  if (!reference_function_) {
    summary.message = "no reference set";
    return summary;
  }
  if (!x0.p_world.allFinite() || !x0.v_world.allFinite() || !x0.world_q_body.coeffs().allFinite() ||
      !std::isfinite(t)) {
    summary.message = "non-finite state or time";
    return summary;
  }
  ModelState x_start = x0;
  x_start.world_q_body.normalize();
  sampleReference(t);
  const bool warm = has_solution_ && t >= solution_time_ &&
                    t - solution_time_ < options_.horizon_steps * options_.step;
  warmStart(t);
  summary =
      options_.solver == MpcOptions::Solver::kCeres ? solveCeres(x_start) : solveRiccati(x_start);
  summary.warm_started = warm;
  has_solution_ = summary.termination != MpcSummary::Termination::kFailure;
  solution_time_ = t;
  for (int k = 0; k < options_.horizon_steps; ++k) inputs_[k] = ModelInput::fromVector(u_[k]);
  rollout(x_start, u_, &states_);
  if (command) *command = inputs_[0];
  summary.solve_time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

MpcSummary Mpc::solveRiccati(const ModelState& x0) {
  const int n = options_.horizon_steps;
  const double dt = options_.step;
  MpcSummary summary;
  std::vector<ModelState> x(n + 1), x_new(n + 1);
  std::vector<StateJacobian> A(n);
  std::vector<InputJacobian> B(n);
  std::vector<Vec4> kff(n), u_new(n);
  std::vector<Mat49> K(n);
  const Mat4 R = input_weight_.asDiagonal();
  double cost = rollout(x0, u_, &x);
  summary.initial_cost = cost;
  summary.termination = MpcSummary::Termination::kMaxIterations;
  for (int iter = 0; iter < options_.max_iterations; ++iter) {
    // Linearise along the current rollout.
    for (int k = 0; k < n; ++k) model_.step(x[k], ModelInput::fromVector(u_[k]), dt, &A[k], &B[k]);
    // Backward Riccati pass (Gauss-Newton: quadratic model of the cost, linear dynamics).
    // Gauss-Newton terms of 1/2 e^T W e with de/ddx = G = diag(I, I, Jr^-1(e_attitude)).
    auto stateCost = [&](int k, Vec9* gradient, Mat9* hessian) {
      const Vec9 e = stateDifference(x[k], reference_[k].state);
      Mat9 G = Mat9::Identity();
      G.block<3, 3>(6, 6) = inverseRightJacobian(e.tail<3>());
      const Vec9 w = stateWeight(k);
      *gradient = G.transpose() * w.cwiseProduct(e);
      *hessian = G.transpose() * w.asDiagonal() * G;
    };
    Vec9 Vx;
    Mat9 Vxx;
    stateCost(n, &Vx, &Vxx);
    double expected_linear = 0.0, expected_quadratic = 0.0;
    for (int k = n - 1; k >= 0; --k) {
      const Vec4 Qu = R * (u_[k] - u_ref_[k]) + B[k].transpose() * Vx;
      Mat4 Quu = R + B[k].transpose() * Vxx * B[k];
      Quu.diagonal().array() += options_.regularization;
      const Mat49 Qux = B[k].transpose() * Vxx * A[k];
      Vec9 Qx = A[k].transpose() * Vx;
      Mat9 Qxx = A[k].transpose() * Vxx * A[k];
      if (k > 0) {
        Vec9 lx;
        Mat9 lxx;
        stateCost(k, &lx, &lxx);
        Qx += lx;
        Qxx += lxx;
      }
      bool free[4];
      kff[k] = boxQp(Quu, Qu, u_min_ - u_[k], u_max_ - u_[k], free);
      // Feedback only on free inputs: K_F = -Quu_FF^-1 Qux_F, clamped rows zero.
      for (int c = 0; c < 9; ++c) K[k].col(c) = solveOnFreeSet(Quu, Qux.col(c), Vec4::Zero(), free);
      Vx = Qx + K[k].transpose() * Quu * kff[k] + K[k].transpose() * Qu + Qux.transpose() * kff[k];
      Vxx = Qxx + K[k].transpose() * Quu * K[k] + K[k].transpose() * Qux + Qux.transpose() * K[k];
      Vxx = 0.5 * (Vxx + Vxx.transpose());
      expected_linear += kff[k].dot(Qu);
      expected_quadratic += 0.5 * kff[k].dot(Quu * kff[k]);
    }
    // Forward pass with backtracking line search on the nonlinear model.
    bool accepted = false;
    double new_cost = cost;
    for (double alpha : {1.0, 0.5, 0.25, 0.1}) {
      x_new[0] = x0;
      new_cost = 0.0;
      for (int k = 0; k < n; ++k) {
        const Vec9 dx = stateDifference(x_new[k], x[k]);
        u_new[k] = (u_[k] + alpha * kff[k] + K[k] * dx).cwiseMax(u_min_).cwiseMin(u_max_);
        x_new[k + 1] = model_.step(x_new[k], ModelInput::fromVector(u_new[k]), dt);
        const Vec9 e = stateDifference(x_new[k + 1], reference_[k + 1].state);
        const Vec4 du = u_new[k] - u_ref_[k];
        new_cost += 0.5 * (e.dot(stateWeight(k + 1).cwiseProduct(e)) +
                           du.dot(input_weight_.cwiseProduct(du)));
      }
      if (std::isfinite(new_cost) && new_cost < cost) {
        accepted = true;
        break;
      }
    }
    summary.iterations = iter + 1;
    if (!accepted) {
      summary.termination = MpcSummary::Termination::kNoProgress;
      break;
    }
    const double decrease = cost - new_cost;
    u_.swap(u_new);
    x.swap(x_new);
    cost = new_cost;
    if (decrease <= options_.relative_cost_tolerance * std::max(cost, 1e-12) ||
        -(expected_linear + expected_quadratic) <= options_.relative_cost_tolerance * cost) {
      summary.termination = MpcSummary::Termination::kConverged;
      break;
    }
  }
  summary.final_cost = cost;
  if (!std::isfinite(cost)) summary.termination = MpcSummary::Termination::kFailure;
  return summary;
}

MpcSummary Mpc::solveCeres(const ModelState& x0) {
  const int n = options_.horizon_steps;
  ceres_->x0 = x0;
  for (int k = 0; k < n; ++k) Eigen::Map<Vec4>(ceres_->parameters.data() + 4 * k) = u_[k];
  ceres::Solver::Summary s;
  ceres::Solve(ceres_->solver_options, ceres_->problem.get(), &s);
  MpcSummary summary;
  summary.iterations = static_cast<int>(s.iterations.size()) - 1;  // iteration 0 is the start
  summary.initial_cost = s.initial_cost;
  summary.final_cost = s.final_cost;
  summary.message = s.message;
  switch (s.termination_type) {
    case ceres::CONVERGENCE:
      summary.termination = MpcSummary::Termination::kConverged;
      break;
    case ceres::NO_CONVERGENCE:
      summary.termination = MpcSummary::Termination::kMaxIterations;
      break;
    default:
      summary.termination = MpcSummary::Termination::kFailure;
  }
  for (int k = 0; k < n; ++k) u_[k] = Eigen::Map<const Vec4>(ceres_->parameters.data() + 4 * k);
  return summary;
}

}  // namespace racer::control
