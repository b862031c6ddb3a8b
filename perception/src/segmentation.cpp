#include "racer/perception/segmentation.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

namespace racer::perception {
namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// xorshift32 (Marsaglia 2003): tiny deterministic generator for RANSAC sampling.
struct XorShift32 {
  std::uint32_t s;
  explicit XorShift32(std::uint32_t seed) : s(seed ? seed : 0x9E3779B9u) {}
  std::uint32_t next() {
    s ^= s << 13;
    s ^= s >> 17;
    s ^= s << 5;
    return s;
  }
  int below(int n) { return static_cast<int>(next() % static_cast<std::uint32_t>(n)); }
};

/// A plane whose area estimated on the RANSAC sample is below this share of min_plane_area is
/// not measured on the whole grid (sampling error of ~1500 cells: a few per cent).
constexpr double kSampleAreaShare = 0.5;

bool fail(std::string* why, const char* m) {
  if (why) *why = m;
  return false;
}

}  // namespace

bool SegmentationOptions::isValid(std::string* why) const {
  if (stride < 1 || stride > 16) return fail(why, "stride: must be in 1..16");
  if (!(noise_k >= 0.0) || !std::isfinite(noise_k)) return fail(why, "noise_k: must be >= 0");
  if (!(ground_distance > 0.0)) return fail(why, "ground_distance: must be > 0");
  if (!(max_ground_tilt_deg > 0.0 && max_ground_tilt_deg < 90.0))
    return fail(why, "max_ground_tilt_deg: must be in (0, 90)");
  if (ground_sample < 10) return fail(why, "ground_sample: must be >= 10");
  if (ground_iterations < 1) return fail(why, "ground_iterations: must be >= 1");
  if (!(min_ground_share > 0.0 && min_ground_share < 1.0))
    return fail(why, "min_ground_share: must be in (0, 1)");
  if (!(jump_abs > 0.0) || !(jump_rel >= 0.0) || !(jump_sigmas >= 0.0))
    return fail(why, "jump_abs: must be > 0 (jump_rel, jump_sigmas >= 0)");
  if (neighbourhood < 1 || neighbourhood > 3) return fail(why, "neighbourhood: must be in 1..3");
  if (min_cluster_cells < 1) return fail(why, "min_cluster_cells: must be >= 1");
  if (max_planes < 0 || max_planes > 8) return fail(why, "max_planes: must be in 0..8");
  if (plane_iterations < 1) return fail(why, "plane_iterations: must be >= 1");
  if (!(plane_distance > 0.0)) return fail(why, "plane_distance: must be > 0");
  if (!(min_plane_area > 0.0)) return fail(why, "min_plane_area: must be > 0");
  if (!(plane_min_width >= 0.0) || !std::isfinite(plane_min_width))
    return fail(why, "plane_min_width: must be >= 0");
  if (!(max_ground_prior_deg > 0.0 && max_ground_prior_deg < 90.0))
    return fail(why, "max_ground_prior_deg: must be in (0, 90)");
  if (!(flying_jump > 0.0) || !(flying_sigmas >= 0.0))
    return fail(why, "flying_jump: must be > 0 (flying_sigmas >= 0)");
  return true;
}

void FrameSegmenter::segment(const DepthFrame& frame, const core::PinholeCamera& camera,
                             const Eigen::Vector3d& up_camera, Segmentation* out) {
  const SegmentationOptions& o = options_;
  auto t0 = std::chrono::steady_clock::now();
  const int s = o.stride;
  const int gw = frame.width / s, gh = frame.height / s;
  out->grid_width = gw;
  out->grid_height = gh;
  out->stride = s;
  // Every cell is written by buildGrid (no fill pass here).
  out->points.resize(static_cast<std::size_t>(gw) * gh);
  out->labels.resize(static_cast<std::size_t>(gw) * gh);
  out->ray_cos.resize(static_cast<std::size_t>(gw) * gh);
  out->clusters.clear();
  out->ground_found = false;
  out->ground_support = 0.0;
  out->ground_plane.setZero();
  out->planes.clear();
  out->valid_cells = 0;

  buildGrid(frame, camera, out);
  out->cloud_ms = msSince(t0);
  t0 = std::chrono::steady_clock::now();

  const Eigen::Vector3f up = up_camera.normalized().cast<float>();
  removeGround(up, out);
  removePlanes(up, camera, out);
  removeFlying(out);
  out->ground_ms = msSince(t0);
  t0 = std::chrono::steady_clock::now();

  connectComponents(out);
  out->segment_ms = msSince(t0);
}

