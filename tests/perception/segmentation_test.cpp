// FrameSegmenter on a rendered stereo-noise scene (ground, walls, poles, a ring): per-cell ray
// cosines, cluster bounding boxes, and the connected components against the depth-jump rule
// (every cluster is connected under the rule, no two rule-adjacent cluster cells are split).
#include "racer/perception/segmentation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "racer/sim/depth_camera.h"
#include "racer/sim/scenarios.h"

namespace racer::perception {
namespace {

constexpr float kRayCosTol = 1e-6f;  // float rounding of z / |p|

core::PinholeCamera stereoCamera() {
  core::PinholeCamera camera;
  camera.fx = camera.fy = 337.2;
  camera.min_range = 0.3;
  camera.body_T_camera = sim::forwardLookingBodyTCamera();
  camera.stereo.baseline = 0.05;
  camera.stereo.subpixel = 0.07;
  return camera;
}

/// Segments `scenes` realistic stereo frames and calls check(seg, options) on each.
template <typename Check>
void forScenes(int scenes, Check check) {
  const core::PinholeCamera camera = stereoCamera();
  std::mt19937 rng(77);
  SegmentationOptions options;
  options.noise_k = camera.stereo.sigmaK(camera.fx);
  FrameSegmenter segmenter(options);
  Segmentation seg;
  sim::DepthImage image;
  int done = 0;
  for (int i = 0; i < scenes; ++i) {
    sim::Scenario sc;
    if (!sim::makeScenario(sim::realisticScenarioOptions(core::GateShape::kRing), camera, &rng,
                           &sc))
      continue;
    sim::RenderOptions render;
    render.seed = 500 + i;
    sim::DepthCamera(camera, render).render(sc.scene(), sc.world_T_camera, &image);
    segmenter.segment({image.width, image.height, image.depth.data()}, camera,
                      Eigen::Vector3d(camera.body_T_camera.linear().transpose().col(2)), &seg);
    check(seg, options);
    ++done;
  }
  ASSERT_GE(done, scenes - 1);
}

TEST(Segmentation, RayCosineIsDepthOverRange) {
  forScenes(3, [](const Segmentation& seg, const SegmentationOptions&) {
    ASSERT_EQ(seg.ray_cos.size(), seg.points.size());
    int checked = 0;
    for (std::size_t i = 0; i < seg.points.size(); ++i) {
      const Eigen::Vector3f& p = seg.points[i];
      if (!(p.z() > 0.0f)) continue;
      EXPECT_NEAR(seg.ray_cos[i], p.z() / p.norm(), kRayCosTol);
      ++checked;
    }
    EXPECT_GT(checked, 1000);
  });
}

TEST(Segmentation, ClusterBoundsAreTight) {
  forScenes(3, [](const Segmentation& seg, const SegmentationOptions&) {
    ASSERT_FALSE(seg.clusters.empty());
    for (const Cluster& cl : seg.clusters) {
      Eigen::Vector2i lo(seg.grid_width, seg.grid_height), hi(-1, -1);
      for (int idx : cl.cells) {
        const Eigen::Vector2i g(idx % seg.grid_width, idx / seg.grid_width);
        lo = lo.cwiseMin(g);
        hi = hi.cwiseMax(g);
      }
      EXPECT_EQ(cl.grid_min, lo);
      EXPECT_EQ(cl.grid_max, hi);
    }
  });
}

TEST(Segmentation, ComponentsFollowTheDepthJumpRule) {
  forScenes(3, [](const Segmentation& seg, const SegmentationOptions& o) {
    const int gw = seg.grid_width, gh = seg.grid_height;
    auto jump = [&o](float z1, float z2) {
      const double z = std::min(z1, z2);
      return o.jump_abs + o.jump_rel * z + o.jump_sigmas * M_SQRT2 * o.sigma(z);
    };
    auto linked = [&](int a, int b) {
      return std::abs(seg.points[a].z() - seg.points[b].z()) <=
             jump(seg.points[a].z(), seg.points[b].z());
    };
    // No two linked 8-neighbours in different clusters.
    int pairs = 0;
    for (int j = 0; j < gh; ++j) {
      for (int i = 0; i < gw; ++i) {
        const int a = j * gw + i;
        if (seg.labels[a] < 0) continue;
        for (int dj = -1; dj <= 1; ++dj) {
          for (int di = -1; di <= 1; ++di) {
            const int ni = i + di, nj = j + dj;
            if ((di == 0 && dj == 0) || ni < 0 || nj < 0 || ni >= gw || nj >= gh) continue;
            const int b = nj * gw + ni;
            if (seg.labels[b] < 0 || !linked(a, b)) continue;
            EXPECT_EQ(seg.labels[a], seg.labels[b]) << "cells " << a << " and " << b;
            ++pairs;
          }
        }
      }
    }
    EXPECT_GT(pairs, 1000);
    // Each cluster is connected under the rule (breadth-first search within its cells).
    std::vector<char> seen(seg.points.size(), 0);
    for (std::size_t k = 0; k < seg.clusters.size(); ++k) {
      const Cluster& cl = seg.clusters[k];
      std::vector<int> queue{cl.cells.front()};
      seen[cl.cells.front()] = 1;
      for (std::size_t head = 0; head < queue.size(); ++head) {
        const int a = queue[head];
        const int i = a % gw, j = a / gw;
        for (int dj = -1; dj <= 1; ++dj) {
          for (int di = -1; di <= 1; ++di) {
            const int ni = i + di, nj = j + dj;
            if (ni < 0 || nj < 0 || ni >= gw || nj >= gh) continue;
            const int b = nj * gw + ni;
            if (seen[b] || seg.labels[b] != static_cast<int>(k) || !linked(a, b)) continue;
            seen[b] = 1;
            queue.push_back(b);
          }
        }
      }
      EXPECT_EQ(queue.size(), cl.cells.size()) << "cluster " << k;
    }
  });
}

/// Noise-free 640x480 frame of the stereo camera's intrinsics, every pixel without a return.
std::vector<float> emptyFrame(const core::PinholeCamera& camera) {
  return std::vector<float>(static_cast<std::size_t>(camera.width) * camera.height, 0.0f);
}

int countLabel(const Segmentation& seg, const std::vector<int>& cells, int label) {
  int n = 0;
  for (int idx : cells) n += label >= 0 ? seg.labels[idx] >= 0 : seg.labels[idx] == label;
  return n;
}

// A wall (fronto-parallel, 6 m, left half of the image) and, apart from it in the image, a
// 10 cm bar at the wall's depth, i.e. inside the wall plane's band (a gate's bar crossing the
// unbounded plane). The wall is removed as a plane; the bar is thinner than plane_min_width and
// not connected to the wall's solid region, so it stays for the components. Without the
// opening (plane_min_width = 0) the bar goes with the plane: the check can fail.
TEST(Segmentation, ThinStructuresInAPlaneBandStayForTheComponents) {
  const core::PinholeCamera camera = stereoCamera();
  constexpr double kZ = 6.0;
  std::vector<float> depth = emptyFrame(camera);
  const int bar_u0 = 450, bar_u1 = 456;  // 6 px = 0.107 m at 6 m
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u)
      if (u < 300 || (u >= bar_u0 && u < bar_u1)) depth[v * camera.width + u] = float(kZ);
  const DepthFrame frame{camera.width, camera.height, depth.data()};
  const Eigen::Vector3d up(0.0, -1.0, 0.0);
  for (const double width : {0.3, 0.0}) {
    SegmentationOptions options;
    options.plane_min_width = width;
    FrameSegmenter segmenter(options);
    Segmentation seg;
    segmenter.segment(frame, camera, up, &seg);
    std::vector<int> wall, bar;
    for (int gj = 0; gj < seg.grid_height; ++gj)
      for (int gi = 0; gi < seg.grid_width; ++gi) {
        const int u = gi * seg.stride;
        if (u + seg.stride <= 300) wall.push_back(gj * seg.grid_width + gi);
        if (u >= bar_u0 && u + seg.stride <= bar_u1) bar.push_back(gj * seg.grid_width + gi);
      }
    ASSERT_FALSE(bar.empty());
    SCOPED_TRACE(width);
    // The wall is one plane; only its solid region is kept, which here is all of it.
    EXPECT_EQ(countLabel(seg, wall, -4), static_cast<int>(wall.size()));
    if (width > 0.0) {
      EXPECT_EQ(countLabel(seg, bar, -4), 0);
      EXPECT_EQ(countLabel(seg, bar, 0), static_cast<int>(bar.size()));  // in clusters
    } else {
      EXPECT_EQ(countLabel(seg, bar, -4), static_cast<int>(bar.size()));
    }
  }
}

// Ground seen in the bottom 32 rows only (6.7 % of the frame, 2.1-2.4 m away) below a
// fronto-parallel surface at 2 m floating 27 cm above the ground (a gate filling the view).
// Three ground points come up in a 3-point RANSAC sample with probability ~0.07^3 per
// iteration; the hypotheses from the up prior find the plane. Noise-free depth: the plane must
// come out within kGroundAngleTol and kGroundHeightTol.
TEST(Segmentation, GroundInASmallPartOfTheFrameIsFound) {
  constexpr double kGroundAngleTol = 1.0 * M_PI / 180.0;  // rad; the cells' float rounding
  constexpr double kGroundHeightTol = 0.02;               // m
  const core::PinholeCamera camera = stereoCamera();
  constexpr double kHeight = 1.5, kFront = 2.0;
  constexpr int kGroundRows = 32;
  std::vector<float> depth = emptyFrame(camera);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      // Ray (x, y, 1) meets the ground y = kHeight at z = kHeight / y.
      const double y = (v - camera.cy) / camera.fy;
      depth[v * camera.width + u] = float(v >= camera.height - kGroundRows ? kHeight / y : kFront);
    }
  const DepthFrame frame{camera.width, camera.height, depth.data()};
  SegmentationOptions options;
  FrameSegmenter segmenter(options);
  Segmentation seg;
  segmenter.segment(frame, camera, Eigen::Vector3d(0.0, -1.0, 0.0), &seg);
  ASSERT_TRUE(seg.ground_found);
  EXPECT_LT(std::acos(std::min(1.0, seg.ground_plane.head<3>().dot(Eigen::Vector3d(0, -1, 0)))),
            kGroundAngleTol);
  EXPECT_NEAR(seg.ground_plane[3], kHeight, kGroundHeightTol);
  EXPECT_LT(seg.ground_support, 0.15);  // the scene is what it claims: little ground
}

}  // namespace
}  // namespace racer::perception
