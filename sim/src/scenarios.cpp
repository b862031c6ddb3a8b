#include "racer/sim/scenarios.h"

#include <cmath>

#include "racer/sim/depth_camera.h"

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
/// Centre-line samples of a gate (ring centre-line, or the middle of the rectangle's bars).
std::vector<Eigen::Vector3d> centreLine(const core::Gate& gate, int samples) {
  std::vector<Eigen::Vector3d> pts;
  const Eigen::Vector3d n = gate.normal();
  const Eigen::Vector3d v = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d u = v.cross(n).normalized();
  if (gate.shape == core::GateShape::kRing) {
    for (int i = 0; i < samples; ++i) {
      const double a = i * 2.0 * M_PI / samples;
      pts.push_back(gate.center + gate.radius * (std::cos(a) * u + std::sin(a) * v));
    }
  } else {
    const double hw = 0.5 * (gate.size.x() + gate.thickness);
    const double hh = 0.5 * (gate.size.y() + gate.thickness);
    const int per_side = std::max(1, samples / 4);
    for (int i = 0; i < per_side; ++i) {
      const double f = -1.0 + 2.0 * (i + 0.5) / per_side;
      for (double s : {-1.0, 1.0}) {
        pts.push_back(gate.center + f * hw * u + s * hh * v);
        pts.push_back(gate.center + s * hw * u + f * hh * v);
      }
    }
  }
  return pts;
}
}  // namespace

ScenarioOptions realisticScenarioOptions(core::GateShape shape) {
  ScenarioOptions o;
  o.shape = shape;
  o.min_distance = 2.0;
  o.max_distance = 7.0;
  o.max_angle_deg = 60.0;
  o.min_radius = 0.4;
  o.max_radius = 1.0;
  o.tube_diameter = 0.04;
  o.max_tube_diameter = 0.12;
  o.rect_size_min = Eigen::Vector2d(0.8, 0.8);
  o.rect_size_max = Eigen::Vector2d(2.0, 2.0);
  o.max_bearing_deg = 35.0;
  o.max_clearance = 1.2;
  o.max_roll_deg = 20.0;
  o.occluding_poles = 1;
  o.walls = 2;
  o.require_fully_visible = false;
  o.min_visible_fraction = 0.6;
  return o;
}

double visibleOutlineFraction(const core::Gate& gate, const core::PinholeCamera& camera,
                              const Eigen::Isometry3d& world_T_camera, const Scene& scene) {
  const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
  const Eigen::Vector3d eye = world_T_camera.translation();
  const std::vector<Eigen::Vector3d> pts = centreLine(gate, 72);
  const double front = 0.5 * gate.thickness;
  int visible = 0;
  for (const Eigen::Vector3d& c_world : pts) {
    // The front surface of the tube / bar, towards the camera.
    const Eigen::Vector3d p_world = c_world - front * (c_world - eye).normalized();
    const Eigen::Vector3d p = camera_T_world * p_world;
    if (p.z() < camera.min_range || p.z() > camera.max_range) continue;
    const double u = camera.fx * p.x() / p.z() + camera.cx;
    const double v = camera.fy * p.y() / p.z() + camera.cy;
    if (u < 0.0 || v < 0.0 || u > camera.width - 1.0 || v > camera.height - 1.0) continue;
    // Ray eye + s (p - eye), s in (0, 0.99): hidden when any other primitive is hit first.
    const Eigen::Vector3d d = p_world - eye;
    const double s_max = 0.99;
    bool hidden = false;
    for (const CylinderPrimitive& c : scene.cylinders)
      hidden |= intersectCylinder(eye, d, c, 1e-6, s_max) > 0.0;
    for (const SpherePrimitive& c : scene.spheres)
      hidden |= intersectSphere(eye, d, c, 1e-6, s_max) > 0.0;
    for (const EllipsoidPrimitive& c : scene.ellipsoids)
      hidden |= intersectEllipsoid(eye, d, c, 1e-6, s_max) > 0.0;
    if (gate.shape == core::GateShape::kRing) {  // rectangle bars are boxes of the gate itself
      for (const BoxPrimitive& c : scene.boxes)
        hidden |= intersectBox(eye, d, c, 1e-6, s_max) > 0.0;
    }
    if (scene.ground && d.z() < 0.0 && eye.z() > scene.ground_height &&
        (scene.ground_height - eye.z()) / d.z() < s_max)
      hidden = true;
    visible += !hidden;
  }
  return pts.empty() ? 0.0 : double(visible) / pts.size();
}

Eigen::Isometry3d forwardLookingBodyTCamera() {
  Eigen::Isometry3d body_T_camera = Eigen::Isometry3d::Identity();
  body_T_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return body_T_camera;
}