void FrameSegmenter::buildGrid(const DepthFrame& frame, const core::PinholeCamera& camera,
                               Segmentation* out) {
  const SegmentationOptions& o = options_;
  const int gw = out->grid_width, gh = out->grid_height;
  const int s = o.stride;
  // 1. Point grid: the first valid pixel of each s x s cell (scan starts at its centre).
  // Normalised image coordinates per column / row, so a point costs two products.
  col_x_.resize(frame.width);
  row_y_.resize(frame.height);
  for (int u = 0; u < frame.width; ++u) col_x_[u] = float((u - camera.cx) / camera.fx);
  for (int v = 0; v < frame.height; ++v) row_y_[v] = float((v - camera.cy) / camera.fy);
  // Ray cosine of each cell's centre pixel, kept while the grid and intrinsics stay the same.
  Eigen::Matrix<double, 6, 1> intrinsics;
  intrinsics << camera.fx, camera.fy, camera.cx, camera.cy, s, gw;
  if (centre_cos_.size() != static_cast<std::size_t>(gw) * gh || intrinsics != centre_cos_key_) {
    centre_cos_.resize(static_cast<std::size_t>(gw) * gh);
    const int c = s / 2;
    for (int gj = 0; gj < gh; ++gj)
      for (int gi = 0; gi < gw; ++gi) {
        const float x = col_x_[gi * s + c], y = row_y_[gj * s + c];
        centre_cos_[gj * gw + gi] = 1.0f / std::sqrt(1.0f + x * x + y * y);
      }
    centre_cos_key_ = intrinsics;
  }
  const float lo = float(camera.min_range), hi = float(camera.max_range);
  const int c0 = s / 2;
  auto valid = [lo, hi](float z) { return z >= lo && z <= hi && z > 0.0f; };
  for (int gj = 0; gj < gh; ++gj) {
    const float* centre_row = frame.depth + static_cast<std::size_t>(gj * s + c0) * frame.width;
    for (int gi = 0; gi < gw; ++gi) {
      const int idx = gj * gw + gi;
      int u = gi * s + c0, v = gj * s + c0;
      float z = centre_row[u];
      if (valid(z)) {
        out->points[idx] = Eigen::Vector3f(z * col_x_[u], z * row_y_[v], z);
        out->ray_cos[idx] = centre_cos_[idx];
        out->labels[idx] = 0;  // valid, unassigned
        ++out->valid_cells;
        continue;
      }
      z = 0.0f;  // the other pixels of the cell, row by row
      for (int dv = 0; dv < s && z == 0.0f; ++dv) {
        const float* row = frame.depth + static_cast<std::size_t>(gj * s + dv) * frame.width;
        for (int du = 0; du < s; ++du) {
          if (valid(row[gi * s + du])) {
            u = gi * s + du;
            v = gj * s + dv;
            z = row[u];
            break;
          }
        }
      }
      if (z == 0.0f) {
        out->points[idx].setZero();
        out->ray_cos[idx] = 1.0f;
        out->labels[idx] = -1;  // empty
        continue;
      }
      const float x = col_x_[u], y = row_y_[v];
      out->points[idx] = Eigen::Vector3f(z * x, z * y, z);
      out->ray_cos[idx] = 1.0f / std::sqrt(1.0f + x * x + y * y);
      out->labels[idx] = 0;
      ++out->valid_cells;
    }
  }
}

void FrameSegmenter::drawSample(const Segmentation& seg) {
  // Every step-th unassigned cell, in structure-of-arrays form for the RANSAC counting loops.
  const int n = seg.grid_width * seg.grid_height;
  const int step = std::max(1, seg.valid_cells / options_.ground_sample);
  sample_.clear();
  int countdown = 0;
  for (int i = 0; i < n; ++i) {
    if (seg.labels[i] != 0) continue;
    if (countdown == 0) {
      sample_.push_back(i);
      countdown = step;
    }
    --countdown;
  }
}

