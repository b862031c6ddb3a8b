// Prediction from a short look at a moving object, as the closed loop has it: the drone sees a
// gate for about 1.3 s on its approach (camera range ~10 m at ~8 m/s), at 30 Hz with dropped
// frames and range-dependent noise, from a prior map off by up to 2 m (uniform in a ball, as
// the simulator draws it), knowing only the published bounds (max speed, max excursion). The
// objects are those of the default track (G2 back-and-forth 2 m/s +-1.5 m, G4 sinusoid, G7
// circle, obstacles O1 / O2). Errors of the tracker's prediction 0.25 / 0.5 s ahead of every
// detection after the first 0.3 s of the look, pooled over seeded looks at random phases.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>
#include <vector>

#include "racer/core/random.h"
#include "racer/core/track.h"
#include "racer/estimation/motion_models.h"
#include "racer/estimation/motion_tracker.h"

namespace racer::estimation {
namespace {

constexpr double kRate = 30.0;                // Hz, depth frames
constexpr double kDropout = 0.1;              // probability that a frame has no detection
constexpr double kLook = 1.3;                 // s of detections per approach
constexpr double kSettle = 0.3;               // s of the look before errors are counted
constexpr double kRangeStart = 10.0;          // m, distance at the first detection
constexpr double kRangeEnd = 1.5;             // m, at the last
constexpr double kNoiseFloor = 0.02;          // m, detection noise at zero range (1 sigma)
constexpr double kNoisePerM = 0.008;          // m per m of range (1 sigma)
constexpr int kLooks = 60;                    // approaches per object
constexpr double kHorizons[2] = {0.25, 0.5};  // s ahead

struct Stats {
  double median[2] = {0, 0};
  double p95[2] = {0, 0};
};

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}

// prior_radius: the prior map's error (m, uniform in a ball); prior_std: the std the tracker is
// told (the gate's prior_uncertainty, as GateTracks passes it).
Stats shortLooks(const core::TimeFunctionPtr& truth, const Eigen::Vector3d& center, double period,
                 double prior_radius, double prior_std, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const core::MotionBound bound = core::sampleMotionBound(*truth, center);
  MotionTrackerOptions options;
  options.initial_motion_std = bound.max_excursion;
  options.initial_speed_std = bound.max_speed;
  options.bounds.max_speed = bound.max_speed;
  options.bounds.max_excursion = bound.max_excursion;
  std::vector<double> errors[2];
  for (int look = 0; look < kLooks; ++look) {
    Eigen::Vector3d dir = core::drawVector3(normal, rng);
    const Eigen::Vector3d prior =
        center + prior_radius * std::cbrt(uniform(rng)) * dir.normalized();
    const double t0 = 10.0 + period * uniform(rng);
    MotionTracker tracker(prior, prior_std, t0 - 0.5, options);
    for (int i = 0; i <= static_cast<int>(kLook * kRate); ++i) {
      const double t = t0 + i / kRate;
      if (uniform(rng) < kDropout) continue;
      const double range = kRangeStart + (kRangeEnd - kRangeStart) * (t - t0) / kLook;
      const double sigma = kNoiseFloor + kNoisePerM * range;
      PositionMeasurement m;
      m.t = t;
      m.position_world = truth->position(t) + sigma * core::drawVector3(normal, rng);
      m.covariance_world = Eigen::Matrix3d::Identity() * sigma * sigma;
      EXPECT_TRUE(tracker.update(m));
      if (t - t0 < kSettle) continue;
      const core::TimeFunctionPtr prediction = tracker.prediction();
      for (int h = 0; h < 2; ++h)
        errors[h].push_back(
            (prediction->position(t + kHorizons[h]) - truth->position(t + kHorizons[h])).norm());
    }
  }
  Stats s;
  for (int h = 0; h < 2; ++h) {
    s.median[h] = quantile(errors[h], 0.5);
    s.p95[h] = quantile(errors[h], 0.95);
  }
  return s;
}

// Tolerances (max_median, max_p95 per horizon): about 1.3 x the errors measured with the
// bound-saturation prior and the selection of consistent periodic fits that hold a turning
// point, 0.5 s ahead: G2 0.25 / 1.72 m, G4 0.23 / 0.63, G7 0.28 / 0.50, O1 0.10 / 1.22, O2
// 0.28 / 0.74; the bank without them had G2 0.57 / 1.72, G4 0.25 / 0.68, G7 0.23 / 0.44, O1
// 0.12 / 1.21, O2 0.36 / 1.00. G2's p95 stays: a turning point not yet seen cannot be known
// (the prior map's 2 m error leaves it anywhere in the range). G7 is a little worse.
struct Case {
  const char* name;
  std::function<core::TimeFunctionPtr(const Eigen::Vector3d&)> make;
  Eigen::Vector3d center;
  double period;                     // s
  double prior_radius;               // m
  double prior_std;                  // m
  double max_median[2], max_p95[2];  // m at 0.25 / 0.5 s
};

TEST(ShortWindow, DefaultTrackObjects) {
  const Eigen::Vector3d g2(21.6, 3.6, 2.2), g4(40.8, 21.6, 2.4), g7(4.8, 30.0, 2.4);
  const Eigen::Vector3d o1(15.6, 1.8, 2.1), o2(2.4, 24.0, 2.2);
  const Case cases[] = {
      {"G2 back-and-forth",
       [](const Eigen::Vector3d& c) {
         return std::make_shared<core::BackAndForthMotion>(
             c, Eigen::Vector3d(-0.37, 0.93, 0.0).normalized(), 1.5, 2.0, 0.0);
       },
       g2,
       3.0,
       2.0,
       2.0,
       {0.17, 0.34},
       {1.2, 2.0}},
      {"G4 sinusoid",
       [](const Eigen::Vector3d& c) {
         return std::make_shared<core::SinusoidMotion>(c, Eigen::Vector3d::UnitZ(), 0.8, 4.0, 0.0);
       },
       g4,
       4.0,
       2.0,
       2.0,
       {0.17, 0.30},
       {0.5, 0.85}},
      {"G7 circle",
       [](const Eigen::Vector3d& c) {
         return std::make_shared<core::CircleMotion>(c, Eigen::Vector3d(-0.6, -0.8, 0.0), 0.7, 5.0,
                                                     0.0);
       },
       g7,
       5.0,
       2.0,
       2.0,
       {0.19, 0.36},
       {0.37, 0.65}},
      {"O1 back-and-forth",
       [](const Eigen::Vector3d& c) {
         return std::make_shared<core::BackAndForthMotion>(c, Eigen::Vector3d::UnitY(), 3.0, 1.5,
                                                           0.0);
       },
       o1,
       8.0,
       0.1,
       0.05,
       {0.09, 0.13},
       {0.75, 1.5}},
      {"O2 sinusoid",
       [](const Eigen::Vector3d& c) {
         return std::make_shared<core::SinusoidMotion>(c, Eigen::Vector3d::UnitX(), 2.5, 5.0, 1.0);
       },
       o2,
       5.0,
       0.1,
       0.05,
       {0.17, 0.36},
       {0.48, 0.96}},
  };
  unsigned seed = 7;
  for (const Case& c : cases) {
    const Stats s =
        shortLooks(c.make(c.center), c.center, c.period, c.prior_radius, c.prior_std, seed++);
    std::printf("%-18s 0.25 s: median %.3f p95 %.3f | 0.5 s: median %.3f p95 %.3f m\n", c.name,
                s.median[0], s.p95[0], s.median[1], s.p95[1]);
    for (int h = 0; h < 2; ++h) {
      EXPECT_LE(s.median[h], c.max_median[h]) << c.name << " horizon " << kHorizons[h];
      EXPECT_LE(s.p95[h], c.max_p95[h]) << c.name << " horizon " << kHorizons[h];
    }
  }
}

// Identification from one short look holding a turning point: with the published bounds the
// back-and-forth fit recovers the period, amplitude and the centre along the axis (which the
// prior map had 1.5 m off along the axis) within tolerances set by the detection noise
// (5 cm at 3 m) over 0.4 s of travel on each side of the turning point.
TEST(ShortWindow, BackAndForthIdentifiedAtATurningPoint) {
  constexpr double kPeriodTolerance = 0.1;      // s (3 %)
  constexpr double kAmplitudeTolerance = 0.05;  // m
  constexpr double kCenterTolerance = 0.1;      // m along the axis
  const Eigen::Vector3d center(21.6, 3.6, 2.2),
      axis = Eigen::Vector3d(-0.37, 0.93, 0.0).normalized();
  const core::BackAndForthMotion truth(center, axis, 1.5, 2.0, 0.0);  // turning point at t = 0.75
  MotionTrackerOptions options;
  options.bounds.max_excursion = 1.5;
  options.bounds.max_speed = 2.0;
  options.initial_motion_std = 1.5;
  options.initial_speed_std = 2.0;
  MotionTracker tracker(center + 1.5 * axis, 2.0, 0.0, options);
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 0.05);
  for (double t = 0.35; t <= 1.15 + 1e-9; t += 1.0 / kRate) {
    PositionMeasurement m;
    m.t = t;
    m.position_world = truth.position(t) + core::drawVector3(normal, rng);
    m.covariance_world = Eigen::Matrix3d::Identity() * 0.05 * 0.05;
    ASSERT_TRUE(tracker.update(m));
  }
  ASSERT_EQ(tracker.selectedModel(), MotionModel::kBackAndForth);
  const auto& f = dynamic_cast<const PeriodicWindowFilter&>(tracker.selectedFilter());
  const PeriodicEstimate e = f.estimate();
  EXPECT_NEAR(e.period, 3.0, kPeriodTolerance);
  EXPECT_NEAR(e.amplitude, 1.5, kAmplitudeTolerance);
  EXPECT_NEAR(axis.dot(e.center - center), 0.0, kCenterTolerance);
  EXPECT_GT(std::abs(e.axis.dot(axis)), 0.99);
  // 0.5 s past the look (after the next 1 s of straight travel): the turning point and speed.
  EXPECT_LT((tracker.prediction()->position(1.65) - truth.position(1.65)).norm(),
            kCenterTolerance + 0.5 * kPeriodTolerance * 2.0);
}

}  // namespace
}  // namespace racer::estimation
