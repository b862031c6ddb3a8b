#pragma once
// Explicit motion models of the tracker bank (motion_tracker.h) besides the CV and harmonic
// EKFs: a static Kalman filter, and periodic models whose parameters are fitted over a sliding
// window of detections:
//   back-and-forth  p = c + d tri(omega tau + phi)     (triangle wave along the axis d/|d|)
//   sinusoid        p = c + d sin(omega tau + phi)
//   circle          p = c + r R (cos s, sin s, 0),  s = omega tau + phi
// with tau = t - t_ref. Period and phase are estimated online: a search over a grid of
// periods (separable least squares: for a fixed omega the first harmonic is linear in its
// coefficients), then damped Gauss-Newton (Levenberg-Marquardt) on all parameters, warm-started
// at every detection, re-searched every refit_interval and whenever a reversal of the motion
// is detected in the data (re-lock: the phase is re-fitted to the observed turning point).
// Predictions carry the parameter covariance (J^T W J + prior)^-1 propagated to the horizon,
// which grows with it through the period's uncertainty, plus a model-drift term.

#include <Eigen/Core>
#include <deque>
#include <limits>
#include <memory>

#include "racer/estimation/motion_tracker.h"
#include "racer/estimation/prediction.h"

namespace racer::estimation {

/// p = c: state c (3), a random walk with rate psd (m^2/s).
class StaticFilter final : public KalmanMotionFilter {
 public:
  StaticFilter(double t0, const Eigen::Vector3d& position_world, double position_std, double psd);
  MotionModel model() const override { return MotionModel::kStatic; }
  std::unique_ptr<MotionFilter> clone() const override;
  UncertainPredictionPtr uncertainPrediction() const override;
  void propagate(double dt, Eigen::VectorXd* x, Eigen::MatrixXd* F,
                 Eigen::MatrixXd* Q) const override;
  Eigen::MatrixXd measurementMatrix() const override;

 private:
  double psd_;
};

enum class PeriodicShape { kBackAndForth, kSinusoid, kCircle };

constexpr int kPeriodicParameters = 8;
using PeriodicVector = Eigen::Matrix<double, kPeriodicParameters, 1>;
using PeriodicMatrix = Eigen::Matrix<double, kPeriodicParameters, kPeriodicParameters>;
using PeriodicJacobian = Eigen::Matrix<double, 3, kPeriodicParameters>;

/// Triangle wave of period 2 pi in phase with sin: tri(0) = 0, tri(pi/2) = 1, tri(3pi/2) = -1,
/// slope +-2/pi (returned in *slope when non-null; the right derivative at the turning points).
double triangleWave(double s, double* slope = nullptr);

/// Parameters of a periodic model. theta:
///   back-and-forth, sinusoid: [c (3), d (3), omega, phi]
///   circle:                   [c (3), r, omega, phi, delta_1, delta_2]
/// where the circle's orientation is frame * Exp([delta_1, delta_2, 0]^x) (columns: the
/// in-plane axes and the normal; a rotation about the normal is a phase shift, hence only two
/// rotation parameters). The fits keep delta = 0 by moving it into frame after each step.
struct PeriodicParameters {
  PeriodicShape shape = PeriodicShape::kSinusoid;
  double t_ref = 0.0;  ///< s, absolute
  PeriodicVector theta = PeriodicVector::Zero();
  Eigen::Matrix3d frame = Eigen::Matrix3d::Identity();  ///< circle only, rotation
};

/// Position at absolute time t, with velocity / acceleration and J = dp/dtheta (3 x 8) when
/// non-null. The circle's Jacobian columns for delta are exact at delta = 0 only (a local
/// parametrisation, as the fits use it).
Eigen::Vector3d periodicPosition(const PeriodicParameters& parameters, double t,
                                 PeriodicJacobian* jacobian = nullptr,
                                 Eigen::Vector3d* velocity = nullptr,
                                 Eigen::Vector3d* acceleration = nullptr);

/// Residuals of the prior that a periodic motion reaches its published bounds
/// (MotionTrackerOptions::bound_saturation_std = relative_std):
///   r_0 = (A - max_excursion) / (relative_std max_excursion),
///   r_1 = (k A omega - max_speed) / (relative_std max_speed),
/// with A = |d| (back-and-forth, sinusoid) or r (circle) and the peak speed factor k = 2 / pi
/// (triangle) or 1. A residual whose bound is 0 (unknown) is 0 with a zero Jacobian row.
/// jacobian (when non-null): d r / d theta (2 x 8).
Eigen::Vector2d boundSaturationResiduals(const PeriodicParameters& parameters,
                                         const MotionBounds& bounds, double relative_std,
                                         Eigen::Matrix<double, 2, kPeriodicParameters>* jacobian);

/// A periodic model's prediction: the fitted parameters with their covariance (8 x 8); the
/// position covariance is J(t) Sigma J(t)^T + (drift_speed (t - t_last))^2 I.
class PeriodicPrediction final : public UncertainPrediction {
 public:
  PeriodicPrediction(const PeriodicParameters& parameters, const PeriodicMatrix& covariance,
                     double t_last, double drift_speed)
      : parameters_(parameters),
        covariance_(covariance),
        t_last_(t_last),
        drift_speed_(drift_speed) {}
  core::KinematicState evaluate(double t) const override;
  Eigen::Matrix3d positionCovariance(double t) const override;
  double referenceTime() const override { return t_last_; }
  const PeriodicParameters& parameters() const { return parameters_; }

