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

// ---- Stereo model -------------------------------------------------------------------------

constexpr double kWallDepth = 4.0;  // m
constexpr double kStdTol = 0.10;    // relative error of a sample std over ~2e5 (correlated) px

core::PinholeCamera stereoCamera() {
  core::PinholeCamera c = cameraWithIntegerCentre();
  c.stereo.baseline = 0.05;
  c.stereo.subpixel = 0.07;
  return c;
}

/// A wall filling the image at z = kWallDepth (camera at the origin looking along +z).
Scene wallScene() {
  Scene scene;
  scene.ground = false;
  BoxPrimitive wall;
  wall.center = Eigen::Vector3d(0.0, 0.0, kWallDepth + 0.5);
  wall.half_extent = Eigen::Vector3d(20.0, 20.0, 0.5);
  scene.boxes.push_back(wall);
  return scene;
}

TEST(StereoModel, SigmaKFromBaselineFocalAndSubpixel) {
  const core::PinholeCamera cam = stereoCamera();
  // k = subpixel / (fx b) = 0.07 / (337 * 0.05).
  EXPECT_NEAR(cam.stereo.sigmaK(cam.fx), 0.07 / (337.0 * 0.05), 1e-12);
  core::PinholeCamera explicit_k = cam;
  explicit_k.stereo.noise_k = 0.005;
  EXPECT_DOUBLE_EQ(explicit_k.stereo.sigmaK(cam.fx), 0.005);
  EXPECT_NEAR(explicit_k.stereo.disparitySigma(cam.fx), 0.005 * 337.0 * 0.05, 1e-12);
  core::PinholeCamera off;
  EXPECT_FALSE(off.stereo.enabled());
  EXPECT_EQ(off.stereo.sigmaK(off.fx), 0.0);
  std::string why;
  EXPECT_TRUE(cam.isValid(&why)) << why;
  core::PinholeCamera bad = cam;
  bad.stereo.hole_fraction = 0.7;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("stereo.hole_fraction"), std::string::npos);
}

