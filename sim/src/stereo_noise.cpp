#include <algorithm>
#include <cmath>
#include <vector>

#include "depth_noise.h"
#include "racer/sim/depth_camera.h"

// The stereo depth model of the renderer: sigma = k z^2 (k from baseline, focal length and
// subpixel accuracy), spatially correlated noise, holes, flying pixels at depth edges and
// disparity quantisation.

namespace racer::sim {
namespace detail {

const std::vector<float>& normalTable() {
  static const std::vector<float> table = [] {
    std::vector<float> t(kNormalTableSize);
    for (int i = 0; i < kNormalTableSize; ++i) {
      const double p = (i + 0.5) / kNormalTableSize;
      // Newton on Phi(x) - p with Phi(x) = erfc(-x / sqrt 2) / 2 (converges from x = 0).
      double x = 0.0;
      for (int it = 0; it < 60; ++it) {
        const double f = 0.5 * std::erfc(-x / std::sqrt(2.0)) - p;
        const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI);
        const double step = f / std::max(pdf, 1e-300);
        x -= std::clamp(step, -1.0, 1.0);
        if (std::abs(step) < 1e-13) break;
      }
      t[i] = static_cast<float>(x);
    }
    return t;
  }();
  return table;
}

}  // namespace detail

namespace {
using detail::kNormalTableBits;
using detail::kNormalTableSize;
using detail::normalTable;
using detail::splitmix64;

/// Standard normal and uniform [0, 1) variates of (seed, pixel, channel): one hash each.
struct PixelNoise {
  std::uint64_t seed_mix;
  std::uint64_t hash(std::uint64_t idx, std::uint64_t channel) const {
    return splitmix64(seed_mix ^ (idx + channel * 0xA24BAED4963EE407ull));
  }
  float gauss(std::uint64_t idx, std::uint64_t channel) const {
    return normalTable()[hash(idx, channel) & (kNormalTableSize - 1)];
  }
  double uniform(std::uint64_t idx, std::uint64_t channel) const {
    return static_cast<double>(hash(idx, channel) >> 11) * 0x1p-53;
  }
};

/// Unit-variance, spatially correlated Gaussian field: white noise summed over a w x w box
/// (separable running sums) and divided by sqrt(box size), truncated at the borders.
void correlatedField(const PixelNoise& noise, std::uint64_t channel, int W, int H, int w,
                     std::vector<float>* field) {
  const int half_lo = (w - 1) / 2, half_hi = w / 2;
  std::vector<float> white(static_cast<std::size_t>(W) * H), rows(white.size());
  for (std::size_t i = 0; i < white.size(); ++i) white[i] = noise.gauss(i, channel);
  // Horizontal box sums.
  for (int v = 0; v < H; ++v) {
    const float* in = white.data() + static_cast<std::size_t>(v) * W;
    float* out = rows.data() + static_cast<std::size_t>(v) * W;
    double acc = 0.0;
    for (int u = 0; u <= std::min(W - 1, half_hi); ++u) acc += in[u];
    for (int u = 0; u < W; ++u) {
      out[u] = static_cast<float>(acc);
      if (u + half_hi + 1 < W) acc += in[u + half_hi + 1];
      if (u - half_lo >= 0) acc -= in[u - half_lo];
    }
  }
  // Vertical box sums, normalised by the number of summed samples.
  field->assign(white.size(), 0.0f);
  for (int u = 0; u < W; ++u) {
    double acc = 0.0;
    for (int v = 0; v <= std::min(H - 1, half_hi); ++v)
      acc += rows[static_cast<std::size_t>(v) * W + u];
    const int nu = std::min(W - 1, u + half_hi) - std::max(0, u - half_lo) + 1;
    for (int v = 0; v < H; ++v) {
      const int nv = std::min(H - 1, v + half_hi) - std::max(0, v - half_lo) + 1;
      (*field)[static_cast<std::size_t>(v) * W + u] =
          static_cast<float>(acc / std::sqrt(double(nu) * nv));
      if (v + half_hi + 1 < H) acc += rows[static_cast<std::size_t>(v + half_hi + 1) * W + u];
      if (v - half_lo >= 0) acc -= rows[static_cast<std::size_t>(v - half_lo) * W + u];
    }
  }
}

}  // namespace

