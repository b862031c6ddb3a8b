#include "racer/sim/scenarios.h"

#include <cmath>

namespace racer::sim {
namespace {
constexpr double kDeg = M_PI / 180.0;

/// Outline samples of a gate (outer edge) in the world frame.
std::vector<Eigen::Vector3d> outline(const core::Gate& gate) {
  std::vector<Eigen::Vector3d> pts;
  const Eigen::Vector3d n = gate.normal();
  const Eigen::Vector3d v = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d u = v.cross(n).normalized();
  if (gate.shape == core::GateShape::kRing) {
    const double r = gate.radius + 0.5 * gate.thickness;
    for (int i = 0; i < 72; ++i) {
      const double a = i * 2.0 * M_PI / 72;
      pts.push_back(gate.center + r * (std::cos(a) * u + std::sin(a) * v));
    }
  } else {
    const double hw = 0.5 * gate.size.x() + gate.thickness;
    const double hh = 0.5 * gate.size.y() + gate.thickness;
    for (int i = 0; i <= 10; ++i) {
      const double f = -1.0 + 0.2 * i;
      for (double s : {-1.0, 1.0}) {
        pts.push_back(gate.center + f * hw * u + s * hh * v);
        pts.push_back(gate.center + s * hw * u + f * hh * v);
      }
    }
  }
  return pts;
}
}  // namespace

Eigen::Isometry3d forwardLookingBodyTCamera() {
  Eigen::Isometry3d body_T_camera = Eigen::Isometry3d::Identity();
  body_T_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return body_T_camera;
}

bool gateFullyVisible(const core::Gate& gate, const core::PinholeCamera& camera,
                      const Eigen::Isometry3d& world_T_camera, double margin_px) {
  const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
  for (const Eigen::Vector3d& p_world : outline(gate)) {
    const Eigen::Vector3d p = camera_T_world * p_world;
    if (p.z() < camera.min_range + 0.1 || p.z() > camera.max_range - 0.2) return false;
    const double u = camera.fx * p.x() / p.z() + camera.cx;
    const double v = camera.fy * p.y() / p.z() + camera.cy;
    if (u < margin_px || v < margin_px || u > camera.width - 1 - margin_px ||
        v > camera.height - 1 - margin_px)
      return false;
  }
  return true;
}

bool makeScenario(const ScenarioOptions& o, const core::PinholeCamera& camera, std::mt19937* rng,
                  Scenario* out) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto uni = [&](double a, double b) { return a + (b - a) * U(*rng); };
  for (int attempt = 0; attempt < o.max_attempts; ++attempt) {
    core::Gate gate;
    gate.id = "truth";
    gate.shape = o.shape;
    double half_height;
    if (o.shape == core::GateShape::kRing) {
      gate.radius = uni(o.min_radius, o.max_radius);
      gate.thickness = o.tube_diameter;
      half_height = gate.radius + 0.5 * gate.thickness;
    } else {
      gate.size = Eigen::Vector2d(uni(o.rect_size_min.x(), o.rect_size_max.x()),
                                  uni(o.rect_size_min.y(), o.rect_size_max.y()));
      gate.thickness = o.rect_thickness;
      half_height = 0.5 * gate.size.y() + gate.thickness;
    }
    const double distance = uni(o.min_distance, o.max_distance);
    const double bearing = uni(-o.max_bearing_deg, o.max_bearing_deg) * kDeg;
    const double height = uni(half_height + o.min_clearance, half_height + o.min_clearance + 1.5);
    const double dz = height - o.camera_height;
    if (std::abs(dz) >= distance) continue;
    const double horizontal = std::sqrt(distance * distance - dz * dz);
    const Eigen::Vector3d eye(0.0, 0.0, o.camera_height);
    gate.center = eye + horizontal * Eigen::Vector3d(std::cos(bearing), std::sin(bearing), 0.0) +
                  Eigen::Vector3d(0.0, 0.0, dz);
    // Gates only yaw: the off-axis angle is between the normal and the horizontal line of sight
    // (plus the small elevation of the line of sight).
    const double angle = uni(o.min_angle_deg, o.max_angle_deg) * (U(*rng) < 0.5 ? -1.0 : 1.0);
    gate.yaw_deg = bearing / kDeg + angle;
    gate.motion = std::make_shared<core::StaticMotion>(gate.center);

    Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
    world_T_body.translation() = eye;
    const Eigen::Isometry3d world_T_camera = world_T_body * camera.body_T_camera;
    if (o.require_fully_visible && !gateFullyVisible(gate, camera, world_T_camera)) continue;

    World world;
    world.setGround(o.ground);
    world.addGate(gate);
    // Clutter outside the gate's neighbourhood (so it neither touches nor occludes the gate).
    const Eigen::Vector3d los = (gate.center - eye).normalized();
    const Eigen::Vector2d los2 = los.head<2>().normalized();
    const Eigen::Vector2d side(-los2.y(), los2.x());
    const double keep_out = half_height + 0.8;
    auto clutterXY = [&](double* along_out) {
      const double along = uni(1.5, 9.0);
      double lateral = uni(keep_out, keep_out + 3.0) * (U(*rng) < 0.5 ? -1.0 : 1.0);
      // Lateral offset scaled with range so clutter stays roughly in view.
      lateral *= std::max(0.5, along / std::max(distance, 1.0));
      *along_out = along;
      return Eigen::Vector2d(eye.head<2>() + along * los2 + lateral * side);
    };
    for (int k = 0; k < o.poles; ++k) {
      double along;
      const Eigen::Vector2d xy = clutterXY(&along);
      world.addPole(xy, uni(0.03, 0.12), uni(1.5, 4.0));
    }
    for (int k = 0; k < o.spheres; ++k) {
      double along;
      const Eigen::Vector2d xy = clutterXY(&along);
      const double r = uni(0.15, 0.6);
      world.addSphere(Eigen::Vector3d(xy.x(), xy.y(), uni(r + 0.2, 3.0)), r);
    }
    out->world = std::move(world);
    out->gate = gate;
    out->world_T_body = world_T_body;
    out->world_T_camera = world_T_camera;
    out->distance = distance;
    Eigen::Vector3d n = gate.normal();
    if (n.dot(gate.center - eye) < 0.0) n = -n;
    out->angle_deg = std::acos(std::min(1.0, std::abs(n.dot(los)))) / kDeg;
    const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
    out->center_camera = camera_T_world * gate.center;
    out->normal_camera = camera_T_world.linear() * n;
    return true;
  }
  return false;
}

}  // namespace racer::sim