TEST(StereoModel, WallNoiseIsKzSquaredCorrelatedWithHoles) {
  core::PinholeCamera cam = stereoCamera();
  cam.stereo.flying_pixel_fraction = 0.0;  // no edges on the wall anyway
  RenderOptions o;
  o.quantize = false;
  o.seed = 5;
  const DepthImage img = DepthCamera(cam, o).render(wallScene(), identityPose());
  const int W = img.width, H = img.height;
  double sum = 0.0, sum2 = 0.0;
  int n = 0, holes = 0;
  for (float z : img.depth) {
    if (z <= 0.0f) {
      ++holes;
      continue;
    }
    sum += z - kWallDepth;
    sum2 += (z - kWallDepth) * (z - kWallDepth);
    ++n;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  const double expected = cam.stereo.sigmaK(cam.fx) * kWallDepth * kWallDepth;
  EXPECT_NEAR(sd, expected, kStdTol * expected);
  // Mean of fb / (d + e) is biased by ~ sigma^2 / z (second order), far below sigma here.
  EXPECT_LT(std::abs(mean), 0.1 * expected);
  const double hole_share = double(holes) / (W * H);
  const double kHoleTol = 0.015;  // blob-shaped holes: few independent blobs per frame
  EXPECT_NEAR(hole_share, cam.stereo.hole_fraction, kHoleTol);

  // Lag correlation of the depth error: the 4 px box gives 3/4 overlap at lag 1 (times the
  // correlated share 0.7, = 0.525) and none beyond 4 px.
  auto lagCorrelation = [&](int lag) {
    double sxy = 0.0;
    int m = 0;
    for (int v = 0; v < H; ++v)
      for (int u = 0; u + lag < W; ++u) {
        const float a = img.at(u, v), b = img.at(u + lag, v);
        if (a <= 0.0f || b <= 0.0f) continue;
        sxy += (a - kWallDepth - mean) * (b - kWallDepth - mean);
        ++m;
      }
    return sxy / m / (sd * sd);
  };
  const double kCorrTol = 0.06;
  EXPECT_NEAR(lagCorrelation(1), 0.7 * 0.75, kCorrTol);
  EXPECT_NEAR(lagCorrelation(8), 0.0, kCorrTol);
}

TEST(StereoModel, DisparityQuantisationLevels) {
  core::PinholeCamera cam = stereoCamera();
  cam.stereo.subpixel = 0.0;  // only quantisation
  cam.stereo.hole_fraction = 0.0;
  cam.stereo.disparity_step = 0.25;
  RenderOptions o;
  o.quantize = false;
  const DepthImage img = DepthCamera(cam, o).render(wallScene(), identityPose());
  // Every depth is fb / (j * step) for an integer j: the nearest level to fb / z_true.
  const double fb = cam.fx * cam.stereo.baseline;
  const double level = std::round(fb / kWallDepth / 0.25) * 0.25;
  for (float z : img.depth) ASSERT_NEAR(z, fb / level, 1e-5);
}

TEST(StereoModel, FlyingPixelsOnlyAtDepthEdges) {
  core::PinholeCamera cam = stereoCamera();
  cam.stereo.subpixel = 0.0;
  cam.stereo.disparity_step = 0.0;
  cam.stereo.hole_fraction = 0.0;
  cam.stereo.flying_pixel_fraction = 1.0;
  Scene scene = wallScene();
  BoxPrimitive plate;  // a plate 2 m in front of the wall
  plate.center = Eigen::Vector3d(0.0, 0.0, 2.0);
  plate.half_extent = Eigen::Vector3d(0.5, 0.5, 0.01);
  scene.boxes.push_back(plate);
  RenderOptions o;
  o.quantize = false;
  RenderOptions clean_o = o;
  clean_o.stereo_model = false;
  clean_o.noise_k = 0.0;
  const DepthImage img = DepthCamera(cam, o).render(scene, identityPose());
  const DepthImage clean = DepthCamera(cam, clean_o).render(scene, identityPose());
  int mixed = 0, mixed_away_from_edges = 0;
  for (int v = 1; v + 1 < img.height; ++v) {
    for (int u = 1; u + 1 < img.width; ++u) {
      if (std::abs(img.at(u, v) - clean.at(u, v)) < 1e-4) continue;
      ++mixed;
      const float z = img.at(u, v);
      EXPECT_GT(z, 1.98f);  // between the plate front and the wall
      EXPECT_LT(z, kWallDepth + 1e-3);
      bool edge = false;
      for (int d = -1; d <= 1; d += 2)
        edge |= std::abs(clean.at(u + d, v) - clean.at(u, v)) > 1.0f ||
                std::abs(clean.at(u, v + d) - clean.at(u, v)) > 1.0f;
      mixed_away_from_edges += !edge;
    }
  }
  // The plate's outline is ~4 x 168 px long at 2 m: both sides of it are edge pixels.
  EXPECT_GT(mixed, 600);
  EXPECT_EQ(mixed_away_from_edges, 0);
}

TEST(StereoModel, DeterministicPerSeedAndThreadCount) {
  const core::PinholeCamera cam = stereoCamera();
  RenderOptions a;
  a.seed = 9;
  a.threads = 1;
  RenderOptions b = a;
  b.threads = 2;
  RenderOptions c = a;
  c.seed = 10;
  const Scene scene = wallScene();
  const DepthImage ia = DepthCamera(cam, a).render(scene, identityPose());
  const DepthImage ib = DepthCamera(cam, b).render(scene, identityPose());
  const DepthImage ic = DepthCamera(cam, c).render(scene, identityPose());
  EXPECT_EQ(ia.depth, ib.depth);
  EXPECT_NE(ia.depth, ic.depth);
}

TEST(StereoModel, CameraWithoutStereoBlockRendersAsBefore) {
  const core::PinholeCamera plain = cameraWithIntegerCentre();
  core::PinholeCamera stereo_off = stereoCamera();
  RenderOptions o;
  o.seed = 3;
  o.stereo_model = false;  // the stereo camera rendered with the plain model
  const Scene scene = wallScene();
  EXPECT_EQ(DepthCamera(plain, o).render(scene, identityPose()).depth,
            DepthCamera(stereo_off, o).render(scene, identityPose()).depth);
}

}  // namespace
}  // namespace racer::sim