void FrameSegmenter::loadSample(const Segmentation& seg, const std::vector<int>& cells) {
  const std::size_t m = cells.size();
  sx_.resize(m);
  sy_.resize(m);
  sz_.resize(m);
  sband_.resize(m);
  for (std::size_t k = 0; k < m; ++k) {
    const Eigen::Vector3f& p = seg.points[cells[k]];
    sx_[k] = p.x();
    sy_[k] = p.y();
    sz_[k] = p.z();
    // Noise part of the band 3 sigma(z) |cos(ray, n)| = 3 k z^2 |n.p| / |p| is
    // sband |n.p| with sband = 3 k z (z / |p|).
    sband_[k] = 3.0f * float(options_.noise_k) * p.z() * seg.ray_cos[cells[k]];
  }
}

float FrameSegmenter::msacCost(const Eigen::Vector3f& n, float d, float band0) const {
  // Truncated quadratic of the band-normalised residual (MSAC, Torr & Zisserman 2000): among
  // planes with similar inlier counts the one the inliers fit tightly wins, so a plane tilted
  // to take a structure standing on the ground loses to the ground itself.
  const std::size_t m = sx_.size();
  const float nx = n.x(), ny = n.y(), nz = n.z();
  float cost = 0.0f;
  for (std::size_t k = 0; k < m; ++k) {
    const float np = nx * sx_[k] + ny * sy_[k] + nz * sz_[k];
    const float r = (np + d) / (band0 + sband_[k] * std::abs(np));
    cost += std::min(r * r, 1.0f);
  }
  return cost;
}

int FrameSegmenter::countSample(const Eigen::Vector3f& n, float d, float band0) const {
  // Branch-free so the compiler vectorises it: |n.p + d| < band0 + sband |n.p|.
  const std::size_t m = sx_.size();
  const float nx = n.x(), ny = n.y(), nz = n.z();
  int count = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const float np = nx * sx_[k] + ny * sy_[k] + nz * sz_[k];
    count += std::abs(np + d) < band0 + sband_[k] * std::abs(np);
  }
  return count;
}

namespace {
/// Total least-squares plane (n, d) through the sample points within the band of (n, d):
/// through their centroid along the smallest principal axis. False with fewer than 3.
bool refitPlane(const std::vector<float>& xs, const std::vector<float>& ys,
                const std::vector<float>& zs, const std::vector<float>& sband, float band0,
                Eigen::Vector3d* n, Eigen::Vector3d* mean_out) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  const Eigen::Vector3f nf = n->cast<float>();
  const float d = float(-n->dot(*mean_out));
  int count = 0;
  for (std::size_t k = 0; k < xs.size(); ++k) {
    const Eigen::Vector3f p(xs[k], ys[k], zs[k]);
    const float np = nf.dot(p);
    if (!(std::abs(np + d) < band0 + sband[k] * std::abs(np))) continue;
    const Eigen::Vector3d pd = p.cast<double>();
    mean += pd;
    scatter += pd * pd.transpose();
    ++count;
  }
  if (count < 3) return false;
  mean /= count;
  scatter = scatter / count - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  *n = eig.eigenvectors().col(0);
  *mean_out = mean;
  return true;
}
}  // namespace

