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

}  // namespace
}  // namespace racer::perception
