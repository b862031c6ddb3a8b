#include "racer/perception/segmentation.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "consensus_count.h"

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

constexpr int kKeptLabel = -6;  ///< hollow plane patch, during the plane removal only
// Size a patch needs to be kept as hollow: smaller ones are speckle in the band, whose
// bounding boxes are mostly empty by chance.
constexpr int kMinHollowPatchCells = 40;
constexpr int kMinHollowCells = 16;  ///< central-box cells needed to call a patch hollow

/// Largest depth step between neighbouring cells of one surface at depth zmin: absolute +
/// relative + jump_sigmas of the difference of two noisy depths (sigma = noise_k z^2 each).
float depthJumpLimit(const SegmentationOptions& o, float zmin) {
  return float(o.jump_abs + o.jump_rel * zmin) +
         float(o.jump_sigmas * M_SQRT2) * float(o.noise_k) * zmin * zmin;
}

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
  if (!(max_ground_prior_deg > 0.0 && max_ground_prior_deg < 90.0))
    return fail(why, "max_ground_prior_deg: must be in (0, 90)");
  if (!(hollow_box > 0.0 && hollow_box < 1.0)) return fail(why, "hollow_box: must be in (0, 1)");
  if (!(hollow_share > 0.0 && hollow_share <= 1.0))
    return fail(why, "hollow_share: must be in (0, 1]");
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
  out->points.assign(static_cast<std::size_t>(gw) * gh, Eigen::Vector3f::Zero());
  out->labels.assign(static_cast<std::size_t>(gw) * gh, -1);
  out->clusters.clear();
  out->ground_found = false;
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
  const float fx = float(camera.fx), fy = float(camera.fy), cx = float(camera.cx),
              cy = float(camera.cy);
  const float lo = float(camera.min_range), hi = float(camera.max_range);
  const int c0 = s / 2;
  for (int gj = 0; gj < gh; ++gj) {
    for (int gi = 0; gi < gw; ++gi) {
      for (int k = -1; k < s * s; ++k) {
        const int du = k < 0 ? c0 : k % s, dv = k < 0 ? c0 : k / s;
        const int u = gi * s + du, v = gj * s + dv;
        const float z = frame.at(u, v);
        if (z >= lo && z <= hi && z > 0.0f) {
          out->points[gj * gw + gi] = Eigen::Vector3f(z * (u - cx) / fx, z * (v - cy) / fy, z);
          out->labels[gj * gw + gi] = 0;  // valid, unassigned
          ++out->valid_cells;
          break;
        }
      }
    }
  }
}

