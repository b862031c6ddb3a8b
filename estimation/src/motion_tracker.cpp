#include "racer/estimation/motion_tracker.h"

#include <Eigen/Cholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "racer/estimation/motion_models.h"
#include "racer/estimation/prediction.h"

namespace racer::estimation {
namespace {
constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kLog2Pi = 1.8378770664093453;  // log(2 pi)
// Scored squared Mahalanobis distances are capped here (a 5-sigma miss): one grossly wrong
// prediction (a fit before its period was known, a detection the association let through)
// must not outweigh many good ones for several forgetting time constants. This is the
// log-likelihood of a Gaussian with an outlier floor.
constexpr double kMaxScoredMahalanobis = 25.0;

bool fail(std::string* why, const char* msg) {
  if (why) *why = msg;
  return false;
}
bool finiteNonNegative(double x) { return std::isfinite(x) && x >= 0.0; }
bool finitePositive(double x) { return std::isfinite(x) && x > 0.0; }
}  // namespace

const char* toString(MotionModel model) {
  switch (model) {
    case MotionModel::kConstantVelocity:
      return "constant_velocity";
    case MotionModel::kHarmonic:
      return "harmonic";
    case MotionModel::kStatic:
      return "static";
    case MotionModel::kBackAndForth:
      return "back_and_forth";
    case MotionModel::kSinusoid:
      return "sinusoid";
    case MotionModel::kCircle:
      return "circle";
  }
  return "unknown";
}

bool MotionBounds::isValid(std::string* why) const {
  if (!finiteNonNegative(max_speed)) return fail(why, "max_speed: must be >= 0 (0: unknown)");
  if (!finiteNonNegative(max_excursion))
    return fail(why, "max_excursion: must be >= 0 (0: unknown)");
  return true;
}

bool MotionTrackerOptions::isValid(std::string* why) const {
  for (double q : cv_acceleration_psds)
    if (!finiteNonNegative(q)) return fail(why, "cv_acceleration_psds: must all be >= 0");
  if (cv_acceleration_psds.empty() && !enable_harmonic && !enable_static &&
      !enable_back_and_forth && !enable_sinusoid && !enable_circle)
    return fail(why, "cv_acceleration_psds: empty while every other model is disabled (no model)");
  if (!finiteNonNegative(cv_velocity_time_constant))
    return fail(why, "cv_velocity_time_constant: must be >= 0");
  if (!finitePositive(initial_speed_std)) return fail(why, "initial_speed_std: must be > 0");
  if (!finiteNonNegative(initial_motion_std)) return fail(why, "initial_motion_std: must be >= 0");
  if (num_harmonics < 1 || num_harmonics > 8) return fail(why, "num_harmonics: must be in 1..8");
  if (!finitePositive(min_period)) return fail(why, "min_period: must be > 0");
  if (!std::isfinite(max_period) || max_period < min_period)
    return fail(why, "max_period: must be >= min_period");
  if (num_frequency_hypotheses < 1 || num_frequency_hypotheses > 64)
    return fail(why, "num_frequency_hypotheses: must be in 1..64");
  if (!finiteNonNegative(center_psd)) return fail(why, "center_psd: must be >= 0");
  if (!finiteNonNegative(coefficient_psd)) return fail(why, "coefficient_psd: must be >= 0");
  if (!finiteNonNegative(omega_psd)) return fail(why, "omega_psd: must be >= 0");
  if (!finitePositive(likelihood_time_constant))
    return fail(why, "likelihood_time_constant: must be > 0");
  if (!finiteNonNegative(validation_horizon)) return fail(why, "validation_horizon: must be >= 0");
  if (!finiteNonNegative(static_psd)) return fail(why, "static_psd: must be >= 0");
  if (!finitePositive(window_duration)) return fail(why, "window_duration: must be > 0");
  if (!finitePositive(min_fit_span) || min_fit_span > window_duration)
    return fail(why, "min_fit_span: must be in (0, window_duration]");
  if (!finitePositive(refit_interval)) return fail(why, "refit_interval: must be > 0");
  if (num_period_grid < 4 || num_period_grid > 512)
    return fail(why, "num_period_grid: must be in 4..512");
  if (!finiteNonNegative(model_drift_speed)) return fail(why, "model_drift_speed: must be >= 0");
  if (!finiteNonNegative(min_selectable_cycles))
    return fail(why, "min_selectable_cycles: must be >= 0");
  if (!finitePositive(robust_threshold)) return fail(why, "robust_threshold: must be > 0");
  if (!finitePositive(max_consistent_chi_square))
    return fail(why, "max_consistent_chi_square: must be > 0");
  if (!finiteNonNegative(bound_saturation_std))
    return fail(why, "bound_saturation_std: must be >= 0");
  std::string inner;
  if (!bounds.isValid(&inner)) {
    if (why) *why = "bounds." + inner;
    return false;
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// KalmanMotionFilter: EKF predict / Joseph-form update (Bar-Shalom et al. 2001, §5.2,
// eq. 5.2.3-18).

void KalmanMotionFilter::predictTo(double t) {
  const double dt = t - t_;
  if (!(dt > 0.0)) return;
  Eigen::MatrixXd F, Q;
  propagate(dt, &x_, &F, &Q);
  // F is sparse (identity, rotation blocks, one omega column): O(nnz n) instead of O(n^3).
  const Eigen::SparseMatrix<double> Fs = F.sparseView();
  const Eigen::MatrixXd FP = Fs * P_;
  P_ = FP * Fs.transpose();
  P_ += Q;
  P_ = 0.5 * (P_ + P_.transpose());
  t_ = t;
  normaliseState();
}

void KalmanMotionFilter::predictPosition(double t, Eigen::Vector3d* mean,
                                         Eigen::Matrix3d* covariance) const {
  const Eigen::MatrixXd H = measurementMatrix();
  const double dt = t - t_;
  if (!(dt > 0.0)) {
    if (mean) *mean = H * x_;
    if (covariance) *covariance = H * P_ * H.transpose();
    return;
  }
  Eigen::VectorXd x = x_;
  Eigen::MatrixXd F, Q;
  propagate(dt, &x, &F, &Q);
  if (mean) *mean = H * x;
  if (covariance) {
    const Eigen::MatrixXd HF = H * F;
    *covariance = HF * P_ * HF.transpose() + H * Q * H.transpose();
  }
}

double KalmanMotionFilter::update(const Eigen::Vector3d& z_world, const Eigen::Matrix3d& R_world) {
  const Eigen::MatrixXd H = measurementMatrix();
  const Eigen::Vector3d y = z_world - H * x_;
  const Eigen::MatrixXd PHt = P_ * H.transpose();
  Eigen::Matrix3d S = H * PHt + R_world;
  S = 0.5 * (S + S.transpose());
  const Eigen::LLT<Eigen::Matrix3d> llt(S);
  if (llt.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
  const Eigen::MatrixXd K = llt.solve(PHt.transpose()).transpose();  // P H^T S^-1
  x_ += K * y;
  // Joseph form (I - K H) P (I - K H)^T + K R K^T expanded with P H^T and S = H P H^T + R:
  // P - K (P H^T)^T - (P H^T) K^T + K S K^T, O(n^2) instead of O(n^3).
  const Eigen::MatrixXd KS = K * S;
  P_ += -K * PHt.transpose() - PHt * K.transpose() + KS * K.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
  normaliseState();
  const Eigen::Matrix3d L = llt.matrixL();
  const double log_det = 2.0 * L.diagonal().array().log().sum();
  const double maha = std::min(y.dot(llt.solve(y)), kMaxScoredMahalanobis);
  return -0.5 * (maha + log_det + 3.0 * kLog2Pi);
}

// ---------------------------------------------------------------------------------------------
// Constant velocity: x = (p, v); discrete white-noise-acceleration model with
// Q = q [dt^3/3 I, dt^2/2 I; dt^2/2 I, dt I] (Bar-Shalom et al. 2001, eq. 6.2.3-8).

ConstantVelocityFilter::ConstantVelocityFilter(double t0, const Eigen::Vector3d& position_world,
                                               double position_std, double speed_std,
                                               double acceleration_psd,
                                               double velocity_time_constant)
    : acceleration_psd_(acceleration_psd),
      velocity_time_constant_(velocity_time_constant > 0.0 ? velocity_time_constant
                                                           : ConstantVelocityPrediction::kNoDecay) {
  t_ = t0;
  x_ = Eigen::VectorXd::Zero(6);
  x_.head<3>() = position_world;
  P_ = Eigen::MatrixXd::Zero(6, 6);
  P_.topLeftCorner<3, 3>().diagonal().setConstant(position_std * position_std);
  P_.bottomRightCorner<3, 3>().diagonal().setConstant(speed_std * speed_std);
}

std::unique_ptr<MotionFilter> ConstantVelocityFilter::clone() const {
  return std::make_unique<ConstantVelocityFilter>(*this);
}

UncertainPredictionPtr ConstantVelocityFilter::uncertainPrediction() const {
  const Eigen::Matrix<double, 6, 6> P = P_;
  return std::make_shared<ConstantVelocityPrediction>(t_, x_.head<3>(), x_.tail<3>(), P,
                                                      acceleration_psd_, velocity_time_constant_);
}

void ConstantVelocityFilter::propagate(double dt, Eigen::VectorXd* x, Eigen::MatrixXd* F,
                                       Eigen::MatrixXd* Q) const {
  x->head<3>() += dt * x->tail<3>();
  F->setIdentity(6, 6);
  F->topRightCorner<3, 3>().diagonal().setConstant(dt);
  const double q = acceleration_psd_;
  Q->setZero(6, 6);
  Q->topLeftCorner<3, 3>().diagonal().setConstant(q * dt * dt * dt / 3.0);
  Q->topRightCorner<3, 3>().diagonal().setConstant(q * dt * dt / 2.0);
  Q->bottomLeftCorner<3, 3>().diagonal().setConstant(q * dt * dt / 2.0);
  Q->bottomRightCorner<3, 3>().diagonal().setConstant(q * dt);
}

Eigen::MatrixXd ConstantVelocityFilter::measurementMatrix() const {
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, 6);
  H.leftCols<3>().setIdentity();
  return H;
}

// ---------------------------------------------------------------------------------------------
// Harmonic EKF.

HarmonicFilter::HarmonicFilter(double t0, const Eigen::Vector3d& center_world, double center_std,
                               double amplitude_std, double omega, double omega_std,
                               int num_harmonics, const MotionTrackerOptions& options)
    : num_harmonics_(num_harmonics),
      center_psd_(options.center_psd),
      coefficient_psd_(options.coefficient_psd),
      omega_psd_(options.omega_psd) {
  // Keep omega within a factor 2 of the bank's range: outside it the model is unidentifiable
  // (omega -> 0 is a random walk of the centre; large omega aliases at the detection rate).
  omega_min_ = 0.5 * kTwoPi / options.max_period;
  omega_max_ = 2.0 * kTwoPi / options.min_period;
  const int n = stateSize(num_harmonics);
  t_ = t0;
  x_ = Eigen::VectorXd::Zero(n);
  x_.head<3>() = center_world;
  x_(n - 1) = omega;
  P_ = Eigen::MatrixXd::Zero(n, n);
  P_.topLeftCorner<3, 3>().diagonal().setConstant(center_std * center_std);
  for (int k = 1; k <= num_harmonics; ++k) {
    // Fourier coefficients of a periodic motion with a kink per half period (a triangle wave)
    // fall as 1/k^2; smoother motions faster. The prior and random walk use that decay.
    const double s = amplitude_std / (k * k);
    P_.block(3 + 6 * (k - 1), 3 + 6 * (k - 1), 6, 6).diagonal().setConstant(s * s);
  }
  P_(n - 1, n - 1) = omega_std * omega_std;
}

std::unique_ptr<MotionFilter> HarmonicFilter::clone() const {
  return std::make_unique<HarmonicFilter>(*this);
}

UncertainPredictionPtr HarmonicFilter::uncertainPrediction() const {
  std::vector<Eigen::Vector3d> d(num_harmonics_), e(num_harmonics_);
  for (int k = 0; k < num_harmonics_; ++k) {
    d[k] = x_.segment<3>(3 + 6 * k);
    e[k] = x_.segment<3>(6 + 6 * k);
  }
  return std::make_shared<HarmonicPrediction>(t_, x_.head<3>(), omega(), std::move(d), std::move(e),
                                              P_, center_psd_, coefficient_psd_, omega_psd_);
}

Eigen::VectorXd HarmonicFilter::transition(const Eigen::VectorXd& x, double dt, int num_harmonics,
                                           Eigen::MatrixXd* jacobian) {
  const int n = stateSize(num_harmonics);
  const double omega = x(n - 1);
  Eigen::VectorXd out = x;
  if (jacobian) jacobian->setIdentity(n, n);
  for (int k = 1; k <= num_harmonics; ++k) {
    const int id = 3 + 6 * (k - 1), ie = id + 3;
    const double angle = k * omega * dt;
    const double c = std::cos(angle), s = std::sin(angle);
    const Eigen::Vector3d d = x.segment<3>(id), e = x.segment<3>(ie);
    const Eigen::Vector3d d_new = c * d + s * e;
    const Eigen::Vector3d e_new = -s * d + c * e;
    out.segment<3>(id) = d_new;
    out.segment<3>(ie) = e_new;
    if (jacobian) {
      Eigen::MatrixXd& J = *jacobian;
      J.block<3, 3>(id, id).diagonal().setConstant(c);
      J.block<3, 3>(id, ie).diagonal().setConstant(s);
      J.block<3, 3>(ie, id).diagonal().setConstant(-s);
      J.block<3, 3>(ie, ie).diagonal().setConstant(c);
      // d(angle)/d(omega) = k dt; d/d(angle) of the rotation maps (d', e') to (e', -d').
      J.block<3, 1>(id, n - 1) = k * dt * e_new;
      J.block<3, 1>(ie, n - 1) = -k * dt * d_new;
    }
  }
  return out;
}

void HarmonicFilter::propagate(double dt, Eigen::VectorXd* x, Eigen::MatrixXd* F,
                               Eigen::MatrixXd* Q) const {
  *x = transition(*x, dt, num_harmonics_, F);
  const int n = stateSize(num_harmonics_);
  Q->setZero(n, n);
  Q->diagonal().head<3>().setConstant(center_psd_ * dt);
  for (int k = 1; k <= num_harmonics_; ++k)
    Q->diagonal().segment(3 + 6 * (k - 1), 6).setConstant(coefficient_psd_ * dt / (k * k * k * k));
  (*Q)(n - 1, n - 1) = omega_psd_ * dt;
}

Eigen::MatrixXd HarmonicFilter::measurementMatrix() const {
  const int n = stateSize(num_harmonics_);
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(3, n);
  H.leftCols<3>().setIdentity();
  for (int k = 0; k < num_harmonics_; ++k) H.block<3, 3>(0, 3 + 6 * k).setIdentity();
  return H;
}

void HarmonicFilter::normaliseState() {
  double& omega = x_(stateSize(num_harmonics_) - 1);
  omega = std::clamp(omega, omega_min_, omega_max_);
}

// ---------------------------------------------------------------------------------------------
// MotionTracker.

MotionTracker::MotionTracker(const Eigen::Vector3d& prior_position_world, double prior_std,
                             double t0, const MotionTrackerOptions& options)
    : options_(options), t_(t0) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("MotionTrackerOptions." + why);
  if (!(prior_std > 0.0) || !prior_position_world.allFinite())
    throw std::invalid_argument("MotionTracker: prior_std must be > 0 and the prior finite");
  const double position_std = std::hypot(prior_std, options.initial_motion_std);
  if (options.enable_static)
    filters_.push_back(
        std::make_unique<StaticFilter>(t0, prior_position_world, position_std, options.static_psd));
  for (double q : options.cv_acceleration_psds)
    filters_.push_back(std::make_unique<ConstantVelocityFilter>(
        t0, prior_position_world, position_std, options.initial_speed_std, q,
        options.cv_velocity_time_constant));
  if (options.enable_harmonic) {
    const int m = options.num_frequency_hypotheses;
    const double ratio =
        m > 1 ? std::pow(options.max_period / options.min_period, 1.0 / (m - 1)) : 1.5;
    for (int i = 0; i < m; ++i) {
      const double period = options.min_period * std::pow(ratio, i);
      const double omega = kTwoPi / period;
      // Half the spacing between neighbouring hypotheses as the std of the frequency prior.
      const double omega_std = 0.5 * omega * (ratio - 1.0);
      filters_.push_back(std::make_unique<HarmonicFilter>(
          t0, prior_position_world, prior_std, std::max(options.initial_motion_std, 1e-3), omega,
          omega_std, options.num_harmonics, options));
    }
  }
  const PeriodicShape shapes[3] = {PeriodicShape::kBackAndForth, PeriodicShape::kSinusoid,
                                   PeriodicShape::kCircle};
  const bool enabled[3] = {options.enable_back_and_forth, options.enable_sinusoid,
                           options.enable_circle};
  for (int i = 0; i < 3; ++i)
    if (enabled[i])
      filters_.push_back(std::make_unique<PeriodicWindowFilter>(shapes[i], t0, prior_position_world,
                                                                prior_std, options));
  scores_.assign(filters_.size(), 0.0);
  history_.resize(filters_.size());
  for (const auto& f : filters_) was_selectable_.push_back(f->selectable());
}

MotionTracker::MotionTracker(const MotionTracker& other)
    : options_(other.options_),
      scores_(other.scores_),
      was_selectable_(other.was_selectable_),
      selected_(other.selected_),
      t_(other.t_),
      num_updates_(other.num_updates_) {
  for (const auto& f : other.filters_) filters_.push_back(f->clone());
  history_ = other.history_;  // immutable predictions, shared
}

MotionTracker& MotionTracker::operator=(const MotionTracker& other) {
  if (this != &other) *this = MotionTracker(other);
  return *this;
}

bool MotionTracker::update(const PositionMeasurement& m) {
  if (!(m.t >= t_) || !m.position_world.allFinite() || !m.covariance_world.allFinite())
    return false;
  const double decay = std::exp(-(m.t - t_) / options_.likelihood_time_constant);
  for (size_t i = 0; i < filters_.size(); ++i) {
    filters_[i]->predictTo(m.t);
    double log_likelihood = filters_[i]->update(m.position_world, m.covariance_world);
    const double h = options_.validation_horizon;
    if (h > 0.0) {
      auto& history = history_[i];
      // Keep the newest snapshot at or before t - h at the front.
      while (history.size() >= 2 && history[1]->referenceTime() <= m.t - h) history.pop_front();
      if (!history.empty() && m.t - history.front()->referenceTime() >= 0.5 * h) {
        const Eigen::Vector3d mean = history.front()->position(m.t);
        const Eigen::Matrix3d cov = history.front()->positionCovariance(m.t);
        const Eigen::Matrix3d S = cov + m.covariance_world;
        const Eigen::LLT<Eigen::Matrix3d> llt(S);
        if (llt.info() == Eigen::Success) {
          const Eigen::Vector3d y = m.position_world - mean;
          const Eigen::Matrix3d L = llt.matrixL();
          log_likelihood += -0.5 * (std::min(y.dot(llt.solve(y)), kMaxScoredMahalanobis) +
                                    2.0 * L.diagonal().array().log().sum() + 3.0 * kLog2Pi);
        }
      }
      history.push_back(filters_[i]->uncertainPrediction());
    }
    scores_[i] = decay * scores_[i] + log_likelihood;
  }
  int best = -1;
  for (size_t i = 0; i < filters_.size(); ++i)
    if (filters_[i]->selectable() && (best < 0 || scores_[i] > scores_[best]))
      best = static_cast<int>(i);
  // A model that was not selectable yet (a periodic fit waiting for its window) predicted
  // with its wide prior until now; that says nothing against the fit it now has. It enters
  // with the score of the best model that was selectable before it (equal prior odds).
  if (best >= 0)
    for (size_t i = 0; i < filters_.size(); ++i) {
      const bool now = filters_[i]->selectable();
      if (now && !was_selectable_[i] && static_cast<int>(i) != best) {
        double reference = -std::numeric_limits<double>::infinity();
        for (size_t j = 0; j < filters_.size(); ++j)
          if (was_selectable_[j]) reference = std::max(reference, scores_[j]);
        if (std::isfinite(reference)) scores_[i] = std::max(scores_[i], reference);
      }
    }
  for (size_t i = 0; i < filters_.size(); ++i) was_selectable_[i] = filters_[i]->selectable();
  best = -1;
  for (size_t i = 0; i < filters_.size(); ++i)
    if (filters_[i]->selectable() && (best < 0 || scores_[i] > scores_[best]))
      best = static_cast<int>(i);
  // Published bounds fix the periodic fits' amplitude and period (bound_saturation_std): a
  // fit that explains its window to the detection noise extrapolates the motion, while the
  // one-step scores above favour the CV filters, which follow only the current slope (on the
  // default track's short looks the CV filters were selected 70-100 % of the time against
  // 0.5 s errors 2-5 x the right periodic fit's). The best-fitting consistent periodic model
  // is selected then.
  const MotionBounds& bounds = options_.bounds;
  if (options_.bound_saturation_std > 0.0 && bounds.max_excursion > 0.0 && bounds.max_speed > 0.0) {
    int periodic = -1;
    double best_chi2 = options_.max_consistent_chi_square;
    for (size_t i = 0; i < filters_.size(); ++i) {
      const auto* f = dynamic_cast<const PeriodicWindowFilter*>(filters_[i].get());
      // Only a fit whose turning point is in the data (require_turning_point; obstacles about
      // their published centre need none): before it, the fit's turning points are placed by
      // the prior map's centre (2 m off) and the CV / harmonic scores decide (selecting such
      // fits cost 15 more G2 failures in 101 closed-loop runs).
      if (!f || !f->selectable() || (options_.require_turning_point && !f->turningPointObserved()))
        continue;
      const double chi2 = f->windowChiSquarePerDof();
      if (chi2 <= best_chi2) best_chi2 = chi2, periodic = static_cast<int>(i);
    }
    if (periodic >= 0) best = periodic;
  }
  if (best >= 0) selected_ = best;
  t_ = m.t;
  ++num_updates_;
  return true;
}

void MotionTracker::predictPosition(double t, Eigen::Vector3d* mean,
                                    Eigen::Matrix3d* covariance) const {
  filters_[selected_]->predictPosition(t, mean, covariance);
}

double MotionTracker::mahalanobisSquared(const PositionMeasurement& m) const {
  // The selected model, or a constant-velocity filter when it explains the detection better:
  // early on a static or periodic fit can be confidently wrong about a point that starts to
  // move, and association must not lose the track then (the CV filters are the bank's
  // general-purpose fallback, as before the explicit models existed). Only while the track is
  // observed: a stale track's CV covariance grows fast, and it would take other objects'
  // detections.
  constexpr double kFallbackAge = 0.5;  // s since the last update
  auto distance = [&m](const MotionFilter& f) {
    Eigen::Vector3d mean;
    Eigen::Matrix3d cov;
    f.predictPosition(m.t, &mean, &cov);
    const Eigen::Matrix3d S = cov + m.covariance_world;
    const Eigen::LLT<Eigen::Matrix3d> llt(S);
    if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
    const Eigen::Vector3d y = m.position_world - mean;
    return y.dot(llt.solve(y));
  };
  double best = distance(*filters_[selected_]);
  if (num_updates_ == 0 || m.t - t_ > kFallbackAge) return best;
  for (const auto& f : filters_)
    if (f->model() == MotionModel::kConstantVelocity) best = std::min(best, distance(*f));
  return best;
}

core::TimeFunctionPtr MotionTracker::prediction() const {
  return filters_[selected_]->prediction();
}

UncertainPredictionPtr MotionTracker::uncertainPrediction() const {
  return filters_[selected_]->uncertainPrediction();
}

}  // namespace racer::estimation
