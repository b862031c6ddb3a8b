#pragma once
// Motion predictions of tracked gates / obstacles, exposed as core::TimeFunction so that the
// planner can use them directly as g_n(t) and p_d(t) (docs/ARCHITECTURE.md, data flow). Each
// prediction is an immutable snapshot of a filter state at its reference time t0 (absolute clock,
// s). Every prediction the trackers return is an UncertainPrediction: it also carries the
// covariance of the predicted position, which grows with the horizon t - t0.

#include <Eigen/Core>
#include <limits>
#include <memory>
#include <vector>

#include "racer/core/time_function.h"

namespace racer::estimation {

/// A predicted trajectory with the covariance of its position (world frame, m^2).
class UncertainPrediction : public core::TimeFunction {
 public:
  /// Covariance of position(t): estimation error of the model parameters propagated to t plus
  /// the model's process noise / drift over t - referenceTime().
  virtual Eigen::Matrix3d positionCovariance(double t) const = 0;
  /// Absolute time of the last measurement the prediction is based on, s.
  virtual double referenceTime() const = 0;
};
using UncertainPredictionPtr = std::shared_ptr<const UncertainPrediction>;

/// Covariance of `prediction` at t when it is an UncertainPrediction, else zero.
Eigen::Matrix3d predictionCovariance(const core::TimeFunction& prediction, double t);

/// p(t) = p0: the static model (a random walk of the position with rate psd, m^2/s).
class StaticPrediction final : public UncertainPrediction {
 public:
  StaticPrediction(double t0, const Eigen::Vector3d& position_world,
                   const Eigen::Matrix3d& covariance, double psd)
      : t0_(t0), position_world_(position_world), covariance_(covariance), psd_(psd) {}
  core::KinematicState evaluate(double t) const override;
  Eigen::Matrix3d positionCovariance(double t) const override;
  double referenceTime() const override { return t0_; }

 private:
  double t0_;
  Eigen::Vector3d position_world_;
  Eigen::Matrix3d covariance_;
  double psd_;
};

/// p(t) = p0 + v0 (t - t0): the constant-velocity model's closed-form prediction. With a finite
/// velocity time constant tau_c (an object whose motion is bounded, e.g. a back-and-forth gate
/// seen between its turning points) the velocity decays over the horizon tau = t - t0 > 0:
/// p = p0 + v0 tau_c (1 - exp(-tau / tau_c)), v = v0 exp(-tau / tau_c), never more than
/// |v0| tau_c from p0 (the mean of an Ornstein-Uhlenbeck velocity, Singer 1970).
class ConstantVelocityPrediction final : public UncertainPrediction {
 public:
  ConstantVelocityPrediction(double t0, const Eigen::Vector3d& position_world,
                             const Eigen::Vector3d& velocity_world)
      : t0_(t0), position_world_(position_world), velocity_world_(velocity_world) {}
  /// With the (p, v) covariance (6 x 6) and the white-acceleration psd (m^2/s^3).
  ConstantVelocityPrediction(double t0, const Eigen::Vector3d& position_world,
                             const Eigen::Vector3d& velocity_world,
                             const Eigen::Matrix<double, 6, 6>& covariance, double psd,
                             double velocity_time_constant = kNoDecay)
      : t0_(t0),
        position_world_(position_world),
        velocity_world_(velocity_world),
        covariance_(covariance),
        psd_(psd),
        velocity_time_constant_(velocity_time_constant) {}
  static constexpr double kNoDecay = std::numeric_limits<double>::infinity();
  core::KinematicState evaluate(double t) const override;
  /// P_pp + g (P_pv + P_vp) + g^2 P_vv + q tau^3 / 3 I (Bar-Shalom et al. 2001, eq. 6.2.3-8),
  /// g = dp/dv0 = tau, or tau_c (1 - exp(-tau / tau_c)) with the decay.
  Eigen::Matrix3d positionCovariance(double t) const override;
  double referenceTime() const override { return t0_; }

