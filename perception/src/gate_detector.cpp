#include "racer/perception/gate_detector.h"

#include <pcl/console/print.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_circle3d.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>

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

/// Orthonormal basis (b1, b2) of the plane normal to unit n (Duff et al. 2017, "Building an
/// orthonormal basis, revisited").
void tangentBasis(const Eigen::Vector3d& n, Eigen::Vector3d* b1, Eigen::Vector3d* b2) {
  const double sign = std::copysign(1.0, n.z());
  const double a = -1.0 / (sign + n.z());
  const double b = n.x() * n.y() * a;
  *b1 = Eigen::Vector3d(1.0 + sign * n.x() * n.x() * a, sign * b, -sign * n.x());
  *b2 = Eigen::Vector3d(b, sign + n.y() * n.y() * a, -n.y());
}

struct Circle3 {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double radius = 1.0;
};

/// A full-resolution point of a cluster: bias-corrected position, unit ray, depth noise sigma.
struct RingPoint {
  Eigen::Vector3d p;
  Eigen::Vector3d ray;
  double sigma;
};

inline double sq(double x) { return x * x; }

constexpr double kMinTubeRadius = 0.003;  ///< m, floor of the estimated tube radius
// Error model of the estimated tube radius (IQR of the cross-section offsets): ~25 % on the
// stereo scenes of tests/perception/stereo_accuracy_test.cpp (median 7-9 mm on 2-6 cm tubes).
constexpr double kTubeRadiusRelError = 0.25;
constexpr double kMinTubeSigma = 0.003;  ///< m

double quantile(std::vector<double>* v, double f) {
  if (v->empty()) return 0.0;
  const std::size_t k =
      std::min(v->size() - 1, static_cast<std::size_t>(f * double(v->size() - 1) + 0.5));
  std::nth_element(v->begin(), v->begin() + k, v->end());
  return (*v)[k];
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
  if (!(rect_plane_band > 0.0)) return fail(why, "rect_plane_band: must be > 0");
  return true;
}

