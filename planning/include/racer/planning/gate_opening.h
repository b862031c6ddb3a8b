#pragma once
// Crossing anywhere inside a gate's opening (gate_constraint: opening). The crossing point of
// a gate is c(t) + U d(xi): c(t) the gate centre, U = [u v] two unit axes of the gate plane,
// and d a smooth surjective map of a free xi in R^2 onto the open opening shrunk by a margin
// (disk: d = h xi / sqrt(1 + |xi|^2); rectangle: d_i = h_i xi_i / sqrt(1 + xi_i^2)). The
// constraint stays hard and exact (any xi is inside) and the optimiser stays unconstrained.

#include <Eigen/Core>

namespace racer::planning {

enum class OpeningShape { kPoint, kDisk, kRectangle };

/// The free opening of a gate target, in the gate plane.
struct GateOpening {
  OpeningShape shape = OpeningShape::kPoint;  ///< kPoint: the centre only (e.g. the finish)
  /// m: disk radius in x (y ignored); rectangle half width (along u) and half height (along v).
  Eigen::Vector2d half_extent = Eigen::Vector2d::Zero();
  Eigen::Vector3d axis_u = Eigen::Vector3d::UnitY();  ///< in-plane, horizontal (world)
  Eigen::Vector3d axis_v = Eigen::Vector3d::UnitZ();  ///< in-plane, normal x u (world)
  /// m kept from the frame on top of RacingOptions::gate_margin (e.g. the gate's estimated
  /// position uncertainty).
  double extra_margin = 0.0;

  /// 3 x 2 matrix [u v].
  Eigen::Matrix<double, 3, 2> axes() const;
  /// Usable half extents after removing `margin` (clamped at 0).
  Eigen::Vector2d usable(double margin) const;
};

/// Opening with in-plane axes for a gate of flying direction `normal` (u horizontal, v = n x u).
GateOpening makeOpening(OpeningShape shape, const Eigen::Vector2d& half_extent,
                        const Eigen::Vector3d& normal);

/// In-plane offset d(xi) (m) inside the opening shrunk by `margin`, and (optionally) dd/dxi.
Eigen::Vector2d openingOffset(const GateOpening& opening, double margin, const Eigen::Vector2d& xi,
                              Eigen::Matrix2d* jacobian = nullptr);
/// Inverse of openingOffset for warm starts; offsets at or beyond the boundary are pulled to
/// kOpeningInverseLimit of it (the map never reaches the boundary).
Eigen::Vector2d openingParameter(const GateOpening& opening, double margin,
                                 const Eigen::Vector2d& offset);
constexpr double kOpeningInverseLimit = 0.98;

/// How far an in-plane offset lies outside the opening shrunk by `margin` (0 inside), m.
double openingExcess(const GateOpening& opening, double margin, const Eigen::Vector2d& offset);

}  // namespace racer::planning
