#pragma once
// Tracking of one moving point (a gate or obstacle centre) with a bank of motion models: a
// static and constant-velocity Kalman filters, explicit periodic models (back-and-forth
// triangle wave, sinusoid and circle along / in a fitted axis / plane, with period and phase
// fitted online over a sliding window of detections, motion_models.h) and harmonic EKFs (one
// per initial frequency hypothesis) whose state carries the oscillation centre, Fourier
// coefficients and the angular frequency. The model with the highest exponentially-forgotten
// predictive log-likelihood is selected for prediction (multiple-model selection, Bar-Shalom,
// Li & Kirubarajan 2001, ch. 11). Every prediction carries its position covariance.

#include <Eigen/Core>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "racer/core/time_function.h"
#include "racer/estimation/prediction.h"

namespace racer::estimation {

/// A position measurement in the world frame (e.g. a detected gate centre).
struct PositionMeasurement {
  double t = 0.0;                                                           ///< absolute time, s
  Eigen::Vector3d position_world = Eigen::Vector3d::Zero();                 ///< m
  Eigen::Matrix3d covariance_world = Eigen::Matrix3d::Identity() * 0.0025;  ///< m^2, SPD
};

enum class MotionModel {
  kConstantVelocity,
  kHarmonic,
  kStatic,
  kBackAndForth,  ///< triangle wave along an axis
  kSinusoid,      ///< sinusoid along an axis
  kCircle,        ///< uniform circular motion in a plane
};
const char* toString(MotionModel model);

/// What a published map may say about a moving object (0: not known).
struct MotionBounds {
  double max_speed = 0.0;      ///< m/s, >= 0: bound on the object's speed
  double max_excursion = 0.0;  ///< m, >= 0: bound on its distance from its motion centre
  bool isValid(std::string* why) const;
};

struct MotionTrackerOptions {
  // --- constant-velocity model (white-noise acceleration, Bar-Shalom et al. 2001 §6.3.2)
  /// q of each CV filter in the bank: power spectral density of the white acceleration,
  /// m^2/s^3. A near-constant-velocity filter (small q, precise for steady motion) and a
  /// manoeuvring one (large q, follows pushes and unmodelled motion).
  std::vector<double> cv_acceleration_psds{1e-3, 1.0};
  /// s, >= 0: the CV predictions' velocity decays with this time constant over the horizon
  /// (ConstantVelocityPrediction); 0: constant velocity. GateTracks sets max_excursion /
  /// max_speed for a gate with published bounds: it cannot keep going.
  double cv_velocity_time_constant = 0.0;
  // --- prior
  double initial_speed_std = 2.0;  ///< m/s: prior std of the point's velocity (CV model)
  /// m: how far the point may be from its map centre because it moves (amplitude scale). Added
  /// in quadrature to the map's prior uncertainty for the initial position covariance.
  double initial_motion_std = 1.0;
  // --- harmonic models (on by default: in closed loop on the default track, seeds 101-110,
  // the explicit models alone passed the moving gates G2 precisely but missed the sinusoid
  // gate G4, seen for a third of its period, in most runs; with the harmonic EKFs as well, 7
  // of 10 complete. The explicit models alone predict better in the synthetic tests.)
  bool enable_harmonic = true;
  int num_harmonics = 5;              ///< K >= 1 Fourier terms (K = 1: the plain harmonic model)
  double min_period = 1.0;            ///< s: shortest period of the frequency bank (> 0)
  double max_period = 10.0;           ///< s: longest period of the frequency bank (> min_period)
  int num_frequency_hypotheses = 16;  ///< >= 1 harmonic EKFs, periods log-spaced in the range
  double center_psd = 1e-5;           ///< m^2/s: random walk of the oscillation centre
  double coefficient_psd = 1e-4;      ///< m^2/s: random walk of the k-th coefficient is this / k^4
  double omega_psd = 1e-5;            ///< (rad/s)^2/s: random walk of the angular frequency
  // --- static model
  bool enable_static = true;
  double static_psd = 1e-6;  ///< m^2/s: random walk of a static point (drift of the map frame)
  // --- explicit periodic models fitted over a sliding window (motion_models.h)
  bool enable_back_and_forth = true;
  bool enable_sinusoid = true;
  bool enable_circle = true;
  double window_duration = 8.0;  ///< s: detections older than this are forgotten (> 0)
  /// s: time span of detections before a periodic model is fitted at all (> 0).
  double min_fit_span = 0.6;
  /// s: the period and phase are searched from scratch (period grid, then Gauss-Newton) this
  /// often, and at every reversal detected in the data; between searches each detection
  /// refines the previous fit (warm-started Gauss-Newton).
  double refit_interval = 0.5;
  int num_period_grid = 48;  ///< >= 4 candidate periods of the search, log-spaced in the range
  /// m/s: drift of a periodic model's prediction from the unmodelled part of the motion; the
  /// prediction covariance grows by (this * horizon)^2 on top of the fitted parameters'.
  double model_drift_speed = 0.05;
  /// Huber threshold of the window fits in standard deviations (> 0): detections further
  /// from the fit are down-weighted (clutter that passed association).
  double robust_threshold = 3.0;
  /// A periodic model is only selected once its detections span this fraction of its fitted
  /// period (>= 0): from less, period and phase are guesses, and the static / CV models
  /// predict the next second more safely (a gate seen for a third of a period, in closed loop).
  /// 0 (off) by default: 0.5 did not help G4 in closed loop and cost G2 runs.
  double min_selectable_cycles = 0.0;
  /// Published bounds: the fitted amplitude is clamped to max_excursion, the speed implied by
  /// amplitude and period to max_speed.
  MotionBounds bounds;
  /// Relative std (>= 0) of the periodic fits' prior that the motion reaches its published
  /// bounds: amplitude = max_excursion and peak speed = max_speed (an organiser publishes the
  /// range a gate moves over and its speed). With both bounds this fixes the period of every
  /// shape (triangle 4 A / v, sinusoid and circle 2 pi A / v), which a look of a third of a
  /// period cannot identify: on the default track's G2 (1.3 s looks, 3 s period) the 0.5 s
  /// error fell from median 0.57 / p95 1.72 m to the values in short_window_test. A motion
  /// that stays inside looser bounds overrides the prior once the window spans its turning
  /// points. 0 disables (amplitude ~ N(0, max_excursion^2) then).
  double bound_saturation_std = 0.05;
  /// With both bounds published and bound_saturation_std > 0: a periodic fit whose window
  /// chi-square per degree of freedom is at most this (> 0) is consistent, and the best such
  /// fit is selected over the scores (see MotionTracker::update).
  double max_consistent_chi_square = 2.0;
  /// The consistent fit above is selected only once its turning point is in the data
  /// (PeriodicWindowFilter::turningPointObserved): a gate's prior centre can be metres off, and
  /// before a turning point is seen the fit's turning points are placed by it. false: any
  /// consistent fit, for a point whose motion centre is published precisely (an obstacle of
  /// the map): a fit at the published bounds about a known centre is pinned by one look between
  /// turning points.
  bool require_turning_point = true;
  // --- model selection
  /// s: time constant of the exponential forgetting of each model's summed innovation
  /// log-likelihood (score <- exp(-dt/T) score + log N(innovation; 0, S)).
  double likelihood_time_constant = 3.0;
  /// s: each update also scores each model's prediction made about this long ago (from a kept
  /// snapshot) against the new measurement, log N(z; H x(t | t - h), H P(t | t - h) H^T + R),
  /// so that selection rewards the long-horizon accuracy the planner needs, not only the
  /// one-step fit (which flexible models win by following noise). 0 disables.
  double validation_horizon = 1.0;

