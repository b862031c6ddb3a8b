#pragma once
// Gate detector for one depth frame (docs/ARCHITECTURE.md "perception"):
//   validate -> point grid -> ground removal -> image-space connected components ->
//   per component: PCL SACMODEL_CIRCLE3D RANSAC -> own Gauss-Newton 3-D circle refit on the
//   full-resolution points with a per-point tube-bias correction -> coverage / hole tests;
//   otherwise plane RANSAC + rectangular frame fit; whatever is left -> obstacle ellipsoids.
//
// PCL 1.13's SampleConsensusModelCircle3D::optimizeModelCoefficients is a no-op, hence the own
// refit. The camera sees only the near half of the tube: points sampled uniformly across the
// projected tube sit on average (pi/4) r in front of the centre line (mean of sqrt(1 - x^2) over
// x in [-1, 1]), so every point is shifted by that amount away from the camera along its ray.

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/perception/depth_frame.h"
#include "racer/perception/detections.h"
#include "racer/perception/obstacle_detector.h"
#include "racer/perception/segmentation.h"

namespace racer::perception {

struct GateDetectorOptions {
  SegmentationOptions segmentation;
  ObstacleDetectorOptions obstacles;
  bool detect_obstacles = true;
  bool allow_non_finite = false;  ///< treat NaN/Inf as missing returns instead of rejecting
  /// Depth noise from the camera's stereo model when it has one: segmentation.noise_k becomes
  /// max(noise_k, camera.stereo.sigmaK(fx)) for the frame.
  bool use_camera_noise = true;

  // Rings.
  bool detect_rings = true;
  double min_radius = 0.3;     ///< m, ring centre-line radius search range
  double max_radius = 2.0;     ///< m
  double tube_radius = 0.025;  ///< m, prior tube radius (first fit, inlier band)
  /// m; > 0 when the gates' tube radius is known (track map, `racer detect --gate-thickness`):
  /// used instead of the prior and never re-estimated.
  double known_tube_radius = 0.0;
  bool estimate_tube_radius = true;  ///< re-fit with the tube radius measured in the image
  /// m; a larger estimated tube (cross-section) is a blob, e.g. a far sphere's rim, not a ring
  double max_tube_radius = 0.10;
  double tube_bias = M_PI / 4.0;  ///< shift of each point along its ray, in tube radii
  double inlier_sigmas = 3.0;     ///< inlier band = tube_radius + inlier_sigmas sigma(z) + 1 cm
  int ransac_max_points = 200;    ///< cells handed to RANSAC (subsampled evenly)
  int ransac_iterations = 300;
  int refit_rounds = 2;             ///< re-gate inliers + Gauss-Newton rounds
  int refit_max_points = 800;       ///< full-resolution points used by the refit (thinned evenly)
  double max_center_share = 0.1;    ///< cells within 0.4 R of the centroid (filled blob -> no ring)
  int angular_bins = 36;            ///< for the coverage test
  double min_coverage = 0.8;        ///< occupied / observable bins
  double min_visible = 0.5;         ///< observable bins / all bins (rejects rings mostly outside)
  double max_blocked = 0.4;         ///< hole test: share of rays through the inside that hit
                                    ///< something in front of the ring plane (sphere, disc, wall)
  double max_roundness_rms = 0.01;  ///< m (+ expected noise): RMS of per-bin mean radial
                                    ///< residuals; square frames fail it
  int min_ring_inliers = 25;        ///< full-resolution points
  /// Run the coverage, visibility, hole and roundness tests, with slack, already on the first
  /// refit and drop a hypothesis failing them before the remaining refits (saves time; the
  /// final tests decide either way).
  bool early_ring_tests = true;
  int max_rings_per_cluster = 2;
  /// Completion also takes cells removed with a wall plane that lie on the circle's tube in
  /// the image and at least this many sigma(z) in front of that plane (a wall close behind
  /// the ring swallows its tube at range); 0 = wall cells are never taken.
  double ring_plane_cell_sigmas = 2.0;
  /// m; small components (arcs, at most 200 grid cells) whose image boxes lie within this gap
  /// of each other (at their range) and whose centroids lie within 2 max_radius are tried as
  /// one ring before the per-component fits (a thin tube at range, or one cut by a pole or a
  /// wall's plane removal, falls apart into arcs too short to carry a circle each). As
  /// rect_join_gap: the shadow of a 6-16 cm pole at 30-80 % of the range is 0.1-0.55 m wide
  /// at the gate. 0 = off.
  double ring_join_gap = 0.6;

  // Rectangles.
  bool detect_rectangles = true;
  double min_rect_side = 0.4;   ///< m, outer frame side range
  double max_rect_side = 4.0;   ///< m
  double max_bar_ratio = 0.25;  ///< bar width / smaller outer side (above: a solid plate)
  /// Share of the observable segments (8 per side) holding points; a segment inside the image
  /// behind something clearly in front of the plane (a pole) is not observable.
  double min_side_occupancy = 0.75;
  int min_observable_segments = 3;  ///< per side; fewer leave that edge of the frame unseen
  int min_rect_corners = 2;         ///< of 4 corners holding bar ends; an empty one must be
                                    ///< occluded or outside the image (rings leave all empty)
  /// Share of the plane inliers allowed inside the opening (1.5 bar widths in from the outer
  /// edges): a disc or a sphere's cap fills it.
  double max_opening_share = 0.1;
  double rect_plane_band = 0.06;  ///< m; plane inlier band = this + inlier_sigmas sigma(z)
  /// deg; frame planes seen more obliquely (normal vs line of sight) are rejected
  double max_rect_incidence_deg = 75.0;
  /// m; a frame piece that fails the side tests is joined with other components in its plane
  /// whose in-plane box lies within this gap of its own (the shadow of a pole in front: 6-16 cm
  /// at 30-80 % of the range is 0.1-0.55 m wide at the gate), 0 = no completion.
  double rect_join_gap = 0.6;

  /// False with "field: reason" when an option is out of range.
  bool isValid(std::string* why) const;
};

/// World up (+z) expressed in the camera frame: the gravity prior of GateDetector::detect.
Eigen::Vector3d upInCamera(const Eigen::Isometry3d& world_T_camera);

class GateDetector {
 public:
  explicit GateDetector(GateDetectorOptions options = {});
  ~GateDetector();
  GateDetector(GateDetector&&) noexcept;
  GateDetector& operator=(GateDetector&&) noexcept;

  const GateDetectorOptions& options() const { return options_; }

  /// Detects gates and obstacles; results are always in the camera frame (transformDetections
  /// maps them elsewhere, the runtime turns them into world measurements). `up_camera`, when
  /// known (from the pose: upInCamera(world_T_camera)), is the world-up direction in the camera
  /// frame and the prior for the ground; without it the extrinsics of a level body give the
  /// prior and the ground plane found in the cloud the rectangle's vertical. Bad frames give no
  /// detections and a status + message in the summary; never throws for bad input. Buffers are
  /// reused between calls (not thread-safe per instance).
  FrameDetections detect(const DepthFrame& frame, const core::PinholeCamera& camera,
                         const Eigen::Vector3d* up_camera = nullptr);

 private:
  struct Impl;
  GateDetectorOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace racer::perception
