#include "racer/perception/gate_detector.h"

#include <pcl/console/print.h>

#include <chrono>
#include <functional>

#include "gate_detector_impl.h"

namespace racer::perception {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

bool fail(std::string* why, const std::string& m) {
  if (why) *why = m;
  return false;
}

/// True when one of `cells` (grid indices of `seg`) lies in the grid's outer row or column.
bool touchesBorder(const Segmentation& seg, const std::vector<int>& cells) {
  for (int idx : cells) {
    const int u = idx % seg.grid_width, v = idx / seg.grid_width;
    if (u == 0 || v == 0 || u == seg.grid_width - 1 || v == seg.grid_height - 1) return true;
  }
  return false;
}

}  // namespace

bool GateDetectorOptions::isValid(std::string* why) const {
  std::string sub;
  if (!segmentation.isValid(&sub)) return fail(why, "segmentation." + sub);
  if (!obstacles.isValid(&sub)) return fail(why, "obstacles." + sub);
  if (!(min_radius > 0.0)) return fail(why, "min_radius: must be > 0");
  if (!(max_radius > min_radius)) return fail(why, "max_radius: must be > min_radius");
  if (!(tube_radius >= 0.0) || !(tube_radius < min_radius))
    return fail(why, "tube_radius: must be in [0, min_radius)");
  if (!(tube_bias >= 0.0 && tube_bias <= 1.0)) return fail(why, "tube_bias: must be in [0, 1]");
  if (!(inlier_sigmas > 0.0)) return fail(why, "inlier_sigmas: must be > 0");
  if (ransac_max_points < 10) return fail(why, "ransac_max_points: must be >= 10");
  if (ransac_iterations < 1) return fail(why, "ransac_iterations: must be >= 1");
  if (refit_rounds < 1) return fail(why, "refit_rounds: must be >= 1");
  if (angular_bins < 8 || angular_bins > 360) return fail(why, "angular_bins: must be in 8..360");
  if (!(min_coverage > 0.0 && min_coverage <= 1.0))
    return fail(why, "min_coverage: must be in (0, 1]");
  if (!(min_visible > 0.0 && min_visible <= 1.0))
    return fail(why, "min_visible: must be in (0, 1]");
  if (!(max_blocked > 0.0 && max_blocked <= 1.0))
    return fail(why, "max_blocked: must be in (0, 1]");
  if (refit_max_points < 50) return fail(why, "refit_max_points: must be >= 50");
  if (!(max_center_share > 0.0 && max_center_share <= 1.0))
    return fail(why, "max_center_share: must be in (0, 1]");
  if (!(max_roundness_rms > 0.0)) return fail(why, "max_roundness_rms: must be > 0");
  if (!(known_tube_radius >= 0.0) || !(known_tube_radius < min_radius))
    return fail(why, "known_tube_radius: must be in [0, min_radius)");
  if (!(max_tube_radius > 0.0 && max_tube_radius < min_radius))
    return fail(why, "max_tube_radius: must be in (0, min_radius)");
  if (min_ring_inliers < 5) return fail(why, "min_ring_inliers: must be >= 5");
  if (max_rings_per_cluster < 1) return fail(why, "max_rings_per_cluster: must be >= 1");
  if (!(min_rect_side > 0.0 && max_rect_side > min_rect_side))
    return fail(why, "min_rect_side: must be > 0 and < max_rect_side");
  if (!(max_bar_ratio > 0.0 && max_bar_ratio < 0.5))
    return fail(why, "max_bar_ratio: must be in (0, 0.5)");
  if (!(min_side_occupancy > 0.0 && min_side_occupancy <= 1.0))
    return fail(why, "min_side_occupancy: must be in (0, 1]");
  if (min_observable_segments < 1 || min_observable_segments > 8)
    return fail(why, "min_observable_segments: must be in 1..8");
  if (min_rect_corners < 1 || min_rect_corners > 4)
    return fail(why, "min_rect_corners: must be in 1..4");
  if (!(max_opening_share >= 0.0 && max_opening_share <= 1.0))
    return fail(why, "max_opening_share: must be in [0, 1]");
  if (!(rect_plane_band > 0.0)) return fail(why, "rect_plane_band: must be > 0");
  if (!(max_rect_incidence_deg > 0.0 && max_rect_incidence_deg < 90.0))
    return fail(why, "max_rect_incidence_deg: must be in (0, 90)");
  if (!(ring_plane_cell_sigmas >= 0.0)) return fail(why, "ring_plane_cell_sigmas: must be >= 0");
  if (!(ring_join_gap >= 0.0 && ring_join_gap < max_radius))
    return fail(why, "ring_join_gap: must be in [0, max_radius)");
  if (!(rect_join_gap >= 0.0 && rect_join_gap < max_rect_side))
    return fail(why, "rect_join_gap: must be in [0, max_rect_side)");
  return true;
}