  /// False with a reason naming the field when an option is out of range.
  bool isValid(std::string* why) const;
};

/// Common interface of the bank's models.
class MotionFilter {
 public:
  virtual ~MotionFilter() = default;
  virtual MotionModel model() const = 0;
  virtual std::unique_ptr<MotionFilter> clone() const = 0;
  /// Closed-form prediction of the current estimate as a function of absolute time, with the
  /// covariance of the predicted position.
  virtual UncertainPredictionPtr uncertainPrediction() const = 0;
  core::TimeFunctionPtr prediction() const { return uncertainPrediction(); }

  double time() const { return t_; }
  /// Propagates the estimate to absolute time t (no-op when t <= time()).
  virtual void predictTo(double t) = 0;
  /// Predicted position mean and covariance at t without changing the filter.
  virtual void predictPosition(double t, Eigen::Vector3d* mean,
                               Eigen::Matrix3d* covariance) const = 0;
  /// Measurement update at time(); returns the predictive log-likelihood log N(z; H x, S) of
  /// the measurement before it was used.
  virtual double update(const Eigen::Vector3d& z_world, const Eigen::Matrix3d& R_world) = 0;
  /// False while the model must not be selected for prediction (it is still scored).
  virtual bool selectable() const { return true; }

 protected:
  double t_ = 0.0;
};

/// EKF with linear position measurement H x.
class KalmanMotionFilter : public MotionFilter {
 public:
  const Eigen::VectorXd& state() const { return x_; }
  const Eigen::MatrixXd& covariance() const { return P_; }

  void predictTo(double t) override;
  void predictPosition(double t, Eigen::Vector3d* mean, Eigen::Matrix3d* covariance) const override;
  /// Joseph-form measurement update; returns the innovation log-likelihood log N(y; 0, S).
  double update(const Eigen::Vector3d& z_world, const Eigen::Matrix3d& R_world) override;

  /// Discrete transition over dt: x <- f(x, dt), F = df/dx, Q = process noise.
  virtual void propagate(double dt, Eigen::VectorXd* x, Eigen::MatrixXd* F,
                         Eigen::MatrixXd* Q) const = 0;
  /// Position measurement matrix H (3 x n): z = H x.
  virtual Eigen::MatrixXd measurementMatrix() const = 0;

