// Accuracy of the ring / rectangle gate detector on seeded synthetic scenes rendered by
// racer::sim (ground, poles, spheres, depth noise sigma = k z^2 with k = 0.0015, dropouts).
// Prints accuracy tables by distance and view angle; asserts the acceptance numbers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <vector>

#include "racer/perception/gate_detector.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/scenarios.h"

namespace racer {
namespace {

constexpr double kNoiseK = 0.0015;         // 1/m, sigma(z) = k z^2
constexpr double kDropout = 0.005;         // per pixel
constexpr double kMatchRadiusShare = 0.5;  // detection matches truth within 0.5 R
// Acceptance (issue 4): rings 0.5-1.5 m, 2-8 m, <= 50 deg, ground + clutter.
constexpr double kMinRecall = 0.98;
constexpr double kMinPrecision = 0.99;
constexpr double kMaxCenterMedian = 0.03;  // m
constexpr double kMaxCenterP95 = 0.08;     // m
constexpr double kMaxNormalMedianDeg = 3.0;
constexpr double kMaxRadiusMedian = 0.03;  // m
// Beyond the acceptance box (reported, looser).
constexpr double kMinFarRecall = 0.9;
constexpr double kMinSteepRecall = 0.9;
// Rectangles (0.1 m bars, plane + frame fit on the stride-2 grid).
constexpr double kMinRectRecall = 0.95;
constexpr double kMaxRectCenterMedian = 0.05;   // m
constexpr double kMaxRectOpeningMedian = 0.05;  // m, half the smaller opening side

core::PinholeCamera testCamera() {
  core::PinholeCamera camera;  // 640x480, fx = fy = 337 (~87 deg HFOV)
  camera.body_T_camera = sim::forwardLookingBodyTCamera();
  return camera;
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

struct Errors {
  int truths = 0, detections = 0, matched = 0, false_positives = 0;
  std::vector<double> center, normal_deg, radius;
  void add(const Errors& o) {
    truths += o.truths;
    detections += o.detections;
    matched += o.matched;
    false_positives += o.false_positives;
    center.insert(center.end(), o.center.begin(), o.center.end());
    normal_deg.insert(normal_deg.end(), o.normal_deg.begin(), o.normal_deg.end());
    radius.insert(radius.end(), o.radius.begin(), o.radius.end());
  }
  double recall() const { return truths ? double(matched) / truths : 1.0; }
  double precision() const { return detections ? double(matched) / detections : 1.0; }
};

/// Scores one frame against one ground-truth gate.
Errors score(const perception::FrameDetections& det, const sim::Scenario& sc) {
  Errors e;
  e.truths = 1;
  e.detections = static_cast<int>(det.gates.size());
  const double true_radius =
      sc.gate.shape == core::GateShape::kRing ? sc.gate.radius : sc.gate.openingRadius();
  int best = -1;
  double best_dist = kMatchRadiusShare * true_radius;
  for (std::size_t i = 0; i < det.gates.size(); ++i) {
    const double d = (det.gates[i].center - sc.center_camera).norm();
    if (d < best_dist) {
      best_dist = d;
      best = static_cast<int>(i);
    }
  }
  if (best >= 0) {
    const perception::GateDetection& g = det.gates[best];
    e.matched = 1;
    e.center.push_back(best_dist);
    e.normal_deg.push_back(std::acos(std::clamp(g.normal.dot(sc.normal_camera), -1.0, 1.0)) *
                           180.0 / M_PI);
    e.radius.push_back(std::abs(g.radius - true_radius));
  }
  e.false_positives = e.detections - e.matched;
  return e;
}

struct SceneRun {
  std::map<int, Errors> by_distance, by_angle;  // bins of 1 m and 10 deg
  Errors all;
  std::vector<double> ms;
};

SceneRun runScenes(const sim::ScenarioOptions& options, int scenes, std::uint32_t seed) {
  const core::PinholeCamera camera = testCamera();
  sim::RenderOptions render;
  render.noise_k = kNoiseK;
  render.dropout_probability = kDropout;
  const sim::DepthCamera renderer(camera, render);
  perception::GateDetector detector;
  std::mt19937 rng(seed);
  SceneRun run;
  sim::DepthImage image;
  for (int i = 0; i < scenes; ++i) {
    sim::Scenario sc;
    if (!sim::makeScenario(options, camera, &rng, &sc)) continue;
    sim::RenderOptions r = render;
    r.seed = seed * 7919u + i;
    sim::DepthCamera(camera, r).render(sc.world.scene(0.0), sc.world_T_camera, &image);
    const perception::DepthFrame frame{image.width, image.height, image.depth.data()};
    const perception::FrameDetections det = detector.detect(frame, camera);
    EXPECT_TRUE(det.summary.ok()) << det.summary.message;
    run.ms.push_back(det.summary.timings.total_ms);
    const Errors e = score(det, sc);
    run.all.add(e);
    run.by_distance[static_cast<int>(std::floor(sc.distance))].add(e);
    run.by_angle[std::min(5, static_cast<int>(sc.angle_deg / 10.0))].add(e);
  }
  (void)renderer;
  return run;
}

void printRow(const char* label, const Errors& e) {
  std::printf("| %-10s | %4d | %5.3f | %5.3f | %6.2f | %6.2f | %5.2f | %6.2f |\n", label, e.truths,
              e.recall(), e.precision(), 100.0 * median(e.center),
              100.0 * percentile(e.center, 0.95), median(e.normal_deg), 100.0 * median(e.radius));
}

void printTables(const char* title, const SceneRun& run) {
  std::printf("\n%s\n", title);
  std::printf(
      "| bin        | n    | recall| prec. | c med cm | c p95 cm | n med deg | r med cm |\n");
  for (const auto& [d, e] : run.by_distance) {
    char label[32];
    std::snprintf(label, sizeof label, "%d-%d m", d, d + 1);
    printRow(label, e);
  }
  for (const auto& [a, e] : run.by_angle) {
    char label[32];
    std::snprintf(label, sizeof label, "%d-%d deg", 10 * a, 10 * a + 10);
    printRow(label, e);
  }
  printRow("all", run.all);
  std::printf("detector ms: median %.2f p95 %.2f\n", median(run.ms), percentile(run.ms, 0.95));
}

TEST(GateAccuracy, RingsFullyInView2to8mUpTo50Deg) {
  sim::ScenarioOptions options;  // rings 0.5-1.5 m, 5 cm tube, 2-8 m, 0-50 deg, clutter
  const SceneRun run = runScenes(options, 150, 11);
  printTables("rings 0.5-1.5 m, 2-8 m, 0-50 deg, ground + 3 poles + 2 spheres", run);
  ASSERT_GE(run.all.truths, 140);
  EXPECT_GE(run.all.recall(), kMinRecall);
  EXPECT_GE(run.all.precision(), kMinPrecision);
  EXPECT_LE(median(run.all.center), kMaxCenterMedian);
  EXPECT_LE(percentile(run.all.center, 0.95), kMaxCenterP95);
  EXPECT_LE(median(run.all.normal_deg), kMaxNormalMedianDeg);
  EXPECT_LE(median(run.all.radius), kMaxRadiusMedian);
}

TEST(GateAccuracy, RingsBeyondSpecReportedAndStillPrecise) {
  // 8-10 m and 50-60 deg are outside the acceptance box: report the table, require no false
  // gates and that most rings are still found.
  sim::ScenarioOptions far;
  far.min_distance = 8.0;
  far.max_distance = 9.7;
  const SceneRun run_far = runScenes(far, 40, 12);
  printTables("rings 8-10 m, 0-50 deg (beyond spec)", run_far);
  sim::ScenarioOptions steep;
  steep.min_angle_deg = 50.0;
  steep.max_angle_deg = 60.0;
  const SceneRun run_steep = runScenes(steep, 40, 13);
  printTables("rings 2-8 m, 50-60 deg (beyond spec)", run_steep);
  EXPECT_GE(run_far.all.precision(), kMinPrecision);
  EXPECT_GE(run_steep.all.precision(), kMinPrecision);
  EXPECT_GE(run_far.all.recall(), kMinFarRecall);
  EXPECT_GE(run_steep.all.recall(), kMinSteepRecall);
  EXPECT_LE(median(run_far.all.center), kMaxCenterP95);
  EXPECT_LE(median(run_steep.all.center), kMaxCenterMedian);
}

TEST(GateAccuracy, RectanglesFullyInView) {
  sim::ScenarioOptions options;
  options.shape = core::GateShape::kRectangle;  // 0.8-2.4 m openings, 0.1 m bars
  const SceneRun run = runScenes(options, 60, 14);
  printTables("rectangles 0.8-2.4 m, 10 cm bars, 2-8 m, 0-50 deg, ground + clutter", run);
  ASSERT_GE(run.all.truths, 55);
  EXPECT_GE(run.all.recall(), kMinRectRecall);
  EXPECT_GE(run.all.precision(), kMinPrecision);
  EXPECT_LE(median(run.all.center), kMaxRectCenterMedian);
  EXPECT_LE(median(run.all.normal_deg), kMaxNormalMedianDeg);
  EXPECT_LE(median(run.all.radius), kMaxRectOpeningMedian);
}

}  // namespace
}  // namespace racer
