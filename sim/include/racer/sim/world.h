#pragma once
// Simulated world: the geometry of a race track (ring and rectangle gates, ellipsoid obstacles,
// the ground plane z = 0) plus free-standing clutter (poles, spheres), evaluated at a time t as a
// flat list of primitives that the depth renderer intersects. World frame: z up.

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "racer/core/track.h"

namespace racer::sim {

/// Torus about `axis` (unit): centre-line radius `major_radius`, tube radius `minor_radius`.
struct TorusPrimitive {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
  double major_radius = 1.0;    ///< m
  double minor_radius = 0.025;  ///< m
};

/// Oriented box: points p with |R^T (p - c)|_i <= half_extent_i.
struct BoxPrimitive {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< box axes in the world (columns)
  Eigen::Vector3d half_extent{0.5, 0.5, 0.5};              ///< m
};

/// Ellipsoid: (p - c)^T R diag(1/a^2) R^T (p - c) <= 1.
struct EllipsoidPrimitive {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d semi_axes{0.5, 0.5, 0.5};  ///< m
};

/// Finite solid cylinder from `base` along unit `axis` for `height`, with end caps.
struct CylinderPrimitive {
  Eigen::Vector3d base = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double radius = 0.05;  ///< m
  double height = 2.0;   ///< m
};

struct SpherePrimitive {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.5;  ///< m
};

/// Everything that exists at one time instant. Each primitive carries a label (>= 1) that the
/// renderer can write into a label image; 0 means "nothing hit".
struct Scene {
  std::vector<TorusPrimitive> tori;
  std::vector<BoxPrimitive> boxes;
  std::vector<EllipsoidPrimitive> ellipsoids;
  std::vector<CylinderPrimitive> cylinders;
  std::vector<SpherePrimitive> spheres;
  std::vector<int> torus_labels, box_labels, ellipsoid_labels, cylinder_labels, sphere_labels;
  bool ground = true;          ///< the plane z = ground_height (seen from above only)
  double ground_height = 0.0;  ///< m
  int ground_label = 1;
};

/// Label scheme of World::scene(): 1 ground, 100 + i gate i, 200 + j obstacle j,
/// 300 + k clutter pole k, 400 + k clutter sphere k.
constexpr int kGroundLabel = 1;
constexpr int kGateLabelBase = 100;
constexpr int kObstacleLabelBase = 200;
constexpr int kPoleLabelBase = 300;
constexpr int kSphereLabelBase = 400;

class World {
 public:
  World() = default;
  /// Copies the gates and obstacles of a loaded track (motions are shared, immutable).
  explicit World(const core::Track& track);

  /// Free-standing clutter (static): vertical pole standing on the ground at (x, y).
  void addPole(const Eigen::Vector2d& xy, double radius, double height);
  void addCylinder(const CylinderPrimitive& cylinder);
  void addSphere(const Eigen::Vector3d& center, double radius);
  void addGate(const core::Gate& gate);
  void addObstacle(const core::Obstacle& obstacle);
  void setGround(bool enabled, double height = 0.0);

  const std::vector<core::Gate>& gates() const { return gates_; }
  const std::vector<core::Obstacle>& obstacles() const { return obstacles_; }

  /// Gate centre at time t (gate.motion, or gate.center when no motion is set).
  Eigen::Vector3d gateCenter(int index, double t) const;
  Eigen::Vector3d obstacleCenter(int index, double t) const;

  /// All primitives at time t. Ring gate: torus with axis = gate normal, centre-line radius
  /// `radius`, tube radius thickness / 2. Rectangle gate: four boxes framing an opening of
  /// size [w, h] (w horizontal in the gate plane, h vertical), bar width and depth `thickness`.
  Scene scene(double t) const;

  /// The prior map the drone is given: each gate's centre (and its motion) shifted by a vector
  /// drawn uniformly in the ball of radius gate.prior_uncertainty (seeded std::mt19937,
  /// reproducible per seed).
  std::vector<core::Gate> priorMap(std::uint32_t seed) const;

 private:
  std::vector<core::Gate> gates_;
  std::vector<core::Obstacle> obstacles_;
  std::vector<CylinderPrimitive> cylinders_;
  std::vector<SpherePrimitive> spheres_;
  bool ground_ = true;
  double ground_height_ = 0.0;
};

/// Boxes of a rectangle gate's frame centred at `center` (exposed for tests).
std::vector<BoxPrimitive> rectangleFrameBoxes(const core::Gate& gate,
                                              const Eigen::Vector3d& center);

using core::OffsetMotion;

}  // namespace racer::sim