 private:
  double velocityGain(double tau) const;  // dp / dv0 over the horizon tau
  double t0_;
  Eigen::Vector3d position_world_, velocity_world_;
  Eigen::Matrix<double, 6, 6> covariance_ = Eigen::Matrix<double, 6, 6>::Zero();
  double psd_ = 0.0;
  double velocity_time_constant_ = kNoDecay;
};

/// Truncated Fourier series about a centre c with fundamental angular frequency omega (rad/s):
///   p(t0 + tau) = c + sum_k [ d_k cos(k omega tau) + e_k sin(k omega tau) ],  k = 1..K.
/// With K = 1, d_1 = p - c and e_1 = v / omega this is the harmonic oscillator's closed form
/// p(t + tau) = c + (p - c) cos(omega tau) + (v / omega) sin(omega tau). Higher harmonics let the
/// model follow non-sinusoidal periodic motion (a triangle wave's odd harmonics fall as 1/k^2).
class HarmonicPrediction final : public UncertainPrediction {
 public:
  /// displacement[k-1] = d_k, quadrature[k-1] = e_k (world frame, m); omega > 0.
  HarmonicPrediction(double t0, const Eigen::Vector3d& center_world, double omega,
                     std::vector<Eigen::Vector3d> displacement,
                     std::vector<Eigen::Vector3d> quadrature);
  /// With the covariance of the state [c, d_1, e_1, ..., d_K, e_K, omega] and its random-walk
  /// rates (centre m^2/s, coefficients m^2/s / k^4, omega (rad/s)^2/s).
  HarmonicPrediction(double t0, const Eigen::Vector3d& center_world, double omega,
                     std::vector<Eigen::Vector3d> displacement,
                     std::vector<Eigen::Vector3d> quadrature, const Eigen::MatrixXd& covariance,
                     double center_psd, double coefficient_psd, double omega_psd);
  core::KinematicState evaluate(double t) const override;
  /// J P J^T with J = dp(t)/dx (first order) plus the random walks accumulated over tau.
  Eigen::Matrix3d positionCovariance(double t) const override;
  double referenceTime() const override { return t0_; }

  double omega() const { return omega_; }
  const Eigen::Vector3d& center() const { return center_world_; }
  /// Peak displacement |d_1 + i e_1| of the fundamental (per axis norm), m.
  Eigen::Vector3d fundamentalAmplitude() const;

 private:
  double t0_;
  Eigen::Vector3d center_world_;
  double omega_;
  std::vector<Eigen::Vector3d> displacement_, quadrature_;
  Eigen::MatrixXd covariance_;  // empty: no covariance known (zero)
  double center_psd_ = 0.0, coefficient_psd_ = 0.0, omega_psd_ = 0.0;
};

/// A prediction kept inside a ball: an object that moves within max_excursion of a motion
/// centre is always within 2 max_excursion of the mean of any of its positions (each is within
/// max_excursion of the centre), so a prediction outside the ball around the detections' mean
/// (a stale constant-velocity track of a gate that reversed unseen) is moved radially onto its
/// surface. There the velocity is the projection's, r / |d| (I - n n^T) v (d: offset from the
/// anchor, n = d / |d|), and the acceleration zero. The covariance is the inner prediction's.
class BoundedPrediction final : public UncertainPrediction {
 public:
  /// radius: m, > 0.
  BoundedPrediction(UncertainPredictionPtr inner, const Eigen::Vector3d& anchor_world,
                    double radius)
      : inner_(std::move(inner)), anchor_world_(anchor_world), radius_(radius) {}
  core::KinematicState evaluate(double t) const override;
  Eigen::Matrix3d positionCovariance(double t) const override {
    return inner_->positionCovariance(t);
  }
  double referenceTime() const override { return inner_->referenceTime(); }

 private:
  UncertainPredictionPtr inner_;
  Eigen::Vector3d anchor_world_;
  double radius_;
};

}  // namespace racer::estimation
