#include "racer/estimation/motion_models.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>
#include <vector>

#include "motion_models_internal.h"

namespace racer::estimation {
using namespace internal;  // NOLINT: the shared constants of the motion models

// ---------------------------------------------------------------------------------------------
// Static Kalman filter: x = c, F = I, Q = psd dt I.

StaticFilter::StaticFilter(double t0, const Eigen::Vector3d& position_world, double position_std,
                           double psd)
    : psd_(psd) {
  t_ = t0;
  x_ = position_world;
  P_ = Eigen::MatrixXd::Identity(3, 3) * position_std * position_std;
}

std::unique_ptr<MotionFilter> StaticFilter::clone() const {
  return std::make_unique<StaticFilter>(*this);
}

UncertainPredictionPtr StaticFilter::uncertainPrediction() const {
  return std::make_shared<StaticPrediction>(t_, x_.head<3>(), P_.topLeftCorner<3, 3>(), psd_);
}

void StaticFilter::propagate(double dt, Eigen::VectorXd* x, Eigen::MatrixXd* F,
                             Eigen::MatrixXd* Q) const {
  F->setIdentity(3, 3);
  *Q = Eigen::MatrixXd::Identity(3, 3) * psd_ * dt;
}

Eigen::MatrixXd StaticFilter::measurementMatrix() const { return Eigen::MatrixXd::Identity(3, 3); }

// ---------------------------------------------------------------------------------------------
// Periodic shapes.

double triangleWave(double s, double* slope) {
  double u = std::fmod(s, kTwoPi);
  if (u < 0.0) u += kTwoPi;
  constexpr double kQuarter = 0.5 * M_PI;
  double value, d;
  if (u < kQuarter) {
    value = u / kQuarter;
    d = 1.0 / kQuarter;
  } else if (u < 3.0 * kQuarter) {
    value = 2.0 - u / kQuarter;
    d = -1.0 / kQuarter;
  } else {
    value = u / kQuarter - 4.0;
    d = 1.0 / kQuarter;
  }
  if (slope) *slope = d;
  return value;
}

Eigen::Vector3d periodicPosition(const PeriodicParameters& p, double t, PeriodicJacobian* J,
                                 Eigen::Vector3d* velocity, Eigen::Vector3d* acceleration) {
  const double tau = t - p.t_ref;
  const PeriodicVector& th = p.theta;
  const Eigen::Vector3d c = th.head<3>();
  if (p.shape != PeriodicShape::kCircle) {
    const Eigen::Vector3d d = th.segment<3>(3);
    const double omega = th(6), s = omega * tau + th(7);
    double w, dw;  // wave and its derivative in s
    if (p.shape == PeriodicShape::kBackAndForth) {
      w = triangleWave(s, &dw);
    } else {
      w = std::sin(s);
      dw = std::cos(s);
    }
    if (J) {
      J->setZero();
      J->leftCols<3>().setIdentity();
      J->block<3, 3>(0, 3).diagonal().setConstant(w);
      J->col(6) = d * dw * tau;
      J->col(7) = d * dw;
    }
    if (velocity) *velocity = d * dw * omega;
    if (acceleration)  // the triangle's acceleration is zero except at its turning points
      *acceleration = p.shape == PeriodicShape::kSinusoid ? Eigen::Vector3d(-omega * omega * w * d)
                                                          : Eigen::Vector3d::Zero();
    return c + d * w;
  }
  const double r = th(3), omega = th(4), s = omega * tau + th(5);
  const Eigen::Matrix3d R = p.frame * expSo3(Eigen::Vector3d(th(6), th(7), 0.0));
  const Eigen::Vector3d v(std::cos(s), std::sin(s), 0.0), dv(-v.y(), v.x(), 0.0);
  if (J) {
    J->setZero();
    J->leftCols<3>().setIdentity();
    J->col(3) = R * v;
    J->col(4) = r * R * dv * tau;
    J->col(5) = r * R * dv;
    // d/d delta of R Exp(delta) v at delta = 0: R [delta]x v = -R [v]x delta.
    const Eigen::Matrix3d D = -r * R * skew(v);
    J->col(6) = D.col(0);
    J->col(7) = D.col(1);
  }
  if (velocity) *velocity = r * omega * R * dv;
  if (acceleration) *acceleration = -r * omega * omega * R * v;
  return c + r * R * v;
}

Eigen::Vector2d boundSaturationResiduals(const PeriodicParameters& p, const MotionBounds& bounds,
                                         double relative_std,
                                         Eigen::Matrix<double, 2, kPeriodicParameters>* jacobian) {
  const PeriodicVector& th = p.theta;
  const bool circle = p.shape == PeriodicShape::kCircle;
  const int io = circle ? 4 : 6;
  const double k = p.shape == PeriodicShape::kBackAndForth ? kTriangleSpeedFactor : 1.0;
  PeriodicVector grad_amplitude = PeriodicVector::Zero();
  double amplitude;
  if (circle) {
    amplitude = th(3);
    grad_amplitude(3) = 1.0;
  } else {
    amplitude = th.segment<3>(3).norm();
    if (amplitude > 1e-12) grad_amplitude.segment<3>(3) = th.segment<3>(3) / amplitude;
  }
  Eigen::Vector2d r = Eigen::Vector2d::Zero();
  if (jacobian) jacobian->setZero();
  if (!(relative_std > 0.0)) return r;
  if (bounds.max_excursion > 0.0) {
    const double sigma = relative_std * bounds.max_excursion;
    r(0) = (amplitude - bounds.max_excursion) / sigma;
    if (jacobian) jacobian->row(0) = grad_amplitude.transpose() / sigma;
  }
  if (bounds.max_speed > 0.0) {
    const double sigma = relative_std * bounds.max_speed, omega = th(io);
    r(1) = (k * amplitude * omega - bounds.max_speed) / sigma;
    if (jacobian) {
      jacobian->row(1) = k * omega * grad_amplitude.transpose() / sigma;
      (*jacobian)(1, io) += k * amplitude / sigma;
    }
  }
  return r;
}

core::KinematicState PeriodicPrediction::evaluate(double t) const {
  core::KinematicState k;
  k.position = periodicPosition(parameters_, t, nullptr, &k.velocity, &k.acceleration);
  return k;
}

Eigen::Matrix3d PeriodicPrediction::positionCovariance(double t) const {
  PeriodicJacobian J;
  periodicPosition(parameters_, t, &J);
  Eigen::Matrix3d P = J * covariance_ * J.transpose();
  const double h = std::max(t - t_last_, 0.0) * drift_speed_;
  P.diagonal().array() += h * h;
  return 0.5 * (P + P.transpose());
}

}  // namespace racer::estimation