struct GateDetector::Impl {
  explicit Impl(const GateDetectorOptions& o)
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
    circle_model.reset(new pcl::SampleConsensusModelCircle3D<pcl::PointXYZ>(cloud));
  }

  GateDetectorOptions options;  // per frame: noise_k from the camera's stereo model
  FrameSegmenter segmenter;
  ObstacleDetector obstacles;
  Segmentation seg;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
  pcl::SampleConsensusModelCircle3D<pcl::PointXYZ>::Ptr circle_model;

  // Per-frame context.
  const DepthFrame* frame = nullptr;
  const core::PinholeCamera* camera = nullptr;
  Eigen::Vector3d up_camera = -Eigen::Vector3d::UnitY();
  double tube_r = 0.025;  ///< m, tube radius of the current ring hypothesis (prior or estimate)
  // Spatially correlated depth noise (stereo matching windows): share rho of the variance is
  // shared over blobs of L x L pixels, so the mean of n dense points has variance
  // sigma^2 ((1 - rho) + rho L^2) / n instead of sigma^2 / n (n >> L^2).
  double noise_rho = 0.0, noise_blob_px = 1.0;
  int gathered = 0;  ///< full-resolution points before thinning

  // Reused buffers.
  std::vector<RingPoint> ring_points;
  std::vector<char> inlier_flags;
  std::vector<int> remaining, kept, candidates;
  std::vector<char> consumed, in_candidates;  // per grid cell
  pcl::Indices ransac_indices;
  std::vector<double> bin_sum;
  std::vector<int> bin_count;
  std::vector<double> scratch_a, scratch_b, scratch_e;
  std::vector<Eigen::Vector3f> obstacle_points;

  double sigma(double z) const { return options.segmentation.sigma(z); }

  /// Depth-jump threshold of the segmentation, used to gather full-resolution pixels.
  double jump(double z) const {
    const SegmentationOptions& s = options.segmentation;
    return s.jump_abs + s.jump_rel * z + s.jump_sigmas * M_SQRT2 * s.sigma(z);
  }

  void gatherFullResolution(const std::vector<int>& cells) {
    ring_points.clear();
    const core::PinholeCamera& cam = *camera;
    const int s = seg.stride;
    const double shift = options.tube_bias * tube_r;
    for (int idx : cells) {
      const int gi = idx % seg.grid_width, gj = idx / seg.grid_width;
      const double zc = seg.points[idx].z();
      const double band = jump(zc);
      for (int dv = 0; dv < s; ++dv) {
        for (int du = 0; du < s; ++du) {
          const int u = gi * s + du, v = gj * s + dv;
          const double z = frame->at(u, v);
          if (!(z >= cam.min_range && z <= cam.max_range && z > 0.0)) continue;
          if (std::abs(z - zc) > band) continue;
          const Eigen::Vector3d p_camera(z * (u - cam.cx) / cam.fx, z * (v - cam.cy) / cam.fy, z);
          const Eigen::Vector3d ray = p_camera.normalized();
          // Tube-bias correction: move the surface point back along its ray by (pi/4) r.
          ring_points.push_back({p_camera + shift * ray, ray, sigma(z)});
        }
      }
    }
    // Even thinning to a bounded count: the refit cost is linear in the points while the
    // estimate's noise only falls as 1 / sqrt(N).
    const int cap = options.refit_max_points;
    const int n = static_cast<int>(ring_points.size());
    gathered = n;
    if (n > cap) {
      for (int i = 0; i < cap; ++i) ring_points[i] = ring_points[static_cast<long>(i) * n / cap];
      ring_points.resize(cap);
    }
  }

  /// Variance inflation of a mean over the (thinned) refit points for correlated noise: after
  /// thinning by t a blob of L^2 pixels holds L^2 / t of them.
  double noiseInflation() const {
    const double t = std::max(1.0, double(gathered) / std::max<std::size_t>(1, ring_points.size()));
    return std::max(1.0, (1.0 - noise_rho) + noise_rho * noise_blob_px / t);
  }

  /// Per-point inlier bands (axial, radial) for a circle: tube radius + 1 cm + g sigma(z) times
  /// the component of the ray along the axis / the radial direction (depth noise is along the
  /// ray, so a ring seen face-on is precise radially and noisy axially).
  bool isInlier(const RingPoint& rp, const Circle3& c, double* h, double* radial,
                Eigen::Vector3d* w_hat) const {
    const Eigen::Vector3d q = rp.p - c.center;
    *h = q.dot(c.normal);
    const Eigen::Vector3d w = q - *h * c.normal;
    const double rho = w.norm();
    if (!(rho > 1e-9)) return false;
    *w_hat = w / rho;
    *radial = rho - c.radius;
    const double g = options.inlier_sigmas;
    const double base = tube_r + 0.01;
    const double band_h = base + g * rp.sigma * std::abs(rp.ray.dot(c.normal));
    const double band_r = base + g * rp.sigma * std::abs(rp.ray.dot(*w_hat));
    return std::abs(*h) <= band_h && std::abs(*radial) <= band_r;
  }

  /// Weighted Gauss-Newton (Levenberg-Marquardt damped) fit of a 3-D circle to the inliers:
  /// residuals h = (p - c).n and rho - R with rho = |(p - c) - h n| (the two components of the
  /// point-to-circle distance; cf. Eberly, "Fitting 3D data with a cylinder/circle"), each
  /// scaled by its expected noise. Parameters: centre (3), normal (2 tangent angles), radius.
  /// Returns the number of inliers; fills the 3x3 centre covariance.
  int refine(Circle3* c, Eigen::Matrix3d* center_cov) {
    const int n = static_cast<int>(ring_points.size());
    inlier_flags.assign(n, 0);
    int inliers = 0;
    const double st = 0.5 * tube_r + 0.003;  // spread of points on the tube
    Eigen::Matrix<double, 6, 6> JtJ;
    for (int round = 0; round < options.refit_rounds; ++round) {
      inliers = 0;
      double h, radial;
      Eigen::Vector3d w_hat;
      for (int i = 0; i < n; ++i) {
        inlier_flags[i] = isInlier(ring_points[i], *c, &h, &radial, &w_hat);
        inliers += inlier_flags[i];
      }
      if (inliers < 6) return inliers;
      double lambda = 1e-6;
      for (int it = 0; it < 5; ++it) {
        Eigen::Vector3d b1, b2;
        tangentBasis(c->normal, &b1, &b2);
        JtJ.setZero();
        Eigen::Matrix<double, 6, 1> Jtr = Eigen::Matrix<double, 6, 1>::Zero();
        double cost = 0.0;
        for (int i = 0; i < n; ++i) {
          if (!inlier_flags[i]) continue;
          const RingPoint& rp = ring_points[i];
          const Eigen::Vector3d q = rp.p - c->center;
          const double hh = q.dot(c->normal);
          const Eigen::Vector3d w = q - hh * c->normal;
          const double rho = w.norm();
          if (!(rho > 1e-9)) continue;
          const Eigen::Vector3d wh = w / rho;
          const double sh = std::sqrt(st * st + sq(rp.sigma * rp.ray.dot(c->normal)));
          const double sr = std::sqrt(st * st + sq(rp.sigma * rp.ray.dot(wh)));
          // d h / d(c, a1, a2, R) = (-n, q.b1, q.b2, 0); d rho / d(...) = (-w^, -h w^.b1,
          // -h w^.b2, -1) (normal perturbed as n + a1 b1 + a2 b2).
          Eigen::Matrix<double, 6, 1> J1, J2;
          J1 << -c->normal, q.dot(b1), q.dot(b2), 0.0;
          J2 << -wh, -hh * wh.dot(b1), -hh * wh.dot(b2), -1.0;
          J1 /= sh;
          J2 /= sr;
          const double r1 = hh / sh, r2 = (rho - c->radius) / sr;
          JtJ.noalias() += J1 * J1.transpose() + J2 * J2.transpose();
          Jtr.noalias() += J1 * r1 + J2 * r2;
          cost += r1 * r1 + r2 * r2;
        }
        Eigen::Matrix<double, 6, 6> A = JtJ;
        A.diagonal() *= (1.0 + lambda);
        const Eigen::Matrix<double, 6, 1> delta = -A.ldlt().solve(Jtr);
        if (!delta.allFinite()) break;
        c->center += delta.head<3>();
        c->normal = (c->normal + delta[3] * b1 + delta[4] * b2).normalized();
        c->radius += delta[5];
        (void)cost;
        if (delta.norm() < 1e-6 * c->radius) break;
      }
    }
    // Covariance of the weighted least-squares estimate, (J^T W J)^-1 scaled by the reduced
    // chi-square (residuals are normalised by their assumed sigmas).
    double chi2 = 0.0;
    int used = 0;
    for (int i = 0; i < n; ++i) {
      if (!inlier_flags[i]) continue;
      const RingPoint& rp = ring_points[i];
      const Eigen::Vector3d q = rp.p - c->center;
      const double hh = q.dot(c->normal);
      const double rho = (q - hh * c->normal).norm();
      const double sh = std::sqrt(st * st + sq(rp.sigma * rp.ray.dot(c->normal)));
      const Eigen::Vector3d wh = (q - hh * c->normal) / std::max(rho, 1e-9);
      const double sr = std::sqrt(st * st + sq(rp.sigma * rp.ray.dot(wh)));
      chi2 += (hh / sh) * (hh / sh) + ((rho - c->radius) / sr) * ((rho - c->radius) / sr);
      ++used;
    }
    const double dof = std::max(1, 2 * used - 6);
    Eigen::Matrix<double, 6, 6> cov = JtJ.ldlt().solve(Eigen::Matrix<double, 6, 6>::Identity());
    *center_cov = cov.topLeftCorner<3, 3>() * std::max(1.0, chi2 / dof) * noiseInflation();
    return inliers;
  }

  /// Tube radius from the width of the tube's cross-section in the image. Each inlier's ray
  /// meets the ring plane at a radial offset x_plane from the centre line; the ray's distance
  /// to the centre line is x = x_plane cos(beta), with beta the angle between the ray and the
  /// normal within the tube's cross-section plane. Pixels sample x uniformly over [-r, r]
  /// (variance r^2 / 3), blurred by the pixel footprint z / f (variance (z / f)^2 / 12); depth
  /// noise does not enter (only the pixel direction is used). The spread is taken from the
  /// interquartile range (IQR = r for the uniform law) to ignore flying pixels and outliers,
  /// after removing the pixel blur in quadrature. Returns < 0 with too few inliers.
  double estimateTubeRadius(const Circle3& c) {
    scratch_a.clear();
    double pixel2 = 0.0;
    const double plane_d = c.normal.dot(c.center);
    for (std::size_t i = 0; i < ring_points.size(); ++i) {
      if (!inlier_flags[i]) continue;
      const Eigen::Vector3d& ray = ring_points[i].ray;
      const double rn = ray.dot(c.normal);
      if (std::abs(rn) < 0.15) continue;  // ray almost in the ring plane
      const Eigen::Vector3d q = (plane_d / rn) * ray - c.center;
      const double rho = q.norm();
      if (!(rho > 1e-9)) continue;
      const Eigen::Vector3d w = q / rho;
      const double rw = ray.dot(w);
      const double cos_beta = std::abs(rn) / std::sqrt(rn * rn + rw * rw);
      scratch_a.push_back((rho - c.radius) * cos_beta);
      const double z = ring_points[i].p.z();
      pixel2 += sq(z / camera->fx);
    }
    const int n = static_cast<int>(scratch_a.size());
    if (n < options.min_ring_inliers) return -1.0;
    pixel2 /= n;
    std::vector<double> x = scratch_a;
    const double q25 = quantile(&x, 0.25), q75 = quantile(&x, 0.75);
    // Uniform(-r, r) convolved with a box of width p: variance r^2 / 3 + p^2 / 12; the IQR of
    // the uniform part is r, so r^2 = IQR^2 - (IQR^2 of the box ~ p^2 / 4) to first order.
    return std::sqrt(std::max(0.0, sq(q75 - q25) - 0.25 * pixel2));
  }

  /// Angular coverage of the inliers over the observable part of the circle. A bin is not
  /// observable when its circle point projects outside the image or the range, or when the
  /// frame shows something clearly in front of it (occlusion).
  void coverage(const Circle3& c, double* covered, double* visible) const {
    const int bins = options.angular_bins;
    std::vector<char> occupied(bins, 0), observable(bins, 0);
    Eigen::Vector3d e1, e2;
    tangentBasis(c.normal, &e1, &e2);
    for (std::size_t i = 0; i < ring_points.size(); ++i) {
      if (!inlier_flags[i]) continue;
      const Eigen::Vector3d q = ring_points[i].p - c.center;
      double phi = std::atan2(q.dot(e2), q.dot(e1));
      if (phi < 0) phi += 2.0 * M_PI;
      occupied[std::min(bins - 1, int(phi / (2.0 * M_PI) * bins))] = 1;
    }
    const core::PinholeCamera& cam = *camera;
    int n_obs = 0, n_cov = 0;
    for (int b = 0; b < bins; ++b) {
      const double phi = (b + 0.5) * 2.0 * M_PI / bins;
      // Front surface of the tube at this angle (what the camera would see).
      Eigen::Vector3d p = c.center + c.radius * (std::cos(phi) * e1 + std::sin(phi) * e2);
      p -= tube_r * p.normalized();
      if (p.z() < cam.min_range || p.z() > cam.max_range) continue;
      const double u = cam.fx * p.x() / p.z() + cam.cx, v = cam.fy * p.y() / p.z() + cam.cy;
      if (u < 0.5 || v < 0.5 || u > cam.width - 1.5 || v > cam.height - 1.5) continue;
      const float z = frame->at(int(std::lround(u)), int(std::lround(v)));
      const double margin = tube_r + 0.05 + options.inlier_sigmas * sigma(p.z());
      if (z > 0.0f && z < p.z() - margin) continue;  // occluded by something in front
      observable[b] = 1;
      ++n_obs;
      n_cov += occupied[b];
    }
    *visible = double(n_obs) / bins;
    *covered = n_obs > 0 ? double(n_cov) / n_obs : 0.0;
  }

  /// Roundness: RMS over angular bins of the mean radial residual of the inliers. A ring's
  /// profile is flat; a square frame's inliers follow R (1 / cos(phi) - 1) and swing by several
  /// centimetres between the middle of a side and the band's ends.
  double roundnessRms(const Circle3& c) {
    const int bins = options.angular_bins;
    bin_sum.assign(bins, 0.0);
    bin_count.assign(bins, 0);
    Eigen::Vector3d e1, e2;
    tangentBasis(c.normal, &e1, &e2);
    for (std::size_t i = 0; i < ring_points.size(); ++i) {
      if (!inlier_flags[i]) continue;
      const Eigen::Vector3d q = ring_points[i].p - c.center;
      const double x = q.dot(e1), y = q.dot(e2);
      double phi = std::atan2(y, x);
      if (phi < 0) phi += 2.0 * M_PI;
      const int b = std::min(bins - 1, int(phi / (2.0 * M_PI) * bins));
      bin_sum[b] += std::sqrt(x * x + y * y) - c.radius;
      ++bin_count[b];
    }
    double ss = 0.0;
    int used = 0;
    for (int b = 0; b < bins; ++b) {
      if (bin_count[b] < 3) continue;
      ss += sq(bin_sum[b] / bin_count[b]);
      ++used;
    }
    return used > 0 ? std::sqrt(ss / used) : 0.0;
  }

  /// Expected roundness RMS from noise alone: 2 x (median radial noise / sqrt(points per bin)).
  double roundnessNoise(const Circle3& c) const {
    double sum = 0.0;
    int n = 0;
    for (std::size_t i = 0; i < ring_points.size(); ++i) {
      if (!inlier_flags[i]) continue;
      const Eigen::Vector3d q = ring_points[i].p - c.center;
      const Eigen::Vector3d w = q - q.dot(c.normal) * c.normal;
      const double sr = ring_points[i].sigma * std::abs(ring_points[i].ray.dot(w.normalized()));
      sum += sr * sr + sq(0.5 * tube_r);
      ++n;
    }
    if (n == 0) return 0.0;
    const double per_bin = std::max(1.0, double(n) / options.angular_bins);
    return 2.0 * std::sqrt(sum / n / per_bin * noiseInflation());
  }

  /// Hole test: share of sample rays through the inside of the fitted circle (radius < 0.7 R)
  /// that hit a surface in front of, or at, the circle's plane. Through a ring the camera sees
  /// the background (or nothing); a sphere, disc or plate blocks these rays. Samples outside
  /// the image are skipped; returns 1 when none is observable.
  double holeBlockedShare(const Circle3& c) const {
    Eigen::Vector3d e1, e2;
    tangentBasis(c.normal, &e1, &e2);
    const core::PinholeCamera& cam = *camera;
    int observable = 0, blocked = 0;
    for (int ir = 0; ir < 4; ++ir) {
      const double rho = (0.1 + 0.2 * ir) * c.radius;
      const int n_phi = 4 + 4 * ir;
      for (int k = 0; k < n_phi; ++k) {
        const double phi = (k + 0.5 * (ir % 2)) * 2.0 * M_PI / n_phi;
        const Eigen::Vector3d p = c.center + rho * (std::cos(phi) * e1 + std::sin(phi) * e2);
        if (p.z() <= cam.min_range) continue;
        const int u = int(std::lround(cam.fx * p.x() / p.z() + cam.cx));
        const int v = int(std::lround(cam.fy * p.y() / p.z() + cam.cy));
        if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) continue;
        ++observable;
        const float z = frame->at(u, v);
        const double margin = tube_r + 0.05 + options.inlier_sigmas * sigma(p.z());
        if (z > 0.0f && z < p.z() + margin) ++blocked;
      }
    }
    return observable > 0 ? double(blocked) / observable : 1.0;
  }

  /// Ring hypothesis on the given cells. On success fills `gate` and returns true.
  bool tryRing(const std::vector<int>& cells, GateDetection* gate) {
    const int n_cells = static_cast<int>(cells.size());
    tube_r = options.known_tube_radius > 0.0 ? options.known_tube_radius : options.tube_radius;
    // Cheap size test from the principal spread: a circle of radius R has variance R^2 / 2
    // along both in-plane axes.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int idx : cells) mean += seg.points[idx].cast<double>();
    mean /= n_cells;
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (int idx : cells) {
      const Eigen::Vector3d d = seg.points[idx].cast<double>() - mean;
      scatter += d * d.transpose();
    }
    scatter /= n_cells;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
    const double r_major = std::sqrt(2.0 * std::max(0.0, eig.eigenvalues()[2]));
    const double r_minor = std::sqrt(2.0 * std::max(0.0, eig.eigenvalues()[1]));
    if (r_major < 0.5 * options.min_radius || r_major > 1.5 * options.max_radius) return false;
    if (r_minor < 0.1 * options.min_radius) return false;  // a line (pole), not a circle
    // A ring leaves the middle of its principal plane empty; a sphere, disc or box does not.
    {
      const Eigen::Vector3d a1 = eig.eigenvectors().col(2), a2 = eig.eigenvectors().col(1);
      const double r_in = 0.4 * std::min(r_major, r_minor);
      int inside = 0;
      for (int idx : cells) {
        const Eigen::Vector3d d = seg.points[idx].cast<double>() - mean;
        if (std::hypot(d.dot(a1), d.dot(a2)) < r_in) ++inside;
      }
      if (inside > options.max_center_share * n_cells) return false;
    }

    // PCL RANSAC on an even subsample of the cells.
    const int step =
        std::max(1, (n_cells + options.ransac_max_points - 1) / options.ransac_max_points);
    cloud->points.clear();
    for (int i = 0; i < n_cells; i += step) {
      const Eigen::Vector3f& p = seg.points[cells[i]];
      cloud->points.emplace_back(p.x(), p.y(), p.z());
    }
    cloud->width = static_cast<std::uint32_t>(cloud->points.size());
    cloud->height = 1;
    cloud->is_dense = true;
    if (cloud->points.size() < 10) return false;
    // PCL keeps the index list of the first cloud it saw; reset it for this cluster.
    ransac_indices.resize(cloud->points.size());
    for (std::size_t i = 0; i < ransac_indices.size(); ++i) ransac_indices[i] = static_cast<int>(i);
    circle_model->setInputCloud(cloud);
    circle_model->setIndices(ransac_indices);
    circle_model->setRadiusLimits(options.min_radius, options.max_radius);
    const double thr = tube_r + 0.01 + options.inlier_sigmas * sigma(mean.z());
    pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(circle_model, thr);
    ransac.setMaxIterations(options.ransac_iterations);
    ransac.setProbability(0.99);
    if (!ransac.computeModel()) return false;
    Eigen::VectorXf coeff;
    ransac.getModelCoefficients(coeff);
    if (coeff.size() != 7 || !coeff.allFinite()) return false;
    Circle3 circle;
    circle.center = coeff.head<3>().cast<double>();
    circle.radius = coeff[3];
    circle.normal = coeff.tail<3>().cast<double>().normalized();

    // Completion: an occluder in front of the ring (a pole) cuts it into several components.
    // Cells of other, unconsumed components that lie on the RANSAC circle join the refit.
    candidates.assign(cells.begin(), cells.end());
    for (int idx : cells) in_candidates[idx] = 1;
    for (const Cluster& other : seg.clusters) {
      for (int idx : other.cells) {
        if (in_candidates[idx] || consumed[idx]) continue;
        if (distanceToCircle(idx, circle) <= thr) {
          candidates.push_back(idx);
          in_candidates[idx] = 1;
        }
      }
    }
    for (int idx : candidates) in_candidates[idx] = 0;

    // Own refit on the full-resolution, bias-corrected points (PCL 1.13's optimiser is a no-op).
    gatherFullResolution(candidates);
    Eigen::Matrix3d cov;
    int inliers = refine(&circle, &cov);
    // Tube size from the data: re-fit with the measured tube radius (bias shift and bands).
    if (options.known_tube_radius <= 0.0 && options.estimate_tube_radius &&
        inliers >= options.min_ring_inliers && circle.center.allFinite()) {
      const double r_est = estimateTubeRadius(circle);
      if (r_est > 0.0) {
        tube_r = std::clamp(r_est, kMinTubeRadius, options.max_tube_radius);
        gatherFullResolution(candidates);
        inliers = refine(&circle, &cov);
      }
    }
    if (inliers < options.min_ring_inliers || !circle.center.allFinite() ||
        !circle.normal.allFinite())
      return false;
    double covered, visible;
    coverage(circle, &covered, &visible);
    if (circle.radius < options.min_radius || circle.radius > options.max_radius) return false;
    if (roundnessRms(circle) > options.max_roundness_rms + roundnessNoise(circle)) return false;
    if (visible < options.min_visible || covered < options.min_coverage) return false;
    if (holeBlockedShare(circle) > options.max_blocked) return false;

    if (circle.normal.dot(circle.center) < 0.0) circle.normal = -circle.normal;
    gate->shape = core::GateShape::kRing;
    gate->center = circle.center;
    gate->normal = circle.normal;
    gate->radius = circle.radius;
    gate->size.setZero();
    gate->inliers = inliers;
    gate->visible_fraction = visible;
    gate->confidence = std::clamp(covered * std::sqrt(visible), 0.0, 1.0);
    // The depth-bias correction moves every point by (pi/4) r along its ray, so an error in
    // the tube radius shifts the centre along the line of sight: add that variance with the
    // tube radius uncertainty (known: none; estimated: kTubeRadiusRelError r, at least 3 mm).
    {
      const double sigma_r = options.known_tube_radius > 0.0
                                 ? 0.0
                                 : std::max(kMinTubeSigma, kTubeRadiusRelError * tube_r);
      const Eigen::Vector3d los = circle.center.normalized();
      cov += sq(options.tube_bias * sigma_r) * los * los.transpose();
    }
    gate->center_covariance = cov;
    gate->tube_radius = tube_r;
    gate->arc_fraction = covered * visible;

    // Cells explained by the ring (within twice the inlier band) are consumed, in this and in
    // the completed components.
    kept.clear();
    for (int idx : candidates) {
      const double band =
          2.0 * (tube_r + 0.01 + options.inlier_sigmas * sigma(seg.points[idx].z()));
      if (distanceToCircle(idx, circle) <= band) consumed[idx] = 1;
    }
    for (int idx : cells)
      if (!consumed[idx]) kept.push_back(idx);
    return true;
  }

  /// Distance of a grid cell's (bias-corrected) point to a circle.
  double distanceToCircle(int idx, const Circle3& c) const {
    const Eigen::Vector3d p = seg.points[idx].cast<double>();
    const Eigen::Vector3d q = p + options.tube_bias * tube_r * p.normalized() - c.center;
    const double h = q.dot(c.normal);
    const double radial = (q - h * c.normal).norm() - c.radius;
    return std::sqrt(h * h + radial * radial);
  }

  /// Rectangle hypothesis: plane RANSAC, then a frame test in plane coordinates (horizontal u,
  /// vertical v from the expected up direction; gates only yaw).
  bool tryRectangle(const std::vector<int>& cells, GateDetection* gate) {
    const int n = static_cast<int>(cells.size());
    if (n < 30) return false;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int idx : cells) mean += seg.points[idx].cast<double>();
    mean /= n;
    const double band = options.rect_plane_band + options.inlier_sigmas * sigma(mean.z());
    // Deterministic RANSAC (xorshift) for the front plane of the frame.
    std::uint32_t state = 0x2545F491u;
    auto next = [&state]() {
      state ^= state << 13;
      state ^= state >> 17;
      state ^= state << 5;
      return state;
    };
    int best = 0;
    Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
    double best_d = 0.0;
    for (int it = 0; it < 60; ++it) {
      const Eigen::Vector3d a = seg.points[cells[next() % n]].cast<double>();
      const Eigen::Vector3d b = seg.points[cells[next() % n]].cast<double>();
      const Eigen::Vector3d c = seg.points[cells[next() % n]].cast<double>();
      Eigen::Vector3d nn = (b - a).cross(c - a);
      if (!(nn.norm() > 1e-9)) continue;
      nn.normalize();
      const double d = -nn.dot(a);
      int count = 0;
      for (int idx : cells)
        if (std::abs(nn.dot(seg.points[idx].cast<double>()) + d) < band) ++count;
      if (count > best) {
        best = count;
        best_n = nn;
        best_d = d;
      }
    }
    if (best < 0.6 * n) return false;
    // Total least-squares plane of the inliers.
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    int cnt = 0;
    for (int idx : cells) {
      const Eigen::Vector3d p = seg.points[idx].cast<double>();
      if (std::abs(best_n.dot(p) + best_d) < band) {
        m += p;
        S += p * p.transpose();
        ++cnt;
      }
    }
    m /= cnt;
    S = S / cnt - m * m.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
    Eigen::Vector3d normal = eig.eigenvectors().col(0);
    if (normal.dot(m) < 0.0) normal = -normal;  // away from the camera
    Eigen::Vector3d ev = up_camera - up_camera.dot(normal) * normal;
    if (ev.norm() < 0.5) return false;  // a near-horizontal plane is not a gate
    ev.normalize();
    const Eigen::Vector3d eu = ev.cross(normal);
    scratch_a.clear();
    scratch_b.clear();
    for (int idx : cells) {
      const Eigen::Vector3d p = seg.points[idx].cast<double>();
      if (std::abs(normal.dot(p - m)) >= band) continue;
      scratch_a.push_back((p - m).dot(eu));
      scratch_b.push_back((p - m).dot(ev));
    }
    std::vector<double> a = scratch_a, b = scratch_b;
    const double a0 = quantile(&a, 0.01), a1 = quantile(&a, 0.99);
    const double b0 = quantile(&b, 0.01), b1 = quantile(&b, 0.99);
    const double W = a1 - a0, H = b1 - b0;
    if (W < options.min_rect_side || H < options.min_rect_side || W > options.max_rect_side ||
        H > options.max_rect_side)
      return false;
    scratch_e.clear();
    for (std::size_t i = 0; i < scratch_a.size(); ++i) {
      const double x = scratch_a[i], y = scratch_b[i];
      scratch_e.push_back(std::max(0.0, std::min({x - a0, a1 - x, y - b0, b1 - y})));
    }
    std::vector<double> e = scratch_e;
    const double t = quantile(&e, 0.95);
    if (!(t > 0.0) || t > options.max_bar_ratio * std::min(W, H)) return false;
    // Side occupancy (8 segments per side) and corner occupancy (rings leave corners empty).
    std::array<std::array<char, 8>, 4> side{};
    std::array<int, 4> corner{};
    const double tb = 1.2 * t;
    for (std::size_t i = 0; i < scratch_a.size(); ++i) {
      const double x = scratch_a[i], y = scratch_b[i];
      const int sx = std::clamp(int((x - a0) / W * 8), 0, 7);
      const int sy = std::clamp(int((y - b0) / H * 8), 0, 7);
      if (x - a0 <= tb) side[0][sy] = 1;
      if (a1 - x <= tb) side[1][sy] = 1;
      if (y - b0 <= tb) side[2][sx] = 1;
      if (b1 - y <= tb) side[3][sx] = 1;
      // Corner squares of 0.6 t: filled by a frame's bar ends, empty for a ring (whose nearest
      // point to a corner of its bounding square is 0.29 R from both sides, 0.29 R > t).
      const double tc = 0.6 * t;
      const bool left = x - a0 <= tc, right = a1 - x <= tc, low = y - b0 <= tc, high = b1 - y <= tc;
      if (left && low) ++corner[0];
      if (right && low) ++corner[1];
      if (left && high) ++corner[2];
      if (right && high) ++corner[3];
    }
    double min_occ = 1.0;
    for (const auto& s : side) {
      int k = 0;
      for (char v : s) k += v;
      min_occ = std::min(min_occ, k / 8.0);
    }
    if (min_occ < options.min_side_occupancy) return false;
    for (int k : corner)
      if (k < 1) return false;
    // The front faces lie t / 2 in front of the gate's mid-plane (square bars, depth = width).
    gate->shape = core::GateShape::kRectangle;
    gate->center = m + 0.5 * (a0 + a1) * eu + 0.5 * (b0 + b1) * ev + 0.5 * t * normal;
    gate->normal = normal;
    gate->size = Eigen::Vector2d(W - 2.0 * t, H - 2.0 * t);
    gate->radius = 0.5 * gate->size.minCoeff();
    gate->tube_radius = 0.5 * t;
    gate->inliers = static_cast<int>(scratch_a.size());
    gate->visible_fraction = 1.0;
    gate->confidence = std::clamp(min_occ * double(cnt) / n, 0.0, 1.0);
    // Approximate: depth noise and half the bar depth, averaged over the inliers.
    const double s2 = (sigma(m.z()) * sigma(m.z()) + 0.25 * t * t) / std::max(1, cnt);
    gate->center_covariance = s2 * Eigen::Matrix3d::Identity();
    return true;
  }
};