Scene Scenario::scene() const {
  Scene s = world.scene(0.0);
  for (std::size_t k = 0; k < walls.size(); ++k) {
    s.boxes.push_back(walls[k]);
    s.box_labels.resize(s.boxes.size() - 1, 0);
    s.box_labels.push_back(kWallLabelBase + static_cast<int>(k));
  }
  return s;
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
      gate.thickness = o.max_tube_diameter > o.tube_diameter
                           ? uni(o.tube_diameter, o.max_tube_diameter)
                           : o.tube_diameter;
      half_height = gate.radius + 0.5 * gate.thickness;
    } else {
      // Height drawn before width (core/random.h: the recorded order).
      const double size_y = uni(o.rect_size_min.y(), o.rect_size_max.y());
      const double size_x = uni(o.rect_size_min.x(), o.rect_size_max.x());
      gate.size = Eigen::Vector2d(size_x, size_y);
      gate.thickness = o.rect_thickness;
      half_height = 0.5 * gate.size.y() + gate.thickness;
    }
    const double distance = uni(o.min_distance, o.max_distance);
    const double bearing = uni(-o.max_bearing_deg, o.max_bearing_deg) * kDeg;
    const double max_clearance =
        o.max_clearance >= o.min_clearance ? o.max_clearance : o.min_clearance + 1.5;
    const double height = uni(half_height + o.min_clearance, half_height + max_clearance);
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
    if (o.max_roll_deg > 0.0)  // body x is forward: roll about it rolls the image
      world_T_body.linear() =
          Eigen::AngleAxisd(uni(-o.max_roll_deg, o.max_roll_deg) * kDeg, Eigen::Vector3d::UnitX())
              .toRotationMatrix();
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
      const double pole_height = uni(1.5, 4.0);  // before the radius (core/random.h)
      world.addPole(xy, uni(0.03, 0.12), pole_height);
    }
    for (int k = 0; k < o.spheres; ++k) {
      double along;
      const Eigen::Vector2d xy = clutterXY(&along);
      const double r = uni(0.15, 0.6);
      world.addSphere(Eigen::Vector3d(xy.x(), xy.y(), uni(r + 0.2, 3.0)), r);
    }
    for (int k = 0; k < o.occluding_poles; ++k) {
      // Half of the scenes get a pole between camera and gate, crossing the gate's image.
      if (U(*rng) < 0.5) continue;
      const double f = uni(0.3, 0.8);
      const double lateral = uni(-0.8, 0.8) * half_height * f;
      const Eigen::Vector2d xy = eye.head<2>() + f * horizontal * los2 + lateral * side;
      world.addPole(xy, uni(0.03, 0.08), 4.0);
    }
    std::vector<BoxPrimitive> walls;
    if (o.walls >= 1) {  // a wall behind the gate, roughly facing the camera
      BoxPrimitive wall;
      const double behind = horizontal + uni(0.8, 3.0);
      const Eigen::Vector2d xy = eye.head<2>() + behind * los2 + uni(-2.0, 2.0) * side;
      const double yaw = std::atan2(los2.y(), los2.x()) + uni(-30.0, 30.0) * kDeg;
      wall.center = Eigen::Vector3d(xy.x(), xy.y(), 2.0);
      wall.rotation = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      wall.half_extent = Eigen::Vector3d(0.1, uni(3.0, 6.0), 2.0);
      walls.push_back(wall);
    }
    if (o.walls >= 2) {  // a side wall along the line of sight, out of the gate's way
      BoxPrimitive wall;
      const double lateral = (keep_out + uni(1.0, 3.0)) * (U(*rng) < 0.5 ? -1.0 : 1.0);
      const Eigen::Vector2d xy = eye.head<2>() + 0.5 * horizontal * los2 + lateral * side;
      wall.center = Eigen::Vector3d(xy.x(), xy.y(), 2.0);
      wall.rotation = Eigen::AngleAxisd(std::atan2(los2.y(), los2.x()), Eigen::Vector3d::UnitZ())
                          .toRotationMatrix();
      wall.half_extent = Eigen::Vector3d(4.0, 0.1, 2.0);
      walls.push_back(wall);
    }
    double visible = 1.0;
    if (!o.require_fully_visible) {
      Scene scene = world.scene(0.0);
      // Rectangle bars are boxes of the gate itself; walls stand behind (never in front).
      if (gate.shape == core::GateShape::kRing)
        scene.boxes.insert(scene.boxes.end(), walls.begin(), walls.end());
      visible = visibleOutlineFraction(gate, camera, world_T_camera, scene);
      if (visible < o.min_visible_fraction) continue;
    }
    out->visible_fraction = visible;
    out->clearance = height - half_height;
    out->world = std::move(world);
    out->walls = walls;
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
