#pragma once
// Randomised, seeded synthetic detection scenes (one gate in front of a level camera, with
// ground and clutter) for accuracy tests and benchmarks. Ground truth comes with each scene.
// Optional realism (all off by default, so default scenes are unchanged): camera roll, poles
// in front of the gate, walls behind / beside it, gates cut by the image border, gates standing
// on the ground, a range of tube thicknesses. realisticScenarioOptions() turns them on.

#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/track.h"
#include "racer/sim/world.h"

namespace racer::sim {

/// Standard depth-camera mounting: OpenCV camera axes (x right, y down, z forward) in the body
/// frame (x forward, y left, z up), i.e. body_T_camera rotation [[0,0,1],[-1,0,0],[0,-1,0]].
Eigen::Isometry3d forwardLookingBodyTCamera();

struct ScenarioOptions {
  core::GateShape shape = core::GateShape::kRing;
  double min_distance = 2.0, max_distance = 8.0;     ///< m, camera to gate centre
  double min_angle_deg = 0.0, max_angle_deg = 50.0;  ///< gate normal vs line of sight
  double min_radius = 0.5, max_radius = 1.5;         ///< ring centre-line radius, m
  double tube_diameter = 0.05;                       ///< m
  Eigen::Vector2d rect_size_min{0.8, 0.8}, rect_size_max{2.4, 2.4};  ///< opening, m
  double rect_thickness = 0.1;                                       ///< m
  double max_bearing_deg = 30.0;  ///< horizontal direction of the gate
  double camera_height = 1.5;     ///< m
  double min_clearance = 0.4;     ///< m, gate bottom above the ground
  int poles = 3;                  ///< clutter (kept out of the gate's view)
  int spheres = 2;
  bool ground = true;
  bool require_fully_visible = true;  ///< gate outline inside the image
  int max_attempts = 200;             ///< per scene
  // Realism (defaults keep the scenes above; each draws random numbers only when on).
  double max_clearance = -1.0;      ///< m, gate bottom above ground <= this (< 0: min + 1.5)
  double max_tube_diameter = -1.0;  ///< m, rings: tube drawn in [tube_diameter, this] (< 0: off)
  double max_roll_deg = 0.0;        ///< camera roll about its optical axis, uniform +-
  int occluding_poles = 0;          ///< vertical poles between the camera and the gate
  int walls = 0;                    ///< 1: wall behind the gate, 2: and one beside the line
  /// Scenes whose visible outline share (inside the image, in range, unoccluded) is below
  /// this are redrawn; only used when require_fully_visible is false.
  double min_visible_fraction = 0.0;
};

/// Rings and rectangles at 2-7 m, up to 60 deg incidence, tubes 4-12 cm, roll +-20 deg, a pole
/// in front of the gate (half of the scenes), walls, clutter, gates cut by the image border
/// (>= 60 % of the outline visible).
ScenarioOptions realisticScenarioOptions(core::GateShape shape);

struct Scenario {
  World world;
  core::Gate gate;  ///< ground truth (world frame)
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d world_T_camera = Eigen::Isometry3d::Identity();
  double distance = 0.0;   ///< m
  double angle_deg = 0.0;  ///< gate normal vs line of sight
  /// Gate centre / normal (pointing away from the camera) in the camera frame.
  Eigen::Vector3d center_camera = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_camera = Eigen::Vector3d::UnitZ();
  double visible_fraction = 1.0;    ///< share of the centre-line outline that the camera sees
  double clearance = 0.0;           ///< m, lowest point of the gate above the ground
  std::vector<BoxPrimitive> walls;  ///< static walls (not part of `world`), label 500 + k

  /// world.scene(0) plus the walls: what the camera sees.
  Scene scene() const;
};

constexpr int kWallLabelBase = 500;

/// Share of the gate's centre-line outline (front surface) that projects inside the image, in
/// range, and is not hidden by another primitive of `scene` (the gate itself excluded).
double visibleOutlineFraction(const core::Gate& gate, const core::PinholeCamera& camera,
                              const Eigen::Isometry3d& world_T_camera, const Scene& scene);

/// True when the gate's outer outline projects inside the image (margin in px) and range.
bool gateFullyVisible(const core::Gate& gate, const core::PinholeCamera& camera,
                      const Eigen::Isometry3d& world_T_camera, double margin_px = 3.0);

/// Draws one scene; the camera's body_T_camera gives the camera pose from a level body.
/// Returns false if no valid scene was found within max_attempts.
bool makeScenario(const ScenarioOptions& options, const core::PinholeCamera& camera,
                  std::mt19937* rng, Scenario* out);

}  // namespace racer::sim
