#include "racer/sim/world.h"

#include <cmath>
#include <random>

#include "racer/core/random.h"

namespace racer::sim {

World::World(const core::Track& track) {
  for (const core::Gate& g : track.gates) addGate(g);
  for (const core::Obstacle& o : track.obstacles) addObstacle(o);
}

void World::addPole(const Eigen::Vector2d& xy, double radius, double height) {
  CylinderPrimitive c;
  c.base = Eigen::Vector3d(xy.x(), xy.y(), ground_height_);
  c.axis = Eigen::Vector3d::UnitZ();
  c.radius = radius;
  c.height = height;
  cylinders_.push_back(c);
}

void World::addCylinder(const CylinderPrimitive& cylinder) {
  CylinderPrimitive c = cylinder;
  c.axis.normalize();
  cylinders_.push_back(c);
}

void World::addSphere(const Eigen::Vector3d& center, double radius) {
  spheres_.push_back({center, radius});
}

void World::addGate(const core::Gate& gate) {
  gates_.push_back(gate);
  if (!gates_.back().motion)
    gates_.back().motion = std::make_shared<core::StaticMotion>(gate.center);
}

void World::addObstacle(const core::Obstacle& obstacle) {
  obstacles_.push_back(obstacle);
  if (!obstacles_.back().motion)
    obstacles_.back().motion = std::make_shared<core::StaticMotion>(obstacle.center);
}

void World::setGround(bool enabled, double height) {
  ground_ = enabled;
  ground_height_ = height;
}

Eigen::Vector3d World::gateCenter(int index, double t) const {
  const core::Gate& g = gates_.at(index);
  return g.motion ? g.motion->position(t) : g.center;
}

Eigen::Vector3d World::obstacleCenter(int index, double t) const {
  const core::Obstacle& o = obstacles_.at(index);
  return o.motion ? o.motion->position(t) : o.center;
}

std::vector<BoxPrimitive> rectangleFrameBoxes(const core::Gate& gate,
                                              const Eigen::Vector3d& center) {
  // Gate frame: n = flying direction (horizontal), u = e_z x n (horizontal, in the gate plane),
  // v = e_z. The opening is w along u and h along v; bars have square cross-section t x t.
  const Eigen::Vector3d n = gate.normal();
  const Eigen::Vector3d v = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d u = v.cross(n).normalized();
  Eigen::Matrix3d rotation;
  rotation.col(0) = n;
  rotation.col(1) = u;
  rotation.col(2) = v;
  const double w = gate.size.x(), h = gate.size.y(), t = gate.thickness;
  std::vector<BoxPrimitive> boxes;
  // Top and bottom bars span the full outer width; side bars fill the opening's height.
  for (double sign : {-1.0, 1.0}) {
    BoxPrimitive horizontal;
    horizontal.center = center + sign * (0.5 * h + 0.5 * t) * v;
    horizontal.rotation = rotation;
    horizontal.half_extent = Eigen::Vector3d(0.5 * t, 0.5 * w + t, 0.5 * t);
    boxes.push_back(horizontal);
    BoxPrimitive vertical;
    vertical.center = center + sign * (0.5 * w + 0.5 * t) * u;
    vertical.rotation = rotation;
    vertical.half_extent = Eigen::Vector3d(0.5 * t, 0.5 * t, 0.5 * h);
    boxes.push_back(vertical);
  }
  return boxes;
}

Scene World::scene(double t) const {
  Scene s;
  s.ground = ground_;
  s.ground_height = ground_height_;
  s.ground_label = kGroundLabel;
  for (std::size_t i = 0; i < gates_.size(); ++i) {
    const core::Gate& g = gates_[i];
    const Eigen::Vector3d c = gateCenter(static_cast<int>(i), t);
    const int label = kGateLabelBase + static_cast<int>(i);
    if (g.shape == core::GateShape::kRing) {
      s.tori.push_back({c, g.normal(), g.radius, 0.5 * g.thickness});
      s.torus_labels.push_back(label);
    } else {
      for (const BoxPrimitive& b : rectangleFrameBoxes(g, c)) {
        s.boxes.push_back(b);
        s.box_labels.push_back(label);
      }
    }
  }
  for (std::size_t j = 0; j < obstacles_.size(); ++j) {
    const core::Obstacle& o = obstacles_[j];
    s.ellipsoids.push_back(
        {obstacleCenter(static_cast<int>(j), t), o.worldRotation(), o.semi_axes});
    s.ellipsoid_labels.push_back(kObstacleLabelBase + static_cast<int>(j));
  }
  for (std::size_t k = 0; k < cylinders_.size(); ++k) {
    s.cylinders.push_back(cylinders_[k]);
    s.cylinder_labels.push_back(kPoleLabelBase + static_cast<int>(k));
  }
  for (std::size_t k = 0; k < spheres_.size(); ++k) {
    s.spheres.push_back(spheres_[k]);
    s.sphere_labels.push_back(kSphereLabelBase + static_cast<int>(k));
  }
  return s;
}

std::vector<core::Gate> World::priorMap(std::uint32_t seed) const {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<core::Gate> prior = gates_;
  for (core::Gate& g : prior) {
    // Uniform in a ball: isotropic direction, radius r = R U^(1/3) (volume element r^2 dr).
    Eigen::Vector3d dir = core::drawVector3(normal, rng);
    const double r = g.prior_uncertainty * std::cbrt(uniform(rng));
    if (dir.norm() < 1e-12) dir = Eigen::Vector3d::UnitX();
    const Eigen::Vector3d offset = r * dir.normalized();
    if (g.prior_uncertainty <= 0.0) continue;
    g.center += offset;
    // A static gate stays a StaticMotion (so that it reads as static), a moving one is shifted.
    if (dynamic_cast<const core::StaticMotion*>(g.motion.get()))
      g.motion = std::make_shared<core::StaticMotion>(g.center);
    else
      g.motion = std::make_shared<OffsetMotion>(g.motion, offset);
  }
  return prior;
}

}  // namespace racer::sim