 private:
  PeriodicParameters parameters_;
  PeriodicMatrix covariance_;
  double t_last_, drift_speed_;
};

/// What a periodic fit says in the terms of a track file's motion (core/time_function.h):
/// p(t) = center + axis amplitude w(2 pi (t + phase) / period) with w = tri (BackAndForthMotion
/// up to its speed = 4 amplitude / period) or sin; circle: CircleMotion(center, normal,
/// amplitude = radius, period, phase).
struct PeriodicEstimate {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  ///< unit; circle: the plane normal
  double amplitude = 0.0;                           ///< m; circle: the radius
  double period = 0.0;                              ///< s
  double phase = 0.0;                               ///< s, in [0, period)
};

/// Periodic model fitted over a sliding window of detections (see the file comment).
class PeriodicWindowFilter final : public MotionFilter {
 public:
  /// prior_center_world, prior_std: the map's centre of the motion and its error (m).
  PeriodicWindowFilter(PeriodicShape shape, double t0, const Eigen::Vector3d& prior_center_world,
                       double prior_std, const MotionTrackerOptions& options);
  MotionModel model() const override;
  std::unique_ptr<MotionFilter> clone() const override;
  UncertainPredictionPtr uncertainPrediction() const override;
  void predictTo(double t) override;
  void predictPosition(double t, Eigen::Vector3d* mean, Eigen::Matrix3d* covariance) const override;
  double update(const Eigen::Vector3d& z_world, const Eigen::Matrix3d& R_world) override;

  /// Fitted, and the window spans min_selectable_cycles of the fitted period.
  bool selectable() const override;
  PeriodicShape shape() const { return parameters_.shape; }
  /// True once the window spans min_fit_span and a fit was made.
  bool fitted() const { return fitted_; }
  const PeriodicParameters& parameters() const { return parameters_; }
  const PeriodicMatrix& parameterCovariance() const { return covariance_; }
  PeriodicEstimate estimate() const;
  /// Reversals detected in the data (each re-locks the phase), and searches from scratch.
  int numReversals() const { return num_reversals_; }
  int numSearches() const { return num_searches_; }
  int windowSize() const { return static_cast<int>(window_.size()); }
  /// Robust (Huber) chi-square of the window's detections about the fit per degree of
  /// freedom (about 1 when the fit explains the window to the detection noise; +inf before).
  double windowChiSquarePerDof() const { return chi_square_per_dof_; }
  /// The window holds a turning point of the fit (an extreme of the back-and-forth or
  /// sinusoid wave, s = pi / 2 + k pi) with detections on both sides, each at least 0.1 s
  /// from it and together at most 0.5 s apart (a turning point in a gap of the detections is
  /// not seen); circle: the window spans a quarter turn. Before that the turning points are
  /// guessed.
  bool turningPointObserved() const;

 private:
  struct Sample {
    double t;
    Eigen::Vector3d z;
    Eigen::Matrix3d information;  // R^-1
  };
  // Weighted (Huber) cost of the window plus the prior; fills the normal equations when asked.
  double cost(const PeriodicParameters& p, PeriodicMatrix* normal, PeriodicVector* gradient,
              double* data_cost) const;
  // Levenberg-Marquardt from p; returns the final cost.
  double refine(PeriodicParameters* p, int max_iterations) const;
  // Period grid with separable least squares, then refine; false when nothing fits.
  bool search(PeriodicParameters* p) const;
  void initialiseFromHarmonic(double omega, const Eigen::Vector3d& c, const Eigen::Vector3d& a,
                              const Eigen::Vector3d& b, PeriodicParameters* p) const;
  void applyBounds(PeriodicParameters* p) const;
  void updateCovariance();
  bool reversalDetected();
  void reanchor(double t);

  MotionTrackerOptions options_;
  Eigen::Vector3d prior_center_;
  double prior_std_;
  double omega_min_, omega_max_;
  std::deque<Sample> window_;
  PeriodicParameters parameters_;
  PeriodicMatrix covariance_ = PeriodicMatrix::Identity();
  double data_scale_ = 1.0;
  double chi_square_per_dof_ =
      std::numeric_limits<double>::infinity();  // residual chi-square per dof (>= 1) inflating the
                                                // covariance
  bool fitted_ = false;
  double last_search_ = -1e300;
  double last_reversal_ = -1e300;
  int last_velocity_sign_ = 0;
  int num_reversals_ = 0;
  int num_searches_ = 0;
};

}  // namespace racer::estimation
