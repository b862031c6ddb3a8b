#include "racer/estimation/prediction.h"

#include <cmath>
#include <stdexcept>

namespace racer::estimation {

core::KinematicState ConstantVelocityPrediction::evaluate(double t) const {
  core::KinematicState s;
  s.position = position_world_ + velocity_world_ * (t - t0_);
  s.velocity = velocity_world_;
  return s;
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

}  // namespace racer::estimation