void FrameSegmenter::removeGround(const Eigen::Vector3f& up, Segmentation* out) {
  const SegmentationOptions& o = options_;
  const int gw = out->grid_width, gh = out->grid_height;
  // 2. Ground plane: RANSAC on a sparse sample, constrained to be near-horizontal and below.
  const float cos_tilt = float(std::cos(o.max_ground_tilt_deg * M_PI / 180.0));
  const float ksig = float(o.noise_k);
  // Ground band: ground_distance + 3 sigma(z) |cos(ray, n)|. |n.p| / |p| = |cos| and
  // sigma = k z^2, so the band is ground_distance + 3 k z^2 |n.p| / |p|; z / |p| is computed
  // once per cell (inv_len) instead of a square root per RANSAC test.
  auto groundBand = [&](const Eigen::Vector3f& p, float z_over_len, const Eigen::Vector3f& n) {
    return float(o.ground_distance) + 3.0f * ksig * p.z() * z_over_len * std::abs(n.dot(p));
  };
  auto zOverLen = [](const Eigen::Vector3f& p) { return p.z() / std::max(p.norm(), 1e-6f); };
  if (o.remove_ground && out->valid_cells >= 30) {
    sample_.clear();
    const int step = std::max(1, out->valid_cells / o.ground_sample);
    int seen = 0;
    for (int i = 0; i < gw * gh; ++i)
      if (out->labels[i] == 0 && (seen++ % step) == 0) sample_.push_back(i);
    sample_ratio_.resize(sample_.size());
    for (std::size_t k = 0; k < sample_.size(); ++k)
      sample_ratio_[k] = zOverLen(out->points[sample_[k]]);
    XorShift32 rng(o.seed);
    const int m = static_cast<int>(sample_.size());
    int best_count = 0;
    Eigen::Vector3f best_n = Eigen::Vector3f::Zero();
    float best_d = 0.0f;
    for (int it = 0; it < o.ground_iterations && m >= 3; ++it) {
      const Eigen::Vector3f& a = out->points[sample_[rng.below(m)]];
      const Eigen::Vector3f& b = out->points[sample_[rng.below(m)]];
      const Eigen::Vector3f& c = out->points[sample_[rng.below(m)]];
      Eigen::Vector3f n = (b - a).cross(c - a);
      const float len = n.norm();
      if (!(len > 1e-9f)) continue;
      n /= len;
      if (n.dot(up) < 0.0f) n = -n;
      if (n.dot(up) < cos_tilt) continue;
      const float d = -n.dot(a);
      if (d < 0.1f) continue;  // the camera must be above the plane
      const int count = countUnlessBeaten(m, best_count, [&](int k) {
        const Eigen::Vector3f& p = out->points[sample_[k]];
        return std::abs(n.dot(p) + d) < groundBand(p, sample_ratio_[k], n);
      });
      if (count > best_count) {
        best_count = count;
        best_n = n;
        best_d = d;
      }
    }
    if (best_count >= std::max(30, int(o.min_ground_share * m))) {
      // Least-squares refinement: plane through the inlier centroid along the smallest
      // principal axis (total least squares).
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
      int count = 0;
      for (std::size_t k = 0; k < sample_.size(); ++k) {
        const Eigen::Vector3f& p = out->points[sample_[k]];
        if (std::abs(best_n.dot(p) + best_d) < groundBand(p, sample_ratio_[k], best_n)) {
          mean += p.cast<double>();
          scatter += p.cast<double>() * p.cast<double>().transpose();
          ++count;
        }
      }
      mean /= count;
      scatter = scatter / count - mean * mean.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
      Eigen::Vector3d n = eig.eigenvectors().col(0);
      if (n.dot(up.cast<double>()) < 0.0) n = -n;
      if (n.dot(up.cast<double>()) >= cos_tilt) {
        best_n = n.cast<float>();
        best_d = float(-n.dot(mean));
      }
      out->ground_found = best_d > 0.0f;
      if (out->ground_found) {
        out->ground_plane << best_n.cast<double>(), double(best_d);
        for (int i = 0; i < gw * gh; ++i) {
          if (out->labels[i] != 0) continue;
          const Eigen::Vector3f& p = out->points[i];
          // Below-ground points are noise on the ground, remove them too.
          const float signed_distance = best_n.dot(p) + best_d;
          if (signed_distance > float(o.ground_distance) + 3.0f * ksig * p.z() * p.z()) continue;
          if (signed_distance < groundBand(p, zOverLen(p), best_n)) out->labels[i] = -2;
        }
      }
    }
  }
}

