// Gate detection on stereo-noise scenes (the camera's stereo model: sigma = k z^2 with
// k = 0.0042 1/m, correlated disparity noise, flying pixels, holes, disparity quantisation):
// rings and rectangles at 2-7 m, <= 60 deg, tubes 4-12 cm, roll +-20 deg, a pole in front of
// half of the gates, walls behind and beside, clutter, gates cut by the border (>= 60 % of the
// outline visible); rings standing on the ground. Each case runs with and without the pose.
// Prints one table (recall, precision, centre error median / p95, normal error, tube radius,
// time) and the NEES table of center_covariance; asserts the tolerances below.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "racer/perception/gate_detector.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/scenarios.h"

namespace racer {
namespace {

constexpr double kMatchRadiusShare = 0.5;  // detection matches truth within 0.5 R
constexpr int kScenes = 40;                // per case (each case runs in ~1-2 s)

core::PinholeCamera stereoCamera() {
  core::PinholeCamera camera;  // 640x480, fx = fy = 337 (~87 deg HFOV), as the D435 file
  camera.fx = camera.fy = 337.2;
  camera.min_range = 0.3;
  camera.body_T_camera = sim::forwardLookingBodyTCamera();
  camera.stereo.baseline = 0.05;  // config/cameras/d435_stereo_640x480.yaml
  camera.stereo.subpixel = 0.07;
  return camera;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}
double median(const std::vector<double>& v) { return percentile(v, 0.5); }

struct CaseResult {
  int truths = 0, detections = 0, matched = 0;
  std::vector<double> center, normal_deg, tube, nees, ms;
  double recall() const { return truths ? double(matched) / truths : 1.0; }
  double precision() const { return detections ? double(matched) / detections : 1.0; }
};

CaseResult runCase(const sim::ScenarioOptions& options, bool with_pose, std::uint32_t seed) {
  const core::PinholeCamera camera = stereoCamera();
  perception::GateDetector detector;
  std::mt19937 rng(seed);
  CaseResult r;
  sim::DepthImage image;
  for (int i = 0; i < kScenes; ++i) {
    sim::Scenario sc;
    if (!sim::makeScenario(options, camera, &rng, &sc)) continue;
    sim::RenderOptions render;
    render.seed = seed * 7919u + i;
    sim::DepthCamera(camera, render).render(sc.scene(), sc.world_T_camera, &image);
    const perception::DepthFrame frame{image.width, image.height, image.depth.data()};
    // With the pose: its gravity prior; results stay in the camera frame either way.
    const Eigen::Vector3d up_camera = perception::upInCamera(sc.world_T_camera);
    const perception::FrameDetections det =
        detector.detect(frame, camera, with_pose ? &up_camera : nullptr);
    EXPECT_TRUE(det.summary.ok()) << det.summary.message;
    r.ms.push_back(det.summary.timings.total_ms);
    ++r.truths;
    r.detections += static_cast<int>(det.gates.size());
    const double true_radius =
        sc.gate.shape == core::GateShape::kRing ? sc.gate.radius : sc.gate.openingRadius();
    int best = -1;
    double best_dist = kMatchRadiusShare * true_radius;
    const std::vector<perception::GateDetection>& gates = det.gates;
    for (std::size_t k = 0; k < gates.size(); ++k) {
      const double d = (gates[k].center - sc.center_camera).norm();
      if (d < best_dist) {
        best_dist = d;
        best = static_cast<int>(k);
      }
    }
    if (best < 0) continue;
    const perception::GateDetection& g = gates[best];
    ++r.matched;
    r.center.push_back(best_dist);
    r.normal_deg.push_back(
        std::acos(std::clamp(std::abs(g.normal.dot(sc.normal_camera)), 0.0, 1.0)) * 180.0 / M_PI);
    if (g.shape == core::GateShape::kRing)
      r.tube.push_back(std::abs(g.tube_radius - 0.5 * sc.gate.thickness));
    const Eigen::Vector3d e = g.center - sc.center_camera;
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(g.center_covariance);
    if (ldlt.info() == Eigen::Success && g.center_covariance.determinant() > 0.0)
      r.nees.push_back(e.dot(ldlt.solve(e)));
  }
  return r;
}

void printHeader() {
  std::printf(
      "\n| case                         | pose | n   | recall | prec. | c med cm | c p95 cm | "
      "n med deg | tube err med mm | ms med | ms p95 |\n");
}
void printRow(const std::string& label, bool pose, const CaseResult& r) {
  std::printf(
      "| %-28s | %-4s | %3d | %6.3f | %5.3f | %8.2f | %8.2f | %9.2f | %15.1f | %6.2f | %6.2f |\n",
      label.c_str(), pose ? "yes" : "no", r.truths, r.recall(), r.precision(),
      100.0 * median(r.center), 100.0 * percentile(r.center, 0.95), median(r.normal_deg),
      1000.0 * median(r.tube), median(r.ms), percentile(r.ms, 0.95));
}

double mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? NAN : s / v.size();
}

void printNees(const std::string& label, bool pose, const CaseResult& r) {
  const double kChi2Dof3P95 = 7.815;  // 95 % quantile of chi-square with 3 dof
  int inside = 0;
  for (double x : r.nees) inside += x <= kChi2Dof3P95;
  std::printf("| %-28s | %-4s | %3zu | %8.2f | %8.2f | %13.3f |\n", label.c_str(),
              pose ? "yes" : "no", r.nees.size(), mean(r.nees), median(r.nees),
              r.nees.empty() ? NAN : double(inside) / r.nees.size());
}

struct Tolerances {
  double min_recall, min_precision, max_center_median, max_center_p95, max_normal_median_deg;
  bool check_nees;  ///< mean NEES of center_covariance in [kMinMeanNees, kMaxMeanNees]
};
// Calibrated 3-dof covariance: mean NEES 3; accepted within [0.5, 2] x 3 (issue 13).
constexpr double kMinMeanNees = 1.5;
constexpr double kMaxMeanNees = 6.0;
// Asserted tolerances: what the detector achieves on these scenes today (rings 0.925 recall,
// rings on the ground 0.925-0.95, rectangles 0.875; precision 1.0; ring centres 1.0-1.4 cm
// median, 3.1-5.9 cm p95; rectangle centres 2.3-2.4 cm median, 5.4-5.6 cm p95), with margin
// for the sampling of 40 scenes (one miss = 0.025 recall, one false detection ~0.03
// precision): two misses, one false detection. The targets of the detection issue are
// stricter (recall 0.97, precision 0.99): see the table printed by the test. NEES (mean
// 2.4-5.7 today) is asserted for every family.
constexpr Tolerances kRingTolerances{0.875, 0.97, 0.02, 0.06, 2.0, true};
constexpr Tolerances kRectangleTolerances{0.825, 0.96, 0.03, 0.07, 2.0, true};
constexpr Tolerances kGroundTolerances{0.875, 0.97, 0.02, 0.06, 2.0, true};

/// Runs one scene family with and without the pose, prints its rows of the accuracy and NEES
/// tables, and asserts the tolerances on both runs.
void runAndCheck(const std::string& label, const sim::ScenarioOptions& options, std::uint32_t seed,
                 const Tolerances& tol) {
  const CaseResult with_pose = runCase(options, true, seed);
  const CaseResult without_pose = runCase(options, false, seed);
  printHeader();
  printRow(label, true, with_pose);
  printRow(label, false, without_pose);
  std::printf("NEES of center_covariance (3 dof: mean 3 when calibrated)\n");
  std::printf(
      "| case                         | pose | n   | mean     | median   | share <= 7.81 |\n");
  printNees(label, true, with_pose);
  printNees(label, false, without_pose);
  for (const CaseResult* r : {&with_pose, &without_pose}) {
    SCOPED_TRACE(label + (r == &with_pose ? " with pose" : " without pose"));
    ASSERT_GE(r->truths, kScenes * 9 / 10);
    EXPECT_GE(r->recall(), tol.min_recall);
    EXPECT_GE(r->precision(), tol.min_precision);
    EXPECT_LE(median(r->center), tol.max_center_median);
    EXPECT_LE(percentile(r->center, 0.95), tol.max_center_p95);
    EXPECT_LE(median(r->normal_deg), tol.max_normal_median_deg);
    if (tol.check_nees) {
      EXPECT_GE(mean(r->nees), kMinMeanNees);
      EXPECT_LE(mean(r->nees), kMaxMeanNees);
    }
  }
}

TEST(StereoAccuracy, RingsRealisticScenes) {
  runAndCheck("rings (realistic)", sim::realisticScenarioOptions(core::GateShape::kRing), 31,
              kRingTolerances);
}

TEST(StereoAccuracy, RectanglesRealisticScenes) {
  runAndCheck("rectangles (realistic)", sim::realisticScenarioOptions(core::GateShape::kRectangle),
              32, kRectangleTolerances);
}

TEST(StereoAccuracy, RingsStandingOnTheGround) {
  sim::ScenarioOptions ground = sim::realisticScenarioOptions(core::GateShape::kRing);
  ground.min_clearance = 0.0;  // lowest point 0-20 cm above the ground
  ground.max_clearance = 0.2;
  runAndCheck("rings on the ground (0-20 cm)", ground, 33, kGroundTolerances);
}

}  // namespace
}  // namespace racer
