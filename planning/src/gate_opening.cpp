#include "racer/planning/gate_opening.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace racer::planning {
namespace {

constexpr double kVerticalNormal = 1e-6;  // |n x z| below this: the gate lies flat

/// s = r / sqrt(1 - r^2) inverts r = s / sqrt(1 + s^2) on (-1, 1).
double inverseRatio(double r) {
  r = std::clamp(r, -kOpeningInverseLimit, kOpeningInverseLimit);
  return r / std::sqrt(1.0 - r * r);
}

}  // namespace

Eigen::Matrix<double, 3, 2> GateOpening::axes() const {
  Eigen::Matrix<double, 3, 2> U;
  U << axis_u, axis_v;
  return U;
}

Eigen::Vector2d GateOpening::usable(double margin) const {
  if (shape == OpeningShape::kPoint) return Eigen::Vector2d::Zero();
  const double m = margin + extra_margin;
  Eigen::Vector2d h = (half_extent.array() - m).cwiseMax(0.0).matrix();
  if (shape == OpeningShape::kDisk) h.y() = h.x();
  return h;
}

GateOpening makeOpening(OpeningShape shape, const Eigen::Vector2d& half_extent,
                        const Eigen::Vector3d& normal) {
  GateOpening o;
  o.shape = shape;
  o.half_extent = half_extent;
  const Eigen::Vector3d n = normal.normalized();
  Eigen::Vector3d u = Eigen::Vector3d::UnitZ().cross(n);
  u = u.norm() > kVerticalNormal ? Eigen::Vector3d(u.normalized()) : Eigen::Vector3d::UnitY();
  o.axis_u = u;
  o.axis_v = n.cross(u).normalized();
  return o;
}

Eigen::Vector2d openingOffset(const GateOpening& opening, double margin, const Eigen::Vector2d& xi,
                              Eigen::Matrix2d* jacobian) {
  const Eigen::Vector2d h = opening.usable(margin);
  if (opening.shape == OpeningShape::kDisk) {
    const double s2 = 1.0 + xi.squaredNorm(), s = std::sqrt(s2);
    if (jacobian)
      *jacobian = h.x() * (Eigen::Matrix2d::Identity() / s - xi * xi.transpose() / (s2 * s));
    return h.x() * xi / s;
  }
  Eigen::Vector2d d;
  Eigen::Vector2d slope;
  for (int k = 0; k < 2; ++k) {
    const double s2 = 1.0 + xi[k] * xi[k], s = std::sqrt(s2);
    d[k] = h[k] * xi[k] / s;
    slope[k] = h[k] / (s2 * s);
  }
  if (jacobian) *jacobian = slope.asDiagonal();
  return d;  // kPoint: h = 0, so d = 0
}

Eigen::Vector2d openingParameter(const GateOpening& opening, double margin,
                                 const Eigen::Vector2d& offset) {
  const Eigen::Vector2d h = opening.usable(margin);
  Eigen::Vector2d xi = Eigen::Vector2d::Zero();
  if (opening.shape == OpeningShape::kDisk) {
    const double r = offset.norm();
    if (h.x() > 0.0 && r > 0.0) xi = offset / r * inverseRatio(r / h.x());
    return xi;
  }
  for (int k = 0; k < 2; ++k)
    if (h[k] > 0.0) xi[k] = inverseRatio(offset[k] / h[k]);
  return xi;
}

double openingExcess(const GateOpening& opening, double margin, const Eigen::Vector2d& offset) {
  const Eigen::Vector2d h = opening.usable(margin);
  if (opening.shape == OpeningShape::kDisk) return std::max(0.0, offset.norm() - h.x());
  return (offset.cwiseAbs() - h).cwiseMax(0.0).norm();
}

}  // namespace racer::planning