void FrameSegmenter::removeGround(const Eigen::Vector3f& up, Segmentation* out) {
  const SegmentationOptions& o = options_;
  const int gw = out->grid_width, gh = out->grid_height;
  // 2. Ground plane: RANSAC on a sparse sample, constrained to be near-horizontal and below.
  const float cos_tilt = float(std::cos(o.max_ground_tilt_deg * M_PI / 180.0));
  const float ksig = float(o.noise_k);
  const float band0 = float(o.ground_distance);
  if (!(o.remove_ground && out->valid_cells >= 30)) return;
  drawSample(*out);
  loadSample(*out, sample_);
  XorShift32 rng(o.seed);
  const int m = static_cast<int>(sample_.size());
  float best_cost = std::numeric_limits<float>::max();
  Eigen::Vector3f best_n = Eigen::Vector3f::Zero();
  float best_d = 0.0f;
  // Hypotheses: 3-point planes (ground_iterations of them) and as many again from fewer
  // points with the up prior (a plane of normal `up` through one point; the plane through
  // two points whose normal is nearest to `up`). A ground seen in a few per cent of the
  // frame (a gate filling the view) is then still sampled: three ground points at once come
  // up with probability share^3, one with probability share.
  const int n_prior = o.ground_iterations;
  for (int it = 0; it < o.ground_iterations + n_prior && m >= 3; ++it) {
    const Eigen::Vector3f& a = out->points[sample_[rng.below(m)]];
    Eigen::Vector3f n;
    if (it >= o.ground_iterations && (it & 1)) {
      n = up;
    } else if (it >= o.ground_iterations) {
      const Eigen::Vector3f& b = out->points[sample_[rng.below(m)]];
      Eigen::Vector3f e = b - a;
      if (!(e.norm() > 1e-6f)) continue;
      e.normalize();
      n = up - up.dot(e) * e;
    } else {
      const Eigen::Vector3f& b = out->points[sample_[rng.below(m)]];
      const Eigen::Vector3f& c = out->points[sample_[rng.below(m)]];
      n = (b - a).cross(c - a);
    }
    const float len = n.norm();
    if (!(len > 1e-9f)) continue;
    n /= len;
    if (n.dot(up) < 0.0f) n = -n;
    if (n.dot(up) < cos_tilt) continue;
    const float d = -n.dot(a);
    if (d < 0.1f) continue;  // the camera must be above the plane
    const float cost = msacCost(n, d, band0);
    if (cost < best_cost) {
      best_cost = cost;
      best_n = n;
      best_d = d;
    }
  }
  const int best_count = best_cost < float(m) ? countSample(best_n, best_d, band0) : 0;
  if (best_count < std::max(30, int(o.min_ground_share * m))) return;
  // Least-squares refinement on the sample inliers.
  Eigen::Vector3d n = best_n.cast<double>();
  Eigen::Vector3d point_on = -double(best_d) * n;  // any point of the plane
  if (refitPlane(sx_, sy_, sz_, sband_, band0, &n, &point_on)) {
    if (n.dot(up.cast<double>()) < 0.0) n = -n;
    // Kept when it fits the sample at least as well: a least-squares plane also leans
    // towards what meets the ground within the band (the foot of a wall or a box).
    const Eigen::Vector3f n_ls = n.cast<float>();
    const float d_ls = float(-n.dot(point_on));
    if (n.dot(up.cast<double>()) >= cos_tilt && msacCost(n_ls, d_ls, band0) <= best_cost) {
      best_n = n_ls;
      best_d = d_ls;
    }
  }
  out->ground_found = best_d > 0.0f;
  if (!out->ground_found) return;
  out->ground_support = double(best_count) / m;
  out->ground_plane << best_n.cast<double>(), double(best_d);
  for (int i = 0; i < gw * gh; ++i) {
    if (out->labels[i] != 0) continue;
    const Eigen::Vector3f& p = out->points[i];
    // Below-ground points are noise on the ground, remove them too.
    const float signed_distance = best_n.dot(p) + best_d;
    if (signed_distance > band0 + 3.0f * ksig * p.z() * p.z()) continue;
    const float band = band0 + 3.0f * ksig * p.z() * out->ray_cos[i] * std::abs(best_n.dot(p));
    if (signed_distance < band) out->labels[i] = -2;
  }
}