void FrameSegmenter::removePlanes(const Eigen::Vector3f& up, const core::PinholeCamera& camera,
                                  Segmentation* out) {
  const SegmentationOptions& o = options_;
  const int gw = out->grid_width, gh = out->grid_height;
  const int s = o.stride;
  const float fx = float(camera.fx), fy = float(camera.fy);
  const float ksig = float(o.noise_k);
  // 2b. Other large planes, any orientation, on the sample cells not yet removed.
  if (o.remove_planes && o.max_planes > 0 && out->valid_cells >= 30) {
    if (sample_.empty() || !o.remove_ground) {
      sample_.clear();
      const int step = std::max(1, out->valid_cells / o.ground_sample);
      int seen = 0;
      for (int i = 0; i < gw * gh; ++i)
        if (out->labels[i] == 0 && (seen++ % step) == 0) sample_.push_back(i);
    }
    const float cos_prior = float(std::cos(o.max_ground_prior_deg * M_PI / 180.0));
    // Per cell, once per frame instead of per plane hypothesis: |p| (floored) and the
    // 3 sigma(z) factor of the band (1e-6 and 0 for empty cells, whose point is 0).
    const int cells = gw * gh;
    range_.assign(cells, 1e-6f);
    noise3_.assign(cells, 0.0f);
    free_.clear();  // unassigned cells, ascending
    for (int i = 0; i < cells; ++i) {
      const Eigen::Vector3f& p = out->points[i];
      if (!(p.z() > 0.0f)) continue;
      range_[i] = std::max(p.norm(), 1e-6f);
      noise3_[i] = 3.0f * ksig * p.z() * p.z();
      if (out->labels[i] == 0) free_.push_back(i);
    }
    in_plane_.assign(static_cast<std::size_t>(cells), 0);
    XorShift32 rng(o.seed * 2654435761u + 17u);
    // Metric area of one grid cell at depth z seen at incidence cos: (s z / f)^2 / cos.
    const float cell_scale = float(s) * float(s) / (fx * fy);
    for (int plane = 0; plane < o.max_planes; ++plane) {
      remaining_sample_.clear();
      for (int i : sample_)
        if (out->labels[i] == 0) remaining_sample_.push_back(i);
      const int m = static_cast<int>(remaining_sample_.size());
      if (m < 30) break;
      int best_count = 0;
      Eigen::Vector3f best_n = Eigen::Vector3f::Zero();
      float best_d = 0.0f;
      // Band of cell i: plane_distance + 3 sigma(z) |cos(ray, n)|.
      auto band = [&](int i, const Eigen::Vector3f& n) {
        return float(o.plane_distance) + noise3_[i] * std::abs(n.dot(out->points[i])) / range_[i];
      };
      for (int it = 0; it < o.plane_iterations; ++it) {
        const Eigen::Vector3f& a = out->points[remaining_sample_[rng.below(m)]];
        const Eigen::Vector3f& b = out->points[remaining_sample_[rng.below(m)]];
        const Eigen::Vector3f& c = out->points[remaining_sample_[rng.below(m)]];
        Eigen::Vector3f n = (b - a).cross(c - a);
        const float len = n.norm();
        if (!(len > 1e-9f)) continue;
        n /= len;
        const float d = -n.dot(a);
        const int count = countUnlessBeaten(m, best_count, [&](int k) {
          const int i = remaining_sample_[k];
          return std::abs(n.dot(out->points[i]) + d) < band(i, n);
        });
        if (count > best_count) {
          best_count = count;
          best_n = n;
          best_d = d;
        }
      }
      if (best_count < 30) break;
      // Total least-squares refit on the sample inliers.
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
      int count = 0;
      for (int i : remaining_sample_) {
        const Eigen::Vector3f& p = out->points[i];
        if (std::abs(best_n.dot(p) + best_d) < band(i, best_n)) {
          mean += p.cast<double>();
          scatter += p.cast<double>() * p.cast<double>().transpose();
          ++count;
        }
      }
      mean /= count;
      scatter = scatter / count - mean * mean.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
      Eigen::Vector3f n = eig.eigenvectors().col(0).cast<float>();
      float d = float(-n.cast<double>().dot(mean));
      if (d < 0.0f) {  // orient the normal towards the camera (camera on the positive side)
        n = -n;
        d = -d;
      }
      // Area of the inlier cells over the whole grid (the sample only found the plane), and
      // the inlier flags in the same pass, over the cells still unassigned.
      double area = 0.0;
      std::size_t kept = 0;
      inliers_.clear();
      for (int i : free_) {
        if (out->labels[i] != 0) continue;
        free_[kept++] = i;
        const Eigen::Vector3f& p = out->points[i];
        if (std::abs(n.dot(p) + d) >= band(i, n)) continue;
        in_plane_[i] = 1;
        inliers_.push_back(i);
        const float cos_inc = std::max(0.2f, std::abs(n.dot(p)) / range_[i]);
        area += cell_scale * p.z() * p.z() / cos_inc;
      }
      free_.resize(kept);
      if (area < o.min_plane_area) {  // the largest remaining plane is small: stop
        for (int i : inliers_) in_plane_[i] = 0;
        break;
      }
      const bool ground_like = !out->ground_found && d > 0.1f && n.dot(up) >= cos_prior;
      const int label = ground_like ? -2 : -4;
      // Removal per connected patch of inlier cells (8-neighbours, same depth-jump rule as the
      // components): hollow patches (a gate frame in the plane's band) stay.
      // Every inlier ends in one patch, which clears its flag: in_plane_ is all 0 afterwards.
      for (int start : inliers_) {
        if (!in_plane_[start]) continue;
        patch_.clear();
        patch_.push_back(start);
        in_plane_[start] = 0;
        int i_min = gw, i_max = -1, j_min = gh, j_max = -1;
        double patch_area = 0.0;
        for (std::size_t head = 0; head < patch_.size(); ++head) {
          const int cur = patch_[head];
          const int ci = cur % gw, cj = cur / gw;
          i_min = std::min(i_min, ci);
          i_max = std::max(i_max, ci);
          j_min = std::min(j_min, cj);
          j_max = std::max(j_max, cj);
          const Eigen::Vector3f& pc = out->points[cur];
          const float cos_inc = std::max(0.2f, std::abs(n.dot(pc)) / range_[cur]);
          patch_area += cell_scale * pc.z() * pc.z() / cos_inc;
          for (int dj = -1; dj <= 1; ++dj) {
            for (int di = -1; di <= 1; ++di) {
              const int ni = ci + di, nj = cj + dj;
              if (ni < 0 || nj < 0 || ni >= gw || nj >= gh) continue;
              const int nb = nj * gw + ni;
              if (!in_plane_[nb]) continue;
              const float zmin = std::min(pc.z(), out->points[nb].z());
              const float jump = depthJumpLimit(o, zmin);
              if (std::abs(out->points[nb].z() - pc.z()) > jump) continue;
              in_plane_[nb] = 0;
              patch_.push_back(nb);
            }
          }
        }
        bool keep = false;
        if (o.keep_hollow_patches && patch_area < o.min_plane_area &&
            static_cast<int>(patch_.size()) >= kMinHollowPatchCells) {
          // The central box of the patch's bounding box: empty cells, or cells behind the
          // plane (the background seen through an opening), count as seen through.
          const double margin = 0.5 * (1.0 - o.hollow_box);
          const int bi0 = i_min + int(std::ceil(margin * (i_max - i_min)));
          const int bi1 = i_max - int(std::ceil(margin * (i_max - i_min)));
          const int bj0 = j_min + int(std::ceil(margin * (j_max - j_min)));
          const int bj1 = j_max - int(std::ceil(margin * (j_max - j_min)));
          int box_cells = 0, through = 0;
          for (int gj = bj0; gj <= bj1; ++gj) {
            for (int gi = bi0; gi <= bi1; ++gi) {
              const int idx = gj * gw + gi;
              const Eigen::Vector3f& p = out->points[idx];
              ++box_cells;
              if (!(p.z() > 0.0f) || n.dot(p) + d < -band(idx, n)) ++through;
            }
          }
          keep = box_cells >= kMinHollowCells && through >= o.hollow_share * box_cells;
        }
        const int patch_label = keep ? kKeptLabel : label;
        for (int idx : patch_) out->labels[idx] = patch_label;
      }
      if (ground_like) {
        out->ground_found = true;
        out->ground_plane << n.cast<double>(), double(d);
      } else {
        out->planes.push_back(Eigen::Vector4d(n.x(), n.y(), n.z(), d));
      }
    }
    // Kept patches were only hidden from the next planes' RANSAC.
    for (int& l : out->labels)
      if (l == kKeptLabel) l = 0;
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
  // 3. Connected components over non-ground cells with a depth-jump criterion.
  const int r = o.neighbourhood;
  int next_label = 1;  // labels >= 1 during the flood fill, re-based to cluster indices below
  std::vector<int>& q = queue_;
  for (int start = 0; start < gw * gh; ++start) {
    if (out->labels[start] != 0) continue;
    const int label = next_label++;
    q.clear();
    q.push_back(start);
    out->labels[start] = label;
    for (std::size_t head = 0; head < q.size(); ++head) {
      const int cur = q[head];
      const int ci = cur % gw, cj = cur / gw;
      const float zc = out->points[cur].z();
      for (int dj = -r; dj <= r; ++dj) {
        const int nj = cj + dj;
        if (nj < 0 || nj >= gh) continue;
        for (int di = -r; di <= r; ++di) {
          const int ni = ci + di;
          if (ni < 0 || ni >= gw || (di == 0 && dj == 0)) continue;
          const int nb = nj * gw + ni;
          if (out->labels[nb] != 0) continue;
          const float zn = out->points[nb].z();
          const float zmin = std::min(zc, zn);
          const float jump = depthJumpLimit(o, zmin);
          if (std::abs(zn - zc) > jump) continue;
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
    for (int idx : q) sum += out->points[idx];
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
