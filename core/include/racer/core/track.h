#pragma once
// Race track description: gates, their flying order, obstacles, start and finish.

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <vector>

#include "racer/core/time_function.h"

namespace racer::core {

enum class GateShape { kRing, kRectangle };

/// Wanted body z-axis while crossing a narrow gap (paper §IV-B.2).
struct GateAttitude {
  Eigen::Vector3d z_des = Eigen::Vector3d::UnitZ();  ///< unit vector, world frame
  double tolerance = 0.1;                            ///< theta_tol in (0, 1)
};

/// What an organiser publishes about a moving gate or obstacle when the motion itself is not
/// given (the prior map of learnt motion): that it moves, and how fast and how far at most.
struct MotionBound {
  double max_speed = 0.0;      ///< m/s, bound of the centre's speed
  double max_excursion = 0.0;  ///< m, bound of the centre's distance from `center`
};

/// Bound of a motion sampled over [0, horizon] every `step` s (its speed and distance from center).
MotionBound sampleMotionBound(const TimeFunction& motion, const Eigen::Vector3d& center,
                              double horizon = 60.0, double step = 0.01);

struct Gate {
  std::string id;
  GateShape shape = GateShape::kRing;
  double radius = 1.0;             ///< ring: centre-line radius of the tube, m
  double thickness = 0.05;         ///< ring: tube diameter; rectangle: frame bar width, m
  Eigen::Vector2d size{1.0, 1.0};  ///< rectangle opening [width, height], m
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< centre at rest / motion centre
  double yaw_deg = 0.0;            ///< heading of the gate normal (flying direction) about z
  TimeFunctionPtr motion;          ///< centre as a function of time (never null once loaded)
  double prior_uncertainty = 0.0;  ///< m; prior map is off by up to this per seed
  std::optional<GateAttitude> attitude;
  /// Published bound of a gate that moves with an unknown motion (`motion` is then static).
  std::optional<MotionBound> motion_bound;

  /// Unit normal (flying direction) in the world frame.
  Eigen::Vector3d normal() const;
  /// Radius of the free opening (ring: radius - thickness/2; rectangle: half the smaller side).
  double openingRadius() const;
  /// Extent of the gate in its plane (ring: centre-line radius; rectangle: half the larger
  /// side), m: the scale of crossing zones and of drawings.
  double extent() const;
  /// The motion is not static, or a motion bound says it moves.
  bool isMoving() const;
  /// Distance (m) from p_world to the frame's surface with the centre at motion(t) (0 inside
  /// the frame): ring, a torus of tube diameter `thickness`; rectangle, four bars of width
  /// `thickness` around the opening (gate axes n, u = e_z x n, e_z, as the renderer builds it).
  double frameDistance(double t, const Eigen::Vector3d& p_world) const;
};

struct Obstacle {
  std::string id;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d semi_axes{0.5, 0.5, 0.5};  ///< m
  Eigen::Vector3d rpy_deg = Eigen::Vector3d::Zero();
  TimeFunctionPtr motion;  ///< centre as a function of time (never null once loaded)
  /// Published bound of an obstacle that moves with an unknown motion (`motion` is static).
  std::optional<MotionBound> motion_bound;

  /// The motion is not static, or a motion bound says it moves (as Gate::isMoving).
  bool isMoving() const;

  /// Rotation of the ellipsoid's axes into the world frame (R = Rz(yaw) Ry(pitch) Rx(roll)).
  Eigen::Matrix3d worldRotation() const;
  /// Shape matrix H = R diag(1/a^2, 1/b^2, 1/c^2) R^T so that inside means (x-y)^T H (x-y) < 1.
  Eigen::Matrix3d shapeMatrix() const;
  /// (x - y(t))^T H (x - y(t)) with the semi-axes grown by `inflation` (m): < 1 means inside.
  double ellipsoidValue(double t, const Eigen::Vector3d& p_world, double inflation = 0.0) const;
};

struct Track {
  std::string name;
  Eigen::Vector3d start_position = Eigen::Vector3d::Zero();
  Eigen::Vector3d start_velocity = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector3d> finish_position;
  std::vector<Gate> gates;
  std::vector<int> sequence;  ///< indices into gates, flying order (repeats allowed)
  std::vector<Obstacle> obstacles;

  /// Gate at position k of the flying order.
  const Gate& sequenceGate(int k) const { return gates[sequence[k]]; }
};

}  // namespace racer::core