void FrameSegmenter::removePlanes(const Eigen::Vector3f& up, const core::PinholeCamera& camera,
                                  Segmentation* out) {
  const SegmentationOptions& o = options_;
  const int gw = out->grid_width, gh = out->grid_height;
  const int s = o.stride;
  const float fx = float(camera.fx), fy = float(camera.fy);
  const float ksig = float(o.noise_k);
  const float band0 = float(o.plane_distance);
  // 2b. Other large planes, any orientation, on the sample cells not yet removed.
  if (!(o.remove_planes && o.max_planes > 0 && out->valid_cells >= 30)) return;
  if (sample_.empty() || !o.remove_ground) drawSample(*out);
  const float cos_prior = float(std::cos(o.max_ground_prior_deg * M_PI / 180.0));
  XorShift32 rng(o.seed * 2654435761u + 17u);
  // Metric area of one grid cell at depth z seen at incidence cos: (s z / f)^2 / cos.
  const float cell_scale = float(s) * float(s) / (fx * fy);
  for (int plane = 0; plane < o.max_planes; ++plane) {
    remaining_sample_.clear();
    for (int i : sample_)
      if (out->labels[i] == 0) remaining_sample_.push_back(i);
    const int m = static_cast<int>(remaining_sample_.size());
    if (m < 30) break;
    loadSample(*out, remaining_sample_);
    int best_count = 0;
    Eigen::Vector3f best_n = Eigen::Vector3f::Zero();
    float best_d = 0.0f;
    for (int it = 0; it < o.plane_iterations; ++it) {
      const Eigen::Vector3f& a = out->points[remaining_sample_[rng.below(m)]];
      const Eigen::Vector3f& b = out->points[remaining_sample_[rng.below(m)]];
      const Eigen::Vector3f& c = out->points[remaining_sample_[rng.below(m)]];
      Eigen::Vector3f n = (b - a).cross(c - a);
      const float len = n.norm();
      if (!(len > 1e-9f)) continue;
      n /= len;
      const float d = -n.dot(a);
      const int count = countSample(n, d, band0);
      if (count > best_count) {
        best_count = count;
        best_n = n;
        best_d = d;
      }
    }
    if (best_count < 30) break;
    // Area estimate from the sample (each sample cell stands for `step` grid cells): a plane
    // far below min_plane_area stops the search without a pass over the grid.
    {
      const float step = float(std::max(1, out->valid_cells / o.ground_sample));
      double sample_area = 0.0;
      for (int k = 0; k < m; ++k) {
        const float np = best_n.x() * sx_[k] + best_n.y() * sy_[k] + best_n.z() * sz_[k];
        if (!(std::abs(np + best_d) < band0 + sband_[k] * std::abs(np))) continue;
        const float cos_ray = out->ray_cos[remaining_sample_[k]] * std::abs(np) / sz_[k];
        sample_area += step * cell_scale * sz_[k] * sz_[k] / std::max(0.2f, cos_ray);
      }
      if (sample_area < kSampleAreaShare * o.min_plane_area) break;
    }
    // Total least-squares refit on the sample inliers.
    Eigen::Vector3d nd = best_n.cast<double>();
    Eigen::Vector3d point_on = -double(best_d) * nd;
    if (!refitPlane(sx_, sy_, sz_, sband_, band0, &nd, &point_on)) break;
    Eigen::Vector3f n = nd.cast<float>();
    float d = float(-nd.dot(point_on));
    if (d < 0.0f) {  // orient the normal towards the camera (camera on the positive side)
      n = -n;
      d = -d;
    }
    // Area of the inlier cells over the whole grid (the sample only found the plane); the
    // inliers are kept so that a large plane is labelled without a second pass.
    double area = 0.0;
    plane_cells_.clear();
    for (int i = 0; i < gw * gh; ++i) {
      if (out->labels[i] != 0) continue;
      const Eigen::Vector3f& p = out->points[i];
      const float np = n.dot(p);
      const float cos_ray = out->ray_cos[i] * std::abs(np) / p.z();  // |cos(ray, n)|
      if (std::abs(np + d) >= band0 + 3.0f * ksig * p.z() * p.z() * cos_ray) continue;
      plane_cells_.push_back(i);
    }
    openPlaneCells(camera, out);
    for (int i : plane_cells_) {
      const Eigen::Vector3f& p = out->points[i];
      const float cos_ray = out->ray_cos[i] * std::abs(n.dot(p)) / p.z();
      area += cell_scale * p.z() * p.z() / std::max(0.2f, cos_ray);
    }
    if (area < o.min_plane_area) break;  // the largest remaining plane is small: stop
    const bool ground_like = !out->ground_found && d > 0.1f && n.dot(up) >= cos_prior;
    const int label = ground_like ? -2 : -4;
    for (int i : plane_cells_) out->labels[i] = label;
    if (ground_like) {
      out->ground_found = true;
      out->ground_plane << n.cast<double>(), double(d);
    } else {
      out->planes.push_back(Eigen::Vector4d(n.x(), n.y(), n.z(), d));
    }
  }
}

