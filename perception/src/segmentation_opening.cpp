// Morphological opening of a removed plane's inlier mask on the point grid (see
// SegmentationOptions::plane_min_width).
#include <algorithm>
#include <cmath>

#include "racer/perception/segmentation.h"

namespace racer::perception {
namespace {

/// Summed-area table of a 0/1 mask (Crow 1984): sum[(j + 1) (w + 1) + i + 1] holds the count
/// over cells [0, i] x [0, j].
template <typename Mask>
void summedArea(const Mask& mask, int w, int h, std::vector<int>* sum) {
  sum->assign(static_cast<std::size_t>(w + 1) * (h + 1), 0);
  for (int j = 0; j < h; ++j) {
    int row = 0;
    for (int i = 0; i < w; ++i) {
      row += mask[static_cast<std::size_t>(j) * w + i] != 0;
      (*sum)[(j + 1) * (w + 1) + i + 1] = (*sum)[j * (w + 1) + i + 1] + row;
    }
  }
}

/// Count over the box [i0, i1] x [j0, j1] (inclusive, inside the grid).
int boxCount(const std::vector<int>& sum, int w, int i0, int j0, int i1, int j1) {
  const int W = w + 1;
  return sum[(j1 + 1) * W + i1 + 1] - sum[j0 * W + i1 + 1] - sum[(j1 + 1) * W + i0] +
         sum[j0 * W + i0];
}

}  // namespace

void FrameSegmenter::openPlaneCells(const core::PinholeCamera& camera, Segmentation* out) {
  const double width = options_.plane_min_width;
  if (!(width > 0.0) || plane_cells_.empty()) return;
  const int gw = out->grid_width, gh = out->grid_height;
  const std::size_t n = static_cast<std::size_t>(gw) * gh;
  plane_mask_.assign(n, 0);
  for (int i : plane_cells_) plane_mask_[i] = 1;
  summedArea(plane_mask_, gw, gh, &mask_sum_);
  // Half-size of the box in cells: a solid region of plane_min_width metres spans
  // f w / (s z) cells at depth z; the box (2k + 1 cells) is at most that wide.
  const double scale = 0.5 * width * std::max(camera.fx, camera.fy) / options_.stride;
  constexpr int kMaxHalfBox = 24;  // cells; bounds the box at very short range
  open_k_.resize(n);
  // Erosion: a cell survives when its whole box (clipped to the grid: the image border does
  // not erode a wall cut by it) holds inliers only. plane_mask_ becomes 2 for survivors.
  for (int idx : plane_cells_) {
    const int gi = idx % gw, gj = idx / gw;
    const int k = std::clamp(int(scale / out->points[idx].z()), 1, kMaxHalfBox);
    open_k_[idx] = static_cast<short>(k);
    const int i0 = std::max(0, gi - k), i1 = std::min(gw - 1, gi + k);
    const int j0 = std::max(0, gj - k), j1 = std::min(gh - 1, gj + k);
    if (boxCount(mask_sum_, gw, i0, j0, i1, j1) == (i1 - i0 + 1) * (j1 - j0 + 1))
      plane_mask_[idx] = 2;
  }
  for (std::size_t i = 0; i < n; ++i) plane_mask_[i] = plane_mask_[i] == 2;
  summedArea(plane_mask_, gw, gh, &open_sum_);
  // Dilation restricted to the inliers: a cell is kept (mask 2) when a survivor lies within
  // its box; the others are thin (mask 1).
  for (int idx : plane_cells_) {
    const int gi = idx % gw, gj = idx / gw, k = open_k_[idx];
    const int i0 = std::max(0, gi - k), i1 = std::min(gw - 1, gi + k);
    const int j0 = std::max(0, gj - k), j1 = std::min(gh - 1, gj + k);
    plane_mask_[idx] = boxCount(open_sum_, gw, i0, j0, i1, j1) > 0 ? 2 : 1;
  }
  // Thin parts touching the solid region (8-neighbours) are the wall's own narrow strips
  // (between occluders, along its edges) and stay with the plane, so they do not join what
  // stands in front; only thin components apart from it are released (mask 0).
  for (int seed : plane_cells_) {
    if (plane_mask_[seed] != 1) continue;
    queue_.clear();
    queue_.push_back(seed);
    plane_mask_[seed] = 3;  // visited
    bool touches = false;
    for (std::size_t q = 0; q < queue_.size(); ++q) {
      const int idx = queue_[q], gi = idx % gw, gj = idx / gw;
      for (int dj = -1; dj <= 1; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          const int i = gi + di, j = gj + dj;
          if (i < 0 || j < 0 || i >= gw || j >= gh) continue;
          unsigned char& m = plane_mask_[j * gw + i];
          if (m == 2) touches = true;
          if (m == 1) {
            m = 3;
            queue_.push_back(j * gw + i);
          }
        }
      }
    }
    const unsigned char mark = touches ? 2 : 0;
    for (int idx : queue_) plane_mask_[idx] = mark;
  }
  std::size_t kept = 0;
  for (int idx : plane_cells_)
    if (plane_mask_[idx] == 2) plane_cells_[kept++] = idx;
  plane_cells_.resize(kept);
}

}  // namespace racer::perception