GateDetector::Impl::Impl(const GateDetectorOptions& o)
    : options(o),
      segmenter(o.segmentation),
      obstacles(o.obstacles),
      cloud(new pcl::PointCloud<pcl::PointXYZ>) {
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);  // no per-sample warnings
  cloud->points.reserve(o.ransac_max_points);
  // A placeholder cloud so the model can be built once and re-targeted per cluster.
  cloud->points.resize(3);
  cloud->width = 3;
  cloud->height = 1;
  circle_model = std::make_shared<CircleModel>(cloud);
}

Eigen::Vector3d upInCamera(const Eigen::Isometry3d& world_T_camera) {
  return world_T_camera.linear().transpose().col(2);
}

GateDetector::GateDetector(GateDetectorOptions options)
    : options_(options), impl_(std::make_unique<Impl>(options)) {}
GateDetector::~GateDetector() = default;
GateDetector::GateDetector(GateDetector&&) noexcept = default;
GateDetector& GateDetector::operator=(GateDetector&&) noexcept = default;

FrameDetections GateDetector::detect(const DepthFrame& frame, const core::PinholeCamera& camera,
                                     const Eigen::Vector3d* up_camera) {
  const auto t_start = Clock::now();
  FrameDetections out;
  DetectionSummary& summary = out.summary;
  std::string why;
  if (!options_.isValid(&why)) {
    summary.status = FrameStatus::kInvalidOptions;
    summary.message = "options " + why;
    return out;
  }
  if (up_camera && !(up_camera->allFinite() && up_camera->norm() > 1e-9)) {
    summary.status = FrameStatus::kInvalidOptions;
    summary.message = "up_camera: must be a finite non-zero vector";
    return out;
  }
  const FrameCheck check = checkDepthFrame(frame, camera, options_.allow_non_finite);
  summary.valid_pixels = check.valid_pixels;
  summary.timings.check_ms = msSince(t_start);
  if (!check.ok()) {
    summary.status = check.status;
    summary.message = check.message;
    summary.timings.total_ms = msSince(t_start);
    return out;
  }
  Impl& im = *impl_;
  im.options = options_;
  if (options_.use_camera_noise && camera.stereo.enabled())
    im.options.segmentation.noise_k =
        std::max(options_.segmentation.noise_k, camera.stereo.sigmaK(camera.fx));
  im.segmenter.setOptions(im.options.segmentation);
  im.noise_rho = 0.0;
  im.noise_blob_px = 1.0;
  if (options_.use_camera_noise && camera.stereo.enabled()) {
    im.noise_rho = camera.stereo.correlated_share;
    im.noise_blob_px = camera.stereo.correlation_px * camera.stereo.correlation_px;
  }
  im.frame = &frame;
  im.camera = &camera;
  // Expected world up in the camera frame: given (from the pose), or from the extrinsics
  // assuming a level body (body z up).
  im.up_camera = up_camera ? up_camera->normalized()
                           : Eigen::Vector3d(camera.body_T_camera.linear().transpose().col(2));
  im.segmenter.segment(frame, camera, im.up_camera, &im.seg);
  summary.timings.cloud_ms = im.seg.cloud_ms;
  summary.timings.ground_ms = im.seg.ground_ms;
  summary.timings.segment_ms = im.seg.segment_ms;
  summary.ground_found = im.seg.ground_found;
  summary.ground_plane_camera = im.seg.ground_plane;
  summary.segments = static_cast<int>(im.seg.clusters.size());
  // Without a pose the ground plane found in the cloud is the better "up" (camera roll and
  // pitch are unknown) for the rectangle frame axes.
  if (!up_camera && im.seg.ground_found) im.up_camera = im.seg.ground_plane.head<3>();

  const auto t_fit = Clock::now();
  im.consumed.assign(im.seg.points.size(), 0);
  im.in_candidates.assign(im.seg.points.size(), 0);
  // Bounding sphere of each component, for the completion's distance bound.
  im.cluster_extent.resize(im.seg.clusters.size());
  for (std::size_t k = 0; k < im.seg.clusters.size(); ++k) {
    const Cluster& c = im.seg.clusters[k];
    double r2 = 0.0;
    for (int idx : c.cells)
      r2 = std::max(r2, double((im.seg.points[idx] - c.centroid).squaredNorm()));
    im.cluster_extent[k] = std::sqrt(r2);
  }
  // A rectangle on the remaining cells, else (when they are a piece of one) on their union
  // with the pieces beside them; the cells it explains are consumed.
  auto findRectangle = [&im, this](GateDetection* rect) {
    bool piece = false;
    if (im.tryRectangle(im.remaining, rect, &piece)) {
      for (int idx : im.remaining) im.consumed[idx] = 1;
    } else if (piece && options_.rect_join_gap > 0.0 &&
               im.tryRectangleCompleted(im.remaining, rect)) {
      for (int idx : im.candidates) im.consumed[idx] = 1;
    } else {
      return false;
    }
    im.remaining.clear();
    return true;
  };
  // Groups of small pieces first: a piece alone can pass the ring tests with a wrong circle
  // (in one run, a 45-cell arc of a 1 m ring at 5 m gave R = 1.12 m, 25 cm off) and so hide
  // its group.
  if (options_.detect_rings && options_.ring_join_gap > 0.0) {
    std::function<bool(GateDetection*)> rectangle;
    if (options_.detect_rectangles) rectangle = findRectangle;
    im.joinRingPieces(rectangle, &out.gates);
  }
  for (const Cluster& cluster : im.seg.clusters) {
    im.remaining.clear();
    for (int idx : cluster.cells)
      if (!im.consumed[idx]) im.remaining.push_back(idx);
    bool any_gate = false;
    for (int k = 0; options_.detect_rings && k < options_.max_rings_per_cluster; ++k) {
      if (static_cast<int>(im.remaining.size()) < options_.segmentation.min_cluster_cells) break;
      GateDetection gate;
      if (!im.tryRing(im.remaining, &gate)) break;
      // Under stereo noise a square frame, or a piece of one, can pass the ring tests; its
      // corners (filled bar ends) fail a ring in the frame test, so a cluster passing both is a
      // rectangle.
      GateDetection rect;
      if (k == 0 && options_.detect_rectangles && findRectangle(&rect)) {
        out.gates.push_back(rect);
        any_gate = true;
        break;
      }
      out.gates.push_back(gate);
      im.remaining.swap(im.kept);
      any_gate = true;
    }
    if (!any_gate && options_.detect_rectangles &&
        static_cast<int>(im.remaining.size()) >= options_.segmentation.min_cluster_cells) {
      GateDetection gate;
      if (findRectangle(&gate)) out.gates.push_back(gate);
    }
  }
  // Obstacles from what no gate explained, after all gates: a completion can take cells of a
  // component handled earlier.
  for (const Cluster& cluster : im.seg.clusters) {
    if (!options_.detect_obstacles) break;
    im.remaining.clear();
    for (int idx : cluster.cells)
      if (!im.consumed[idx]) im.remaining.push_back(idx);
    if (static_cast<int>(im.remaining.size()) >= options_.obstacles.min_points) {
      im.obstacle_points.clear();
      for (int idx : im.remaining) im.obstacle_points.push_back(im.seg.points[idx]);
      ObstacleDetection obstacle;
      if (im.obstacles.fit(im.obstacle_points, &obstacle)) {
        obstacle.truncated = touchesBorder(im.seg, im.remaining);
        out.obstacles.push_back(obstacle);
      }
    }
  }
  summary.timings.fit_ms = msSince(t_fit);
  summary.timings.total_ms = msSince(t_start);
  return out;
}

}  // namespace racer::perception
