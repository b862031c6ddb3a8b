// Depth renderer: exact z-depth of known geometry (ground plane, sphere, torus cross-section,
// box, cylinder, ellipsoid), range limits, noise statistics, dropouts, determinism.
#include "racer/sim/depth_camera.h"

#include <gtest/gtest.h>

#include <cmath>

#include "racer/sim/scenarios.h"

namespace racer::sim {
namespace {

constexpr double kExactTol = 1e-6;  // m, noise-free, unquantised rendering
constexpr double kNoiseK = 0.0015;  // 1/m
constexpr double kFloatTol = 2e-7;  // relative: depth is stored as float

RenderOptions exact() {
  RenderOptions o;
  o.noise_k = 0.0;
  o.quantize = false;
  return o;
}

core::PinholeCamera cameraWithIntegerCentre() {
  core::PinholeCamera c;
  c.cx = 320.0;
  c.cy = 240.0;
  c.max_range = 20.0;
  return c;
}

/// Camera at the world origin with OpenCV axes equal to the world axes (z forward).
Eigen::Isometry3d identityPose() { return Eigen::Isometry3d::Identity(); }

TEST(DepthCamera, GroundPlaneZDepthIsExact) {
  const core::PinholeCamera cam = cameraWithIntegerCentre();
  Scene scene;
  scene.ground = true;
  const double h = 1.5;
  // Level camera looking along world +x at height h.
  const Eigen::Isometry3d world_T_camera = lookAt({0, 0, h}, {1, 0, h});
  const DepthImage img = DepthCamera(cam, exact()).render(scene, world_T_camera);
  int checked = 0;
  for (int v = 0; v < cam.height; v += 7) {
    for (int u = 0; u < cam.width; u += 13) {
      const double down = (v - cam.cy) / cam.fy;  // camera y is world -z
      const double expected = down > 0 ? h / down : 0.0;
      if (expected > cam.max_range || (expected > 0 && expected < cam.min_range)) continue;
      EXPECT_NEAR(img.at(u, v), expected, kExactTol * std::max(1.0, expected)) << u << "," << v;
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(DepthCamera, SphereDepthMatchesQuadratic) {
  const core::PinholeCamera cam = cameraWithIntegerCentre();
  Scene scene;
  scene.ground = false;
  const Eigen::Vector3d c(0.3, -0.2, 5.0);
  const double r = 0.7;
  scene.spheres.push_back({c, r});
  const DepthImage img = DepthCamera(cam, exact()).render(scene, identityPose());
  int hits = 0;
  for (int v = 0; v < cam.height; v += 3) {
    for (int u = 0; u < cam.width; u += 3) {
      const Eigen::Vector3d d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      // |s d - c|^2 = r^2 -> smallest root s is the z-depth (d has unit z).
      const double a = d.squaredNorm(), b = -2.0 * d.dot(c), cc = c.squaredNorm() - r * r;
      const double disc = b * b - 4 * a * cc;
      const double expected = disc >= 0 ? (-b - std::sqrt(disc)) / (2 * a) : 0.0;
      if (disc >= 0 && disc < 1e-3) continue;  // skip grazing rays at the silhouette
      EXPECT_NEAR(img.at(u, v), expected, kExactTol);
      hits += expected > 0;
    }
  }
  EXPECT_GT(hits, 500);
  EXPECT_NEAR(img.at(static_cast<int>(cam.cx + cam.fx * c.x() / c.z()),
                     static_cast<int>(cam.cy + cam.fy * c.y() / c.z())),
              c.z() - r, 0.01);
}

TEST(DepthCamera, TorusCrossSectionIsExact) {
  // Torus facing the camera (axis = optical axis): in the row through the image centre the ray
  // (a z, 0, z) meets the tube cross-sections, circles of radius r about (+-R, D):
  // (a z -+ R)^2 + (z - D)^2 = r^2.
  const core::PinholeCamera cam = cameraWithIntegerCentre();
  const double R = 1.0, r = 0.05, D = 4.0;
  Scene scene;
  scene.ground = false;
  scene.tori.push_back({Eigen::Vector3d(0, 0, D), Eigen::Vector3d::UnitZ(), R, r});
  const DepthImage img = DepthCamera(cam, exact()).render(scene, identityPose());
  const int v = static_cast<int>(cam.cy);
  int hits = 0;
  for (int u = 0; u < cam.width; ++u) {
    const double a = (u - cam.cx) / cam.fx;
    double expected = 0.0;
    for (double side : {-1.0, 1.0}) {
      // (a^2 + 1) z^2 - 2 (a side R + D) z + R^2 + D^2 - r^2 = 0
      const double A = a * a + 1, B = -2 * (a * side * R + D), C = R * R + D * D - r * r;
      const double disc = B * B - 4 * A * C;
      if (disc < 0) continue;
      const double z = (-B - std::sqrt(disc)) / (2 * A);
      if (expected == 0.0 || z < expected) expected = z;
    }
    EXPECT_NEAR(img.at(u, v), expected, kFloatTol * expected) << "u=" << u;
    hits += expected > 0;
  }
  EXPECT_GE(hits, 8);  // both tube sections are a few pixels wide
  // Nothing inside the hole.
  EXPECT_EQ(img.at(static_cast<int>(cam.cx), v), 0.0f);
}

TEST(DepthCamera, TorusMatchesBruteForceMarchingObliqueView) {
  const core::PinholeCamera cam = cameraWithIntegerCentre();
  const TorusPrimitive torus{Eigen::Vector3d(0.2, 0.1, 5.0),
                             Eigen::Vector3d(0.6, 0.1, 0.8).normalized(), 1.2, 0.04};
  Scene scene;
  scene.ground = false;
  scene.tori.push_back(torus);
  const DepthImage img = DepthCamera(cam, exact()).render(scene, identityPose());
  auto f = [&](const Eigen::Vector3d& p) {  // torus implicit distance
    const Eigen::Vector3d q = p - torus.center;
    const double h = q.dot(torus.axis);
    const double rho = (q - h * torus.axis).norm();
    return std::hypot(rho - torus.major_radius, h) - torus.minor_radius;
  };
  int compared = 0;
  for (int v = 0; v < cam.height; v += 3) {
    for (int u = 0; u < cam.width; u += 3) {
      const Eigen::Vector3d d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
      if (img.at(u, v) == 0.0f && (u + v) % 2) continue;  // sample half of the misses
      // March in 0.5 mm steps of z, then bisect the first sign change.
      double z = 3.7, expected = 0.0;
      bool inside_prev = f(z * d) < 0;
      if (inside_prev) continue;
      for (; z < 6.3; z += 5e-4) {
        if (f((z + 5e-4) * d) < 0) {
          double lo = z, hi = z + 5e-4;
          for (int it = 0; it < 50; ++it) {
            const double mid = 0.5 * (lo + hi);
            (f(mid * d) < 0 ? hi : lo) = mid;
          }
          expected = hi;
          break;
        }
      }
      if (expected == 0.0 && img.at(u, v) == 0.0f) continue;
      // A grazing ray can be missed by the 0.5 mm march; only compare clear hits.
      if (expected == 0.0) continue;
      EXPECT_NEAR(img.at(u, v), expected, kFloatTol * expected + 1e-6) << u << "," << v;
      ++compared;
    }
  }
  EXPECT_GT(compared, 200);
}

TEST(DepthCamera, BoxCylinderEllipsoidCentreDepths) {
  const core::PinholeCamera cam = cameraWithIntegerCentre();
  const int u = static_cast<int>(cam.cx), v = static_cast<int>(cam.cy);
  {
    Scene s;
    s.ground = false;
    BoxPrimitive b;
    b.center = {0, 0, 3.0};
    b.half_extent = {0.4, 0.3, 0.2};
    s.boxes.push_back(b);
    EXPECT_NEAR(DepthCamera(cam, exact()).render(s, identityPose()).at(u, v), 2.8, kExactTol);
  }
  {
    Scene s;
    s.ground = false;
    CylinderPrimitive c;  // vertical in the image (camera -y is "up")
    c.base = {0, 1.0, 4.0};
    c.axis = -Eigen::Vector3d::UnitY();
    c.radius = 0.1;
    c.height = 2.0;
    s.cylinders.push_back(c);
    EXPECT_NEAR(DepthCamera(cam, exact()).render(s, identityPose()).at(u, v), 3.9, kExactTol);
    // End cap seen head-on.
    CylinderPrimitive cap;
    cap.base = {0, 0, 6.0};
    cap.axis = Eigen::Vector3d::UnitZ();
    cap.radius = 0.3;
    cap.height = 1.0;
    Scene s2;
    s2.ground = false;
    s2.cylinders.push_back(cap);
    EXPECT_NEAR(DepthCamera(cam, exact()).render(s2, identityPose()).at(u, v), 6.0, kExactTol);
  }
  {
    Scene s;
    s.ground = false;
    EllipsoidPrimitive e;
    e.center = {0, 0, 5.0};
    e.semi_axes = {0.3, 0.5, 0.8};  // z semi-axis 0.8 faces the camera
    s.ellipsoids.push_back(e);
    EXPECT_NEAR(DepthCamera(cam, exact()).render(s, identityPose()).at(u, v), 4.2, kExactTol);
  }
}

TEST(DepthCamera, OcclusionKeepsNearestSurface) {
  const core::PinholeCamera cam = cameraWithIntegerCentre();
  Scene s;
  s.ground = false;
  s.spheres.push_back({Eigen::Vector3d(0, 0, 6.0), 1.0});
  s.spheres.push_back({Eigen::Vector3d(0, 0, 3.0), 0.2});
  s.sphere_labels = {7, 8};
  RenderOptions o = exact();
  o.write_labels = true;
  const DepthImage img = DepthCamera(cam, o).render(s, identityPose());
  EXPECT_NEAR(img.at(320, 240), 2.8, kExactTol);
  EXPECT_EQ(img.labels[240 * cam.width + 320], 8);
  EXPECT_EQ(img.labels[240 * cam.width + 320 + 40], 7);
}

TEST(DepthCamera, RangeLimitsGiveZero) {
  core::PinholeCamera cam = cameraWithIntegerCentre();
  cam.min_range = 0.5;
  cam.max_range = 8.0;
  Scene far, near;
  far.ground = near.ground = false;
  far.spheres.push_back({Eigen::Vector3d(0, 0, 9.0), 0.5});   // front at 8.5 m
  near.spheres.push_back({Eigen::Vector3d(0, 0, 0.6), 0.3});  // front at 0.3 m
  near.spheres.push_back({Eigen::Vector3d(0, 0, 4.0), 2.0});  // hidden behind it
  EXPECT_EQ(DepthCamera(cam, exact()).render(far, identityPose()).at(320, 240), 0.0f);
  EXPECT_EQ(DepthCamera(cam, exact()).render(near, identityPose()).at(320, 240), 0.0f);
}

TEST(DepthCamera, NoiseStatisticsFollowKzSquared) {
  const core::PinholeCamera cam = cameraWithIntegerCentre();
  const double z = 4.0;
  Scene wall;
  wall.ground = false;
  BoxPrimitive b;
  b.center = {0, 0, z + 0.5};
  b.half_extent = {20, 20, 0.5};
  wall.boxes.push_back(b);
  RenderOptions o;
  o.noise_k = kNoiseK;
  o.quantize = false;
  o.seed = 42;
  const DepthImage img = DepthCamera(cam, o).render(wall, identityPose());
  double sum = 0, sum2 = 0;
  int n = 0;
  for (float d : img.depth) {
    if (d <= 0) continue;
    sum += d - z;
    sum2 += (d - z) * (d - z);
    ++n;
  }
  ASSERT_EQ(n, cam.width * cam.height);
  const double sigma = kNoiseK * z * z;  // 2.4 cm
  const double mean = sum / n, std = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 4.0 * sigma / std::sqrt(n));
  EXPECT_NEAR(std / sigma, 1.0, 0.02);
  // Quantisation to the PNG unit (1 mm).
  o.quantize = true;
  const DepthImage q = DepthCamera(cam, o).render(wall, identityPose());
  for (int i = 0; i < 1000; ++i) {
    const double units = q.depth[i * 97] * cam.depth_scale;
    EXPECT_NEAR(units, std::round(units), 1e-3);
  }
}

TEST(DepthCamera, DropoutsDeterminismAndThreads) {
  const core::PinholeCamera cam = cameraWithIntegerCentre();
  Scene s;
  s.ground = true;
  s.spheres.push_back({Eigen::Vector3d(3, 0, 1.5), 0.5});
  const Eigen::Isometry3d pose = lookAt({0, 0, 1.5}, {1, 0, 1.2});
  RenderOptions o;
  o.dropout_probability = 0.1;
  o.seed = 5;
  const DepthImage a = DepthCamera(cam, o).render(s, pose);
  o.threads = 1;
  const DepthImage b = DepthCamera(cam, o).render(s, pose);
  EXPECT_EQ(a.depth, b.depth);  // independent of the thread schedule
  o.seed = 6;
  const DepthImage c = DepthCamera(cam, o).render(s, pose);
  EXPECT_NE(a.depth, c.depth);
  RenderOptions clean = o;
  clean.dropout_probability = 0.0;
  const DepthImage full = DepthCamera(cam, clean).render(s, pose);
  int valid = 0, dropped = 0;
  for (std::size_t i = 0; i < full.depth.size(); ++i) {
    if (full.depth[i] <= 0) continue;
    ++valid;
    dropped += a.depth[i] == 0.0f;
  }
  ASSERT_GT(valid, 50000);
  EXPECT_NEAR(double(dropped) / valid, 0.1, 0.005);
}

TEST(DepthCamera, Uint16Conversion) {
  DepthImage img;
  img.width = 4;
  img.height = 1;
  img.depth = {0.0f, 1.2344f, 70.0f, -1.0f};
  const std::vector<std::uint16_t> u = toUint16(img, 1000.0);
  EXPECT_EQ(u, (std::vector<std::uint16_t>{0, 1234, 65535, 0}));
}

TEST(DepthCamera, CameraPoseHelpers) {
  core::PinholeCamera cam;
  cam.body_T_camera = forwardLookingBodyTCamera();
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  world_T_body.translation() = Eigen::Vector3d(1, 2, 3);
  const Eigen::Isometry3d world_T_camera = worldTCamera(world_T_body, cam);
  // Camera z (forward) is body x; camera y (down) is world -z.
  EXPECT_TRUE(world_T_camera.linear().col(2).isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE(world_T_camera.linear().col(1).isApprox(-Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE(lookAt({1, 2, 3}, {2, 2, 3}).isApprox(world_T_camera));
  RenderOptions bad;
  bad.dropout_probability = 1.0;
  std::string why;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("dropout"), std::string::npos);
}

}  // namespace
}  // namespace racer::sim