void applyStereoModel(const core::PinholeCamera& cam, std::uint64_t seed, bool quantize,
                      DepthImage* image) {
  const core::StereoDepthModel& st = cam.stereo;
  const int W = image->width, H = image->height;
  std::vector<float>& depth = image->depth;
  const bool labels = !image->labels.empty();
  const PixelNoise noise{splitmix64(seed * 0x9FB21C651E98DF25ull + 3)};
  // Channels of the per-pixel hashes.
  enum : std::uint64_t { kCorrelated = 1, kHole, kFlyPick, kFlyMix, kWhite };
  const double fb = cam.fx * st.baseline;  // px m: d = fb / z
  const double sigma_d = st.disparitySigma(cam.fx);
  const std::vector<float> clean = depth;

  std::vector<float> corr, holes;
  const double share = st.correlated_share;
  if (sigma_d > 0.0 && share > 0.0)
    correlatedField(noise, kCorrelated, W, H, std::max(1, int(std::lround(st.correlation_px))),
                    &corr);
  double hole_threshold = std::numeric_limits<double>::infinity();
  if (st.hole_fraction > 0.0) {
    correlatedField(noise, kHole, W, H, std::max(1, int(std::lround(st.hole_size_px))), &holes);
    // Upper (1 - f) quantile of the unit normal: the thresholded field covers a share f.
    const int k =
        std::clamp(int((1.0 - st.hole_fraction) * kNormalTableSize), 0, kNormalTableSize - 1);
    hole_threshold = normalTable()[k];
  }
  const double a_corr = std::sqrt(share), a_white = std::sqrt(1.0 - share);
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const std::size_t idx = static_cast<std::size_t>(v) * W + u;
      const double z0 = clean[idx];
      if (!(z0 > 0.0)) continue;
      double d = fb / z0;
      auto lose = [&]() {
        depth[idx] = 0.0f;
        if (labels) image->labels[idx] = 0;
      };
      if (!holes.empty() && holes[idx] > hole_threshold) {
        lose();
        continue;
      }
      // Flying pixel: the matching window straddles a depth edge and returns a disparity
      // between the two sides (4-neighbour with the largest step).
      if (st.flying_pixel_fraction > 0.0) {
        double best_jump = 0.0, zn_best = 0.0;
        const int nu[4] = {u - 1, u + 1, u, u};
        const int nv[4] = {v, v, v - 1, v + 1};
        for (int k = 0; k < 4; ++k) {
          if (nu[k] < 0 || nu[k] >= W || nv[k] < 0 || nv[k] >= H) continue;
          const double zn = clean[static_cast<std::size_t>(nv[k]) * W + nu[k]];
          if (!(zn > 0.0)) continue;
          const double jump = std::abs(zn - z0);
          if (jump > best_jump) {
            best_jump = jump;
            zn_best = zn;
          }
        }
        if (best_jump > st.edge_jump + 0.05 * std::min(z0, zn_best) &&
            noise.uniform(idx, kFlyPick) < st.flying_pixel_fraction) {
          const double t = noise.uniform(idx, kFlyMix);
          d += t * (fb / zn_best - d);
        }
      }
      if (sigma_d > 0.0) {
        double n = a_white * noise.gauss(idx, kWhite);
        if (!corr.empty()) n += a_corr * corr[idx];
        d += sigma_d * n;
      }
      if (st.disparity_step > 0.0) d = std::round(d / st.disparity_step) * st.disparity_step;
      if (!(d > 0.0)) {
        lose();
        continue;
      }
      double z = fb / d;
      if (quantize) z = std::round(z * cam.depth_scale) / cam.depth_scale;
      if (z < cam.min_range || z > cam.max_range) {
        lose();
        continue;
      }
      depth[idx] = static_cast<float>(z);
    }
  }
}

}  // namespace racer::sim
