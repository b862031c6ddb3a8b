// Ring hypothesis of the gate detector: size and hole pre-tests, PCL SACMODEL_CIRCLE3D
// RANSAC, Gauss-Newton refit with tube-bias correction and the tube radius from the data,
// coverage / roundness / hole tests. The completion across occluders and from pieces is in
// ring_completion.cpp.
#include <pcl/sample_consensus/ransac.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <array>

#include "gate_detector_impl.h"

namespace racer::perception {

void GateDetector::Impl::gatherFullResolution(const std::vector<int>& cells) {
  raw_points.clear();
  const core::PinholeCamera& cam = *camera;
  const int s = seg.stride;
  // Visits the pixels of the cells that belong to their cell's surface, in a fixed order.
  auto forEachPixel = [&](auto&& f) {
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
          f(u, v, z);
        }
      }
    }
  };
  auto emit = [&](int u, int v, double z) {
    const Eigen::Vector3d p_camera(z * (u - cam.cx) / cam.fx, z * (v - cam.cy) / cam.fy, z);
    raw_points.push_back({p_camera, p_camera.normalized(), sigma(z)});
  };
  // Even thinning to a bounded count: the refit cost is linear in the points while the
  // estimate's noise only falls as 1 / sqrt(N). The pixels are counted first, so only the
  // kept ones (pixel i * n / cap, i < cap) are back-projected.
  const int cap = options.refit_max_points;
  int n = 0;
  forEachPixel([&n](int, int, double) { ++n; });
  gathered = n;
  if (n <= cap) {
    forEachPixel(emit);
  } else {
    long next = 0, k = 0;
    int i = 0;
    forEachPixel([&](int u, int v, double z) {
      if (k++ != next) return;
      emit(u, v, z);
      next = static_cast<long>(++i) * n / cap;
    });
  }
  applyTubeShift();
}

void GateDetector::Impl::applyTubeShift() {
  // Tube-bias correction: move each surface point back along its ray by (pi/4) r.
  const double shift = options.tube_bias * tube_r;
  ring_points.resize(raw_points.size());
  for (std::size_t i = 0; i < raw_points.size(); ++i) {
    const RingPoint& raw = raw_points[i];
    ring_points[i] = {raw.p + shift * raw.ray, raw.ray, raw.sigma};
  }
}

double GateDetector::Impl::noiseInflation() const {
  const double t = std::max(1.0, double(gathered) / std::max<std::size_t>(1, ring_points.size()));
  return std::max(1.0, (1.0 - noise_rho) + noise_rho * noise_blob_px / t);
}