 protected:
  virtual void normaliseState() {}
  Eigen::VectorXd x_;
  Eigen::MatrixXd P_;
};

/// State (p, v), 6-dimensional.
class ConstantVelocityFilter final : public KalmanMotionFilter {
 public:
  /// velocity_time_constant: of the predictions (0 or +inf: constant velocity).
  ConstantVelocityFilter(double t0, const Eigen::Vector3d& position_world, double position_std,
                         double speed_std, double acceleration_psd,
                         double velocity_time_constant = 0.0);
  MotionModel model() const override { return MotionModel::kConstantVelocity; }
  std::unique_ptr<MotionFilter> clone() const override;
  UncertainPredictionPtr uncertainPrediction() const override;
  void propagate(double dt, Eigen::VectorXd* x, Eigen::MatrixXd* F,
                 Eigen::MatrixXd* Q) const override;
  Eigen::MatrixXd measurementMatrix() const override;

 private:
  double acceleration_psd_;
  double velocity_time_constant_;
};

/// Harmonic EKF. State x = [c (3), d_1 (3), e_1 (3), ..., d_K (3), e_K (3), omega], position
/// p = c + sum_k d_k; over dt each (d_k, e_k) rotates by the angle k omega dt:
///   d_k' = d_k cos(k w dt) + e_k sin(k w dt),  e_k' = -d_k sin(k w dt) + e_k cos(k w dt),
/// so the transition is nonlinear only through omega (the EKF's Jacobian column d/d omega).
class HarmonicFilter final : public KalmanMotionFilter {
 public:
  HarmonicFilter(double t0, const Eigen::Vector3d& center_world, double center_std,
                 double amplitude_std, double omega, double omega_std, int num_harmonics,
                 const MotionTrackerOptions& options);
  MotionModel model() const override { return MotionModel::kHarmonic; }
  std::unique_ptr<MotionFilter> clone() const override;
  UncertainPredictionPtr uncertainPrediction() const override;
  void propagate(double dt, Eigen::VectorXd* x, Eigen::MatrixXd* F,
                 Eigen::MatrixXd* Q) const override;
  Eigen::MatrixXd measurementMatrix() const override;

  int numHarmonics() const { return num_harmonics_; }
  double omega() const { return x_(stateSize(num_harmonics_) - 1); }
  static int stateSize(int num_harmonics) { return 3 + 6 * num_harmonics + 1; }
  /// Transition x' = f(x, dt) and its analytic Jacobian (when jacobian != nullptr).
  static Eigen::VectorXd transition(const Eigen::VectorXd& x, double dt, int num_harmonics,
                                    Eigen::MatrixXd* jacobian);

 protected:
  void normaliseState() override;

 private:
  int num_harmonics_;
  double center_psd_, coefficient_psd_, omega_psd_;
  double omega_min_, omega_max_;  // rad/s: omega is kept inside to stay identifiable
};

/// Multiple-model tracker of one point.
class MotionTracker {
 public:
  /// Seeds all models at prior_position_world with std prior_std (m) at time t0 (s).
  MotionTracker(const Eigen::Vector3d& prior_position_world, double prior_std, double t0,
                const MotionTrackerOptions& options);
  MotionTracker(const MotionTracker& other);
  MotionTracker& operator=(const MotionTracker& other);
  MotionTracker(MotionTracker&&) = default;
  MotionTracker& operator=(MotionTracker&&) = default;

  /// Updates all models; false (and no change) when the measurement is older than time().
  bool update(const PositionMeasurement& measurement);
  /// Selected model's predicted position mean and covariance at t.
  void predictPosition(double t, Eigen::Vector3d* mean, Eigen::Matrix3d* covariance) const;
  /// Squared Mahalanobis distance of a measurement from the selected model's prediction
  /// (innovation covariance S = P_pos + R).
  double mahalanobisSquared(const PositionMeasurement& measurement) const;
  /// Selected model's prediction as a function of absolute time (an immutable snapshot; an
  /// UncertainPrediction, see uncertainPrediction()).
  core::TimeFunctionPtr prediction() const;
  /// The same prediction with its position covariance, growing with the horizon.
  UncertainPredictionPtr uncertainPrediction() const;

  double time() const { return t_; }
  int numUpdates() const { return num_updates_; }
  MotionModel selectedModel() const { return filters_[selected_]->model(); }
  const MotionFilter& selectedFilter() const { return *filters_[selected_]; }
  int numFilters() const { return static_cast<int>(filters_.size()); }
  const MotionFilter& filter(int i) const { return *filters_[i]; }
  const std::vector<double>& scores() const { return scores_; }
  const MotionTrackerOptions& options() const { return options_; }

 private:
  MotionTrackerOptions options_;
  std::vector<std::unique_ptr<MotionFilter>> filters_;
  std::vector<double> scores_;
  std::vector<bool> was_selectable_;  // per filter, after the previous update
  // Per filter: predictions taken after past updates, oldest first, for validation.
  std::vector<std::deque<UncertainPredictionPtr>> history_;
  int selected_ = 0;
  double t_ = 0.0;
  int num_updates_ = 0;
};

}  // namespace racer::estimation