void FrameSegmenter::removeFlying(Segmentation* out) {
  const SegmentationOptions& o = options_;
  const int gw = out->grid_width, gh = out->grid_height;
  const float ksig = float(o.noise_k);
  // 2c. Flying pixels: a cell between a much nearer and a much farther opposite neighbour.
  if (o.remove_flying) {
    const float fj = float(o.flying_jump), fs = float(o.flying_sigmas);
    auto zAt = [&](int i, int j) {
      return (i < 0 || j < 0 || i >= gw || j >= gh) ? 0.0f : out->points[j * gw + i].z();
    };
    for (int gj = 0; gj < gh; ++gj) {
      for (int gi = 0; gi < gw; ++gi) {
        const int idx = gj * gw + gi;
        if (out->labels[idx] != 0) continue;
        const float z = out->points[idx].z();
        const float thr = fj + fs * ksig * z * z;
        const float pairs[2][2] = {{zAt(gi - 1, gj), zAt(gi + 1, gj)},
                                   {zAt(gi, gj - 1), zAt(gi, gj + 1)}};
        for (const auto& pr : pairs) {
          if (pr[0] <= 0.0f || pr[1] <= 0.0f) continue;
          const float lo = std::min(pr[0], pr[1]), hi = std::max(pr[0], pr[1]);
          if (lo < z - thr && hi > z + thr) {
            out->labels[idx] = -5;
            break;
          }
        }
      }
    }
  }
}

void FrameSegmenter::connectComponents(Segmentation* out) {
  const SegmentationOptions& o = options_;
  const int gw = out->grid_width, gh = out->grid_height;
  const float ksig = float(o.noise_k);
  // 3. Connected components over non-ground cells with a depth-jump criterion. The threshold
  // of a pair is jump(min(z1, z2)) = min(jump(z1), jump(z2)) (jump grows with z), so it is
  // computed once per cell.
  const int n_cells = gw * gh;
  jump_.resize(n_cells);
  const float j_abs = float(o.jump_abs), j_rel = float(o.jump_rel),
              j_sig = float(o.jump_sigmas * M_SQRT2) * ksig;
  for (int i = 0; i < n_cells; ++i) {
    const float z = out->points[i].z();
    jump_[i] = j_abs + j_rel * z + j_sig * z * z;
  }
  const int r = o.neighbourhood;
  int next_label = 1;  // labels >= 1 during the flood fill, re-based to cluster indices below
  std::vector<int>& q = queue_;
  for (int start = 0; start < n_cells; ++start) {
    if (out->labels[start] != 0) continue;
    const int label = next_label++;
    q.clear();
    q.push_back(start);
    out->labels[start] = label;
    for (std::size_t head = 0; head < q.size(); ++head) {
      const int cur = q[head];
      const int ci = cur % gw, cj = cur / gw;
      const float zc = out->points[cur].z(), jc = jump_[cur];
      const int i_lo = std::max(0, ci - r), i_hi = std::min(gw - 1, ci + r);
      for (int nj = std::max(0, cj - r); nj <= std::min(gh - 1, cj + r); ++nj) {
        for (int ni = i_lo; ni <= i_hi; ++ni) {
          const int nb = nj * gw + ni;
          if (out->labels[nb] != 0) continue;  // also the cell itself (labelled)
          if (std::abs(out->points[nb].z() - zc) > std::min(jc, jump_[nb])) continue;
          out->labels[nb] = label;
          q.push_back(nb);
        }
      }
    }
    if (static_cast<int>(q.size()) < o.min_cluster_cells) {
      for (int idx : q) out->labels[idx] = -3;  // speckle
      continue;
    }
    Cluster cl;
    cl.cells = q;
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    cl.grid_min = Eigen::Vector2i(gw, gh);
    cl.grid_max = Eigen::Vector2i(-1, -1);
    for (int idx : q) {
      sum += out->points[idx];
      const Eigen::Vector2i g(idx % gw, idx / gw);
      cl.grid_min = cl.grid_min.cwiseMin(g);
      cl.grid_max = cl.grid_max.cwiseMax(g);
    }
    cl.centroid = sum / float(q.size());
    out->clusters.push_back(std::move(cl));
    const int index = static_cast<int>(out->clusters.size()) - 1;
    for (int idx : out->clusters.back().cells) out->labels[idx] = -(1000 + index);
  }
  // Re-base: cluster members get their cluster index, speckle becomes empty.
  for (int& l : out->labels) {
    if (l <= -1000)
      l = -(l + 1000);
    else if (l == -3)
      l = -1;
  }
}

}  // namespace racer::perception