bool GateDetector::Impl::isInlier(const RingPoint& rp, const Circle3& c, double* h, double* radial,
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

int GateDetector::Impl::refine(Circle3* c, Eigen::Matrix3d* center_cov,
                               const EarlySlack* first_round_slack) {
  const int n = static_cast<int>(ring_points.size());
  inlier_flags.assign(n, 0);
  int inliers = 0;
  const double st = 0.5 * tube_r + 0.003;  // spread of points on the tube
  const double st2 = st * st;
  // Variance of a point's residual along the unit direction d (the normal for the height,
  // w^ for the radial residual): tube spread plus its depth noise projected on d.
  auto variance = [st2](const RingPoint& rp, const Eigen::Vector3d& d) {
    return st2 + sq(rp.sigma * rp.ray.dot(d));
  };
  Eigen::Matrix<double, 6, 6> JtJ;
  for (int round = 0; round < options.refit_rounds; ++round) {
    double h, radial;
    Eigen::Vector3d w_hat;
    inlier_index.clear();
    for (int i = 0; i < n; ++i) {
      inlier_flags[i] = isInlier(ring_points[i], *c, &h, &radial, &w_hat);
      if (inlier_flags[i]) inlier_index.push_back(i);
    }
    inliers = static_cast<int>(inlier_index.size());
    if (inliers < 6) return inliers;
    double lambda = 1e-6;
    for (int it = 0; it < 5; ++it) {
      Eigen::Vector3d b1, b2;
      tangentBasis(c->normal, &b1, &b2);
      JtJ.setZero();
      Eigen::Matrix<double, 6, 1> Jtr = Eigen::Matrix<double, 6, 1>::Zero();
      for (int i : inlier_index) {
        const RingPoint& rp = ring_points[i];
        const Eigen::Vector3d q = rp.p - c->center;
        const double hh = q.dot(c->normal);
        const Eigen::Vector3d w = q - hh * c->normal;
        const double rho = w.norm();
        if (!(rho > 1e-9)) continue;
        const Eigen::Vector3d wh = w * (1.0 / rho);
        // Weights 1 / sigma^2 of the two residuals (no square roots: the normal equations
        // need only the squared sigmas).
        const double wt_h = 1.0 / variance(rp, c->normal);
        const double wt_r = 1.0 / variance(rp, wh);
        // d h / d(c, a1, a2, R) = (-n, q.b1, q.b2, 0); d rho / d(...) = (-w^, -h w^.b1,
        // -h w^.b2, -1) (normal perturbed as n + a1 b1 + a2 b2).
        Eigen::Matrix<double, 6, 1> J1, J2;
        J1 << -c->normal, q.dot(b1), q.dot(b2), 0.0;
        J2 << -wh, -hh * wh.dot(b1), -hh * wh.dot(b2), -1.0;
        const Eigen::Matrix<double, 6, 1> W1 = wt_h * J1, W2 = wt_r * J2;
        // Lower triangle only (JtJ is symmetric; mirrored below).
        for (int col = 0; col < 6; ++col)
          for (int row = col; row < 6; ++row)
            JtJ(row, col) += W1[row] * J1[col] + W2[row] * J2[col];
        Jtr.noalias() += W1 * hh + W2 * (rho - c->radius);
      }
      JtJ.triangularView<Eigen::StrictlyUpper>() = JtJ.transpose();
      Eigen::Matrix<double, 6, 6> A = JtJ;
      A.diagonal() *= (1.0 + lambda);
      const Eigen::Matrix<double, 6, 1> delta = -A.ldlt().solve(Jtr);
      if (!delta.allFinite()) break;
      c->center += delta.head<3>();
      c->normal = (c->normal + delta[3] * b1 + delta[4] * b2).normalized();
      c->radius += delta[5];
      if (delta.norm() < 1e-6 * c->radius) break;
    }
    // Diverged (see radiusCanPass): the caller drops the hypothesis, skip the next round.
    if (!radiusCanPass(c->radius)) return 0;
    if (round == 0 && first_round_slack && !earlyRingTests(*c, *first_round_slack)) return -1;
  }
  // Covariance of the weighted least-squares estimate, (J^T W J)^-1 scaled by the reduced
  // chi-square (residuals are normalised by their assumed sigmas).
  double chi2 = 0.0;
  int used = 0;
  for (int i : inlier_index) {
    const RingPoint& rp = ring_points[i];
    const Eigen::Vector3d q = rp.p - c->center;
    const double hh = q.dot(c->normal);
    const double rho = (q - hh * c->normal).norm();
    const Eigen::Vector3d wh = (q - hh * c->normal) / std::max(rho, 1e-9);
    chi2 += sq(hh) / variance(rp, c->normal) + sq(rho - c->radius) / variance(rp, wh);
    ++used;
  }
  const double dof = std::max(1, 2 * used - 6);
  Eigen::Matrix<double, 6, 6> cov = JtJ.ldlt().solve(Eigen::Matrix<double, 6, 6>::Identity());
  *center_cov = cov.topLeftCorner<3, 3>() * std::max(1.0, chi2 / dof) * noiseInflation();
  return inliers;
}

double GateDetector::Impl::estimateTubeRadius(const Circle3& c) {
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

bool GateDetector::Impl::binObservable(const Circle3& c, const Eigen::Vector3d& e1,
                                       const Eigen::Vector3d& e2, int b) const {
  const core::PinholeCamera& cam = *camera;
  const double phi = (b + 0.5) * 2.0 * M_PI / options.angular_bins;
  // Front surface of the tube at this angle (what the camera would see).
  Eigen::Vector3d p = c.center + c.radius * (std::cos(phi) * e1 + std::sin(phi) * e2);
  p -= tube_r * p.normalized();
  if (p.z() < cam.min_range || p.z() > cam.max_range) return false;
  const double u = cam.fx * p.x() / p.z() + cam.cx, v = cam.fy * p.y() / p.z() + cam.cy;
  if (u < 0.5 || v < 0.5 || u > cam.width - 1.5 || v > cam.height - 1.5) return false;
  const float z = frame->at(int(std::lround(u)), int(std::lround(v)));
  const double margin = tube_r + 0.05 + options.inlier_sigmas * sigma(p.z());
  return !(z > 0.0f && z < p.z() - margin);  // not occluded by something in front
}

double GateDetector::Impl::visibleShare(const Circle3& c) const {
  Eigen::Vector3d e1, e2;
  tangentBasis(c.normal, &e1, &e2);
  int n_obs = 0;
  for (int b = 0; b < options.angular_bins; ++b) n_obs += binObservable(c, e1, e2, b);
  return double(n_obs) / options.angular_bins;
}

void GateDetector::Impl::coverage(const Circle3& c, double* covered, double* visible) const {
  const int bins = options.angular_bins;
  std::array<char, kMaxAngularBins> occupied{};
  Eigen::Vector3d e1, e2;
  tangentBasis(c.normal, &e1, &e2);
  for (std::size_t i = 0; i < ring_points.size(); ++i) {
    if (!inlier_flags[i]) continue;
    const Eigen::Vector3d q = ring_points[i].p - c.center;
    double phi = std::atan2(q.dot(e2), q.dot(e1));
    if (phi < 0) phi += 2.0 * M_PI;
    occupied[std::min(bins - 1, int(phi / (2.0 * M_PI) * bins))] = 1;
  }
  int n_obs = 0, n_cov = 0;
  for (int b = 0; b < bins; ++b) {
    if (!binObservable(c, e1, e2, b)) continue;
    ++n_obs;
    n_cov += occupied[b];
  }
  *visible = double(n_obs) / bins;
  *covered = n_obs > 0 ? double(n_cov) / n_obs : 0.0;
}

double GateDetector::Impl::roundnessRms(const Circle3& c) {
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

double GateDetector::Impl::roundnessNoise(const Circle3& c) const {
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

double GateDetector::Impl::holeBlockedShare(const Circle3& c) const {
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
      // The ground (removed by the segmentation) never fills a ring: behind a ring standing on
      // it, the rays through its lower inside meet the ground within the margin. Such samples
      // count as open. (Wall-labelled ones do not: at range the wall band can swallow a
      // sphere in front of the wall.)
      const int cell = std::min(v / seg.stride, seg.grid_height - 1) * seg.grid_width +
                       std::min(u / seg.stride, seg.grid_width - 1);
      const float z = frame->at(u, v);
      const double margin = tube_r + 0.05 + options.inlier_sigmas * sigma(p.z());
      // Only ground behind the plane (within 1 sigma): a sphere resting on the ground, whose
      // lower part the ground band takes, bulges in front of it.
      if (seg.labels[cell] == kGroundLabel && z >= p.z() - sigma(p.z())) {
        ++observable;
        continue;
      }
      // Much nearer than the circle plane (by more than a sphere's bulge, R): an occluder in
      // front (a pole), not a filler; the sample is not observable.
      if (z > 0.0f && z < p.z() - c.radius - margin) continue;
      ++observable;
      if (z > 0.0f && z < p.z() + margin) ++blocked;
    }
  }
  return observable > 0 ? double(blocked) / observable : 1.0;
}

bool GateDetector::Impl::tryRing(const std::vector<int>& cells, GateDetection* gate) {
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

  // Visibility and hole tests need no points: with slack already on the RANSAC circle, before
  // the completion, the gathering and any refit.
  if (options.early_ring_tests &&
      (visibleShare(circle) < kEarlyRansacVisibleShare * options.min_visible ||
       holeBlockedShare(circle) > kEarlyRansacBlockedFactor * options.max_blocked))
    return false;

  completeCandidates(cells, circle, thr);

  // Own refit on the full-resolution, bias-corrected points (PCL 1.13's optimiser is a no-op).
  gatherFullResolution(candidates);
  Eigen::Matrix3d cov;
  int inliers = refine(&circle, &cov, options.early_ring_tests ? &kEarlyAfterFirstRound : nullptr);
  if (inliers < 0 || !radiusCanPass(circle.radius)) return false;
  if (options.early_ring_tests && !earlyRingTests(circle, kEarlyAfterFirstRefit)) return false;
  // Tube size from the data: re-fit with the measured tube radius (bias shift and bands). The
  // inlier band of a fit clips a tube thicker than the radius it assumed, so the estimate is
  // repeated until it stops growing by more than kTubeRadiusConverged.
  for (int round = 0; round < kTubeRadiusRounds && options.known_tube_radius <= 0.0 &&
                      options.estimate_tube_radius && inliers >= options.min_ring_inliers &&
                      circle.center.allFinite();
       ++round) {
    const double r_est = estimateTubeRadius(circle);
    if (!(r_est > 0.0)) break;
    // A cross-section wider than any tube: a blob (a far sphere's rim), not a ring.
    if (r_est > options.max_tube_radius) return false;
    const double previous = tube_r;
    tube_r = std::clamp(r_est, kMinTubeRadius, options.max_tube_radius);
    applyTubeShift();  // same candidates: only the bias shift changes
    inliers = refine(&circle, &cov);
    if (!radiusCanPass(circle.radius)) return false;
    if (round > 0 && tube_r < (1.0 + kTubeRadiusConverged) * previous) break;
  }
  // Second completion with the refined circle: the RANSAC circle of a partial arc can miss
  // the other pieces of a ring split by an occluder or the plane removal by more than thr.
  if (inliers >= options.min_ring_inliers && circle.center.allFinite() &&
      circle.normal.allFinite()) {
    const std::size_t before = candidates.size();
    completeCandidates(cells, circle, thr);
    if (candidates.size() > before) {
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
  if (belowGround(circle)) return false;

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
    // Depth error that does not average out over the ring (correlated stereo noise over the
    // few independent matching blobs on a thin tube, edge effects): a share of sigma(z).
    cov += sq(kRingDepthModelShare * sigma(circle.center.z())) * los * los.transpose();
  }
  gate->center_covariance = cov;
  gate->tube_radius = tube_r;
  gate->arc_fraction = covered * visible;

  // Cells explained by the ring (within twice the inlier band) are consumed, in this and in
  // the completed components.
  kept.clear();
  for (int idx : candidates) {
    const double band = 2.0 * (tube_r + 0.01 + options.inlier_sigmas * sigma(seg.points[idx].z()));
    if (distanceToCircle(idx, circle) <= band) consumed[idx] = 1;
  }
  for (int idx : cells)
    if (!consumed[idx]) kept.push_back(idx);
  return true;
}

bool GateDetector::Impl::earlyRingTests(const Circle3& c, const EarlySlack& slack) {
  double covered, visible;
  coverage(c, &covered, &visible);
  if (covered < slack.coverage_share * options.min_coverage) return false;
  if (visible < slack.visible_share * options.min_visible) return false;
  if (holeBlockedShare(c) > slack.blocked_factor * options.max_blocked) return false;
  return roundnessRms(c) <= options.max_roundness_rms + roundnessNoise(c) + slack.roundness_slack;
}

bool GateDetector::Impl::belowGround(const Circle3& c) const {
  if (!seg.ground_found) return false;
  const Eigen::Vector3d up = seg.ground_plane.head<3>();
  const double center_height = up.dot(c.center) + seg.ground_plane[3];
  // Half-extent of the circle along up: R |up x normal|.
  const double lowest = center_height - c.radius * up.cross(c.normal).norm();
  const double tolerance = tube_r + kGroundSlack + options.inlier_sigmas * sigma(c.center.z());
  return lowest < -tolerance;
}

double GateDetector::Impl::distanceToCircle(int idx, const Circle3& c) const {
  const Eigen::Vector3d p = seg.points[idx].cast<double>();
  const Eigen::Vector3d q = p + options.tube_bias * tube_r * p.normalized() - c.center;
  const double h = q.dot(c.normal);
  const double radial = (q - h * c.normal).norm() - c.radius;
  return std::sqrt(h * h + radial * radial);
}

}  // namespace racer::perception
