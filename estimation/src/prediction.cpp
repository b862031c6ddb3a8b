#include "racer/estimation/prediction.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace racer::estimation {

Eigen::Matrix3d predictionCovariance(const core::TimeFunction& prediction, double t) {
  const auto* uncertain = dynamic_cast<const UncertainPrediction*>(&prediction);
  return uncertain ? uncertain->positionCovariance(t) : Eigen::Matrix3d::Zero();
}

core::KinematicState StaticPrediction::evaluate(double /*t*/) const {
  core::KinematicState s;
  s.position = position_world_;
  return s;
}

Eigen::Matrix3d StaticPrediction::positionCovariance(double t) const {
  return covariance_ + Eigen::Matrix3d::Identity() * psd_ * std::max(t - t0_, 0.0);
}

double ConstantVelocityPrediction::velocityGain(double tau) const {
  if (!std::isfinite(velocity_time_constant_) || tau <= 0.0) return tau;
  return velocity_time_constant_ * -std::expm1(-tau / velocity_time_constant_);
}

core::KinematicState ConstantVelocityPrediction::evaluate(double t) const {
  const double tau = t - t0_;
  core::KinematicState s;
  s.position = position_world_ + velocity_world_ * velocityGain(tau);
  s.velocity = std::isfinite(velocity_time_constant_) && tau > 0.0
                   ? Eigen::Vector3d(velocity_world_ * std::exp(-tau / velocity_time_constant_))
                   : velocity_world_;
  return s;
}

Eigen::Matrix3d ConstantVelocityPrediction::positionCovariance(double t) const {
  const double tau = t - t0_;
  const double g = velocityGain(tau);
  const Eigen::Matrix3d P_pv = covariance_.topRightCorner<3, 3>();
  Eigen::Matrix3d P = covariance_.topLeftCorner<3, 3>() + g * (P_pv + P_pv.transpose()) +
                      g * g * covariance_.bottomRightCorner<3, 3>();
  const double tau_plus = std::max(tau, 0.0);
  P.diagonal().array() += psd_ * tau_plus * tau_plus * tau_plus / 3.0;
  return P;
}

HarmonicPrediction::HarmonicPrediction(double t0, const Eigen::Vector3d& center_world, double omega,
                                       std::vector<Eigen::Vector3d> displacement,
                                       std::vector<Eigen::Vector3d> quadrature)
    : t0_(t0),
      center_world_(center_world),
      omega_(omega),
      displacement_(std::move(displacement)),
      quadrature_(std::move(quadrature)) {
  if (!(omega > 0.0) || displacement_.size() != quadrature_.size())
    throw std::invalid_argument("HarmonicPrediction: omega must be > 0 and d, e of equal size");
}

HarmonicPrediction::HarmonicPrediction(double t0, const Eigen::Vector3d& center_world, double omega,
                                       std::vector<Eigen::Vector3d> displacement,
                                       std::vector<Eigen::Vector3d> quadrature,
                                       const Eigen::MatrixXd& covariance, double center_psd,
                                       double coefficient_psd, double omega_psd)
    : HarmonicPrediction(t0, center_world, omega, std::move(displacement), std::move(quadrature)) {
  const int n = 3 + 6 * static_cast<int>(displacement_.size()) + 1;
  if (covariance.rows() != n || covariance.cols() != n)
    throw std::invalid_argument("HarmonicPrediction: covariance must be (3 + 6 K + 1) square");
  covariance_ = covariance;
  center_psd_ = center_psd;
  coefficient_psd_ = coefficient_psd;
  omega_psd_ = omega_psd;
}

Eigen::Matrix3d HarmonicPrediction::positionCovariance(double t) const {
  if (covariance_.size() == 0) return Eigen::Matrix3d::Zero();
  // J = dp/dx = [I, cos(w tau) I, sin(w tau) I, ..., sum_k k tau (-d_k sin + e_k cos)]: the
  // EKF's H F over tau, so this equals its predicted position covariance H (F P F^T + Q) H^T.
  const double tau = t - t0_;
  const int K = static_cast<int>(displacement_.size());
  const int n = 3 + 6 * K + 1;
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(3, n);
  J.leftCols<3>().setIdentity();
  Eigen::Vector3d d_omega = Eigen::Vector3d::Zero();
  double coefficient_noise = 0.0;
  for (int k = 1; k <= K; ++k) {
    const double angle = k * omega_ * tau;
    const double c = std::cos(angle), s = std::sin(angle);
    J.block<3, 3>(0, 3 + 6 * (k - 1)).diagonal().setConstant(c);
    J.block<3, 3>(0, 6 + 6 * (k - 1)).diagonal().setConstant(s);
    d_omega += k * tau * (-displacement_[k - 1] * s + quadrature_[k - 1] * c);
    coefficient_noise += coefficient_psd_ / (k * k * k * k);
  }
  J.col(n - 1) = d_omega;
  Eigen::Matrix3d P = J * covariance_ * J.transpose();
  const double tau_plus = std::max(tau, 0.0);
  P.diagonal().array() += (center_psd_ + coefficient_noise) * tau_plus;
  // Random walk of omega: the phase error's variance grows as omega_psd tau^3 / 3.
  if (tau_plus > 0.0) {
    const Eigen::Vector3d g = d_omega / tau;
    P += omega_psd_ * tau_plus * tau_plus * tau_plus / 3.0 * g * g.transpose();
  }
  return 0.5 * (P + P.transpose());
}

core::KinematicState HarmonicPrediction::evaluate(double t) const {
  // d/dt of d cos(k w tau) + e sin(k w tau): k w (-d sin + e cos); second: -(k w)^2 (d cos + e
  // sin).
  const double tau = t - t0_;
  core::KinematicState s;
  s.position = center_world_;
  for (size_t i = 0; i < displacement_.size(); ++i) {
    const double kw = static_cast<double>(i + 1) * omega_;
    const double c = std::cos(kw * tau), sn = std::sin(kw * tau);
    const Eigen::Vector3d offset = displacement_[i] * c + quadrature_[i] * sn;
    s.position += offset;
    s.velocity += kw * (quadrature_[i] * c - displacement_[i] * sn);
    s.acceleration -= kw * kw * offset;
  }
  return s;
}

Eigen::Vector3d HarmonicPrediction::fundamentalAmplitude() const {
  if (displacement_.empty()) return Eigen::Vector3d::Zero();
  return (displacement_[0].array().square() + quadrature_[0].array().square()).sqrt();
}

core::KinematicState BoundedPrediction::evaluate(double t) const {
  core::KinematicState s = inner_->evaluate(t);
  const Eigen::Vector3d d = s.position - anchor_world_;
  const double distance = d.norm();
  if (distance <= radius_) return s;
  const Eigen::Vector3d n = d / distance;
  s.position = anchor_world_ + radius_ * n;
  s.velocity = (radius_ / distance) * (s.velocity - n * n.dot(s.velocity));
  s.acceleration.setZero();
  return s;
}

}  // namespace racer::estimation