GateDetector::GateDetector(GateDetectorOptions options)
    : options_(options), impl_(std::make_unique<Impl>(options)) {}
GateDetector::~GateDetector() = default;
GateDetector::GateDetector(GateDetector&&) noexcept = default;
GateDetector& GateDetector::operator=(GateDetector&&) noexcept = default;

FrameDetections GateDetector::detect(const DepthFrame& frame, const core::PinholeCamera& camera,
                                     const Eigen::Isometry3d* world_T_camera) {
  const auto t_start = Clock::now();
  FrameDetections out;
  DetectionSummary& summary = out.summary;
  std::string why;
  if (!options_.isValid(&why)) {
    summary.status = FrameStatus::kInvalidOptions;
    summary.message = "options " + why;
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
  // Expected world up in the camera frame: from the pose, or from the extrinsics assuming a
  // level body (body z up).
  im.up_camera = world_T_camera ? Eigen::Vector3d(world_T_camera->linear().transpose().col(2))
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
  if (!world_T_camera && im.seg.ground_found) im.up_camera = im.seg.ground_plane.head<3>();

  const auto t_fit = Clock::now();
  im.consumed.assign(im.seg.points.size(), 0);
  im.in_candidates.assign(im.seg.points.size(), 0);
  for (const Cluster& cluster : im.seg.clusters) {
    im.remaining.clear();
    for (int idx : cluster.cells)
      if (!im.consumed[idx]) im.remaining.push_back(idx);
    bool any_gate = false;
    for (int k = 0; options_.detect_rings && k < options_.max_rings_per_cluster; ++k) {
      if (static_cast<int>(im.remaining.size()) < options_.segmentation.min_cluster_cells) break;
      GateDetection gate;
      if (!im.tryRing(im.remaining, &gate)) break;
      // Under stereo noise a square frame can pass the ring tests; its corners (filled bar
      // ends) fail a ring in the frame test, so a cluster passing both is a rectangle.
      GateDetection rect;
      if (k == 0 && options_.detect_rectangles && im.tryRectangle(im.remaining, &rect)) {
        out.gates.push_back(rect);
        for (int idx : im.remaining) im.consumed[idx] = 1;
        im.remaining.clear();
        any_gate = true;
        break;
      }
      out.gates.push_back(gate);
      im.remaining.swap(im.kept);
      any_gate = true;
    }
    if (!any_gate && options_.detect_rectangles) {
      GateDetection gate;
      if (im.tryRectangle(im.remaining, &gate)) {
        out.gates.push_back(gate);
        for (int idx : im.remaining) im.consumed[idx] = 1;
        im.remaining.clear();
      }
    }
    if (options_.detect_obstacles &&
        static_cast<int>(im.remaining.size()) >= options_.obstacles.min_points) {
      im.obstacle_points.clear();
      for (int idx : im.remaining) im.obstacle_points.push_back(im.seg.points[idx]);
      ObstacleDetection obstacle;
      if (im.obstacles.fit(im.obstacle_points, &obstacle)) out.obstacles.push_back(obstacle);
    }
  }
  summary.timings.fit_ms = msSince(t_fit);
  if (world_T_camera) {
    for (GateDetection& g : out.gates) g = transformGate(g, *world_T_camera);
    for (ObstacleDetection& o : out.obstacles) o = transformObstacle(o, *world_T_camera);
  }
  summary.timings.total_ms = msSince(t_start);
  return out;
}

}  // namespace racer::perception
