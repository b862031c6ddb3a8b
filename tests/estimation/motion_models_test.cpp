// Explicit motion models of the tracker bank: analytic Jacobians against finite differences,
// covariance of the EKF predictions against the filters, identification of each motion model
// (period, phase, amplitude, axis / normal, centre) from noisy, gappy 30 Hz detections, and the
// prediction error (median / p95) 0.25 / 0.5 / 1.0 s ahead. Seeded noise, simulated time.
#include "racer/estimation/motion_models.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>
#include <vector>

#include "racer/core/random.h"
#include "racer/estimation/motion_tracker.h"
#include "racer/estimation/prediction.h"

namespace racer::estimation {
namespace {

constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kRate = 30.0;      // Hz, detection rate
constexpr double kNoiseStd = 0.05;  // m, per-axis detection noise (1 sigma)
constexpr double kDropout = 0.2;    // probability that a frame has no detection
constexpr double kGapEvery = 2.0;   // s: a gap without detections starts every this long
constexpr double kGapLength = 0.4;  // s (>= 0.3 s: the gate leaves the field of view)
constexpr double kPriorStd = 0.3;   // m, prior map error (offset drawn with it)
constexpr double kHorizons[3] = {0.25, 0.5, 1.0};  // s ahead

// Central differences, h = 1e-6 on O(1) parameters: truncation ~h^2 |f'''| ~ 1e-12, rounding
// ~1e-16 / h = 1e-10; 1e-7 leaves margin.
constexpr double kFdStep = 1e-6;
constexpr double kFdTolerance = 1e-7;

bool detected(double t, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (std::fmod(t, kGapEvery) > kGapEvery - kGapLength) return false;  // gap
  return u(*rng) >= kDropout;
}

PositionMeasurement noisy(const core::TimeFunction& truth, double t, std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, kNoiseStd);
  PositionMeasurement m;
  m.t = t;
  m.position_world = truth.position(t) + core::drawVector3(n, *rng);
  m.covariance_world = Eigen::Matrix3d::Identity() * kNoiseStd * kNoiseStd;
  return m;
}

const PeriodicWindowFilter* periodicFilter(const MotionTracker& tracker, MotionModel model) {
  for (int i = 0; i < tracker.numFilters(); ++i)
    if (tracker.filter(i).model() == model)
      return dynamic_cast<const PeriodicWindowFilter*>(&tracker.filter(i));
  return nullptr;
}

// ---------------------------------------------------------------------------------------------

TEST(TriangleWave, ValuesAndSlope) {
  constexpr double kTolerance = 1e-12;
  double slope = 0.0;
  EXPECT_NEAR(triangleWave(0.0, &slope), 0.0, kTolerance);
  EXPECT_NEAR(slope, 2.0 / M_PI, kTolerance);
  EXPECT_NEAR(triangleWave(0.5 * M_PI), 1.0, kTolerance);
  EXPECT_NEAR(triangleWave(M_PI, &slope), 0.0, kTolerance);
  EXPECT_NEAR(slope, -2.0 / M_PI, kTolerance);
  EXPECT_NEAR(triangleWave(1.5 * M_PI), -1.0, kTolerance);
  EXPECT_NEAR(triangleWave(-0.25 * M_PI), -0.5, kTolerance);
  // Matches core::BackAndForthMotion (tri of period 4 in (t + phase) v / A).
  const core::BackAndForthMotion truth(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 1.5, 2.0,
                                       0.4);
  const double omega = kTwoPi * 2.0 / (4.0 * 1.5);
  for (double t = 0.0; t < 5.0; t += 0.13)
    EXPECT_NEAR(truth.position(t).x(), 1.5 * triangleWave(omega * (t + 0.4)), 1e-9) << t;
}

TEST(PeriodicModels, JacobianMatchesFiniteDifferences) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (PeriodicShape shape :
       {PeriodicShape::kBackAndForth, PeriodicShape::kSinusoid, PeriodicShape::kCircle}) {
    for (int trial = 0; trial < 30; ++trial) {
      PeriodicParameters p;
      p.shape = shape;
      p.t_ref = 2.0 * u(rng);
      for (int i = 0; i < kPeriodicParameters; ++i) p.theta(i) = u(rng);
      const bool circle = shape == PeriodicShape::kCircle;
      p.theta(circle ? 4 : 6) = 1.0 + std::abs(u(rng)) * 3.0;  // omega > 0
      if (circle) {
        p.theta(3) = 0.5 + std::abs(u(rng));  // r > 0
        p.theta(6) = p.theta(7) = 0.0;        // the local orientation parameters at 0
        p.frame = Eigen::AngleAxisd(3.0 * u(rng), core::drawVector3(u, rng).normalized())
                      .toRotationMatrix();
      }
      const double t = p.t_ref + 2.0 * u(rng);
      if (shape == PeriodicShape::kBackAndForth) {
        // Away from the kinks of the triangle wave (s = pi/2 + k pi) by more than the step.
        const double s = p.theta(6) * (t - p.t_ref) + p.theta(7);
        if (std::abs(std::remainder(s - 0.5 * M_PI, M_PI)) < 1e-3) continue;
      }
      PeriodicJacobian J;
      Eigen::Vector3d velocity;
      periodicPosition(p, t, &J, &velocity);
      for (int j = 0; j < kPeriodicParameters; ++j) {
        PeriodicParameters plus = p, minus = p;
        plus.theta(j) += kFdStep;
        minus.theta(j) -= kFdStep;
        const Eigen::Vector3d column =
            (periodicPosition(plus, t) - periodicPosition(minus, t)) / (2.0 * kFdStep);
        EXPECT_LT((column - J.col(j)).norm(), kFdTolerance)
            << "shape " << static_cast<int>(shape) << " column " << j;
      }
      // Velocity = dp/dt.
      const Eigen::Vector3d dp_dt =
          (periodicPosition(p, t + kFdStep) - periodicPosition(p, t - kFdStep)) / (2.0 * kFdStep);
      EXPECT_LT((dp_dt - velocity).norm(), kFdTolerance);
    }
  }
}

// Residuals of the bound-saturation prior: values at a known point and the analytic Jacobian
// against central differences (the residuals are smooth away from A = 0).
TEST(PeriodicModels, BoundSaturationJacobianMatchesFiniteDifferences) {
  MotionBounds bounds;
  bounds.max_excursion = 1.5;
  bounds.max_speed = 2.0;
  constexpr double kRelativeStd = 0.05;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (PeriodicShape shape :
       {PeriodicShape::kBackAndForth, PeriodicShape::kSinusoid, PeriodicShape::kCircle}) {
    const bool circle = shape == PeriodicShape::kCircle;
    for (int trial = 0; trial < 20; ++trial) {
      PeriodicParameters p;
      p.shape = shape;
      for (int i = 0; i < kPeriodicParameters; ++i) p.theta(i) = u(rng);
      p.theta(circle ? 4 : 6) = 1.0 + std::abs(u(rng)) * 3.0;
      if (circle) p.theta(3) = 0.5 + std::abs(u(rng));
      Eigen::Matrix<double, 2, kPeriodicParameters> G;
      const Eigen::Vector2d r = boundSaturationResiduals(p, bounds, kRelativeStd, &G);
      for (int j = 0; j < kPeriodicParameters; ++j) {
        PeriodicParameters plus = p, minus = p;
        plus.theta(j) += kFdStep;
        minus.theta(j) -= kFdStep;
        const Eigen::Vector2d column =
            (boundSaturationResiduals(plus, bounds, kRelativeStd, nullptr) -
             boundSaturationResiduals(minus, bounds, kRelativeStd, nullptr)) /
            (2.0 * kFdStep);
        // Residuals are O(1 / relative_std) = O(20): the tolerance scales with them.
        EXPECT_LT((column - G.col(j)).norm(), 20.0 * kFdTolerance)
            << "shape " << static_cast<int>(shape) << " column " << j;
      }
      const double amplitude = circle ? p.theta(3) : p.theta.segment<3>(3).norm();
      const double k = shape == PeriodicShape::kBackAndForth ? 2.0 / M_PI : 1.0;
      const double omega = p.theta(circle ? 4 : 6);
      EXPECT_NEAR(r(0), (amplitude - 1.5) / (kRelativeStd * 1.5), 1e-12);
      EXPECT_NEAR(r(1), (k * amplitude * omega - 2.0) / (kRelativeStd * 2.0), 1e-12);
    }
  }
  // An unknown bound contributes nothing.
  PeriodicParameters p;
  p.theta(3) = 1.0;
  p.theta(6) = 1.0;
  Eigen::Matrix<double, 2, kPeriodicParameters> G;
  const Eigen::Vector2d r = boundSaturationResiduals(p, MotionBounds{}, kRelativeStd, &G);
  EXPECT_EQ(r.norm(), 0.0);
  EXPECT_EQ(G.norm(), 0.0);
}

// The closed-form covariances of the EKF predictions equal the filters' own propagation.
TEST(Predictions, CovarianceMatchesFilterPropagation) {
  constexpr double kTolerance = 1e-10;  // m^2, round-off of two equivalent formulas
  MotionTrackerOptions options;
  ConstantVelocityFilter cv(0.0, Eigen::Vector3d(1, 2, 3), 0.3, 1.0, 0.5);
  HarmonicFilter harmonic(0.0, Eigen::Vector3d(1, 2, 3), 0.3, 0.8, 2.0, 0.3, 3, options);
  StaticFilter stationary(0.0, Eigen::Vector3d(1, 2, 3), 0.3, 1e-3);
  std::mt19937 rng(2);
  const core::SinusoidMotion truth(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d::UnitY(), 0.8, 3.0,
                                   0.0);
  for (int i = 1; i <= 40; ++i) {
    const PositionMeasurement m = noisy(truth, i / kRate, &rng);
    for (KalmanMotionFilter* f :
         {static_cast<KalmanMotionFilter*>(&cv), static_cast<KalmanMotionFilter*>(&harmonic),
          static_cast<KalmanMotionFilter*>(&stationary)}) {
      f->predictTo(m.t);
      f->update(m.position_world, m.covariance_world);
    }
  }
  for (const KalmanMotionFilter* f : {static_cast<const KalmanMotionFilter*>(&cv),
                                      static_cast<const KalmanMotionFilter*>(&harmonic),
                                      static_cast<const KalmanMotionFilter*>(&stationary)}) {
    const UncertainPredictionPtr prediction = f->uncertainPrediction();
    for (double h : kHorizons) {
      Eigen::Vector3d mean;
      Eigen::Matrix3d cov;
      f->predictPosition(f->time() + h, &mean, &cov);
      EXPECT_LT((prediction->position(f->time() + h) - mean).norm(), kTolerance);
      // The harmonic prediction adds the omega random walk the EKF's one-step Q leaves out.
      const double tolerance = f->model() == MotionModel::kHarmonic ? 1e-6 : kTolerance;
      EXPECT_LT((prediction->positionCovariance(f->time() + h) - cov).norm(), tolerance)
          << toString(f->model()) << " " << h;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Identification from noisy, gappy detections through the whole bank.

struct Identification {
  MotionModel selected = MotionModel::kStatic;
  PeriodicEstimate estimate;
  int reversals = 0;
  std::vector<double> errors[3];  // m, per horizon, after the warm-up
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  return v[i];
}

// The explicit models of this file only (the harmonic EKFs off): their identification and
// prediction are what is tested here.
MotionTrackerOptions explicitModels() {
  MotionTrackerOptions options;
  options.enable_harmonic = false;
  return options;
}

Identification run(const core::TimeFunction& truth, MotionModel expected, double duration,
                   double warmup, unsigned seed,
                   const MotionTrackerOptions& options = explicitModels()) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> prior_noise(0.0, kPriorStd);
  const Eigen::Vector3d prior = truth.position(0.0) + core::drawVector3(prior_noise, rng);
  MotionTracker tracker(prior, kPriorStd, 0.0, options);
  Identification out;
  for (int i = 1; i <= static_cast<int>(duration * kRate); ++i) {
    const double t = i / kRate;
    if (!detected(t, &rng)) continue;
    EXPECT_TRUE(tracker.update(noisy(truth, t, &rng)));
    if (t < warmup || t + kHorizons[2] > duration) continue;
    const core::TimeFunctionPtr prediction = tracker.prediction();
    for (int h = 0; h < 3; ++h)
      out.errors[h].push_back(
          (prediction->position(t + kHorizons[h]) - truth.position(t + kHorizons[h])).norm());
  }
  out.selected = tracker.selectedModel();
  if (const PeriodicWindowFilter* f = periodicFilter(tracker, expected)) {
    out.estimate = f->estimate();
    out.reversals = f->numReversals();
  }
  return out;
}

// Phase error in seconds, modulo the period, between two phases of the same period.
double phaseError(double a, double b, double period) {
  return std::abs(std::remainder(a - b, period));
}

// Tolerances of the identification (10 s of detections, 5 cm noise, 20 % dropouts and a 0.4 s
// gap every 2 s: about 190 detections in the 8 s window). The Cramer-Rao bound of a sinusoid's
// frequency from N samples of noise sigma over a span T is std(omega) ~ sqrt(12) sigma /
// (A T sqrt(N)) ~ 0.002 rad/s here, of its amplitude sigma sqrt(2 / N) ~ 5 mm and of its phase
// sigma sqrt(2 / N) / A ~ 5 mrad (a few ms); the bounds below are about 5x those (seeds vary,
// the prior and the robust weights bias slightly), in the units of the track file.
constexpr double kPeriodRelTolerance = 0.01;  // 1 % of the period
constexpr double kAmplitudeTolerance = 0.03;  // m
// s: the phase is referred to t = 0 (the track file's convention), 10 s before the newest
// detection, so a period error dP / P shifts it by 10 s * dP / P: 0.1 s at the 1 % period
// tolerance (the predictions use the phase at the newest detection, tighter by that much).
constexpr double kPhaseTolerance = 0.1;
constexpr double kAxisAngleTolerance = 0.03;  // rad between fitted and true axis / normal
constexpr double kCenterTolerance = 0.03;     // m
constexpr double kDuration = 10.0;            // s of detections
constexpr double kWarmup = 6.0;               // s before prediction errors are counted
constexpr int kSeeds = 4;

void expectIdentified(const Identification& r, MotionModel expected, const Eigen::Vector3d& center,
                      Eigen::Vector3d axis, double amplitude, double period, double phase,
                      bool sign_free_axis) {
  EXPECT_EQ(r.selected, expected) << toString(r.selected);
  const PeriodicEstimate& e = r.estimate;
  EXPECT_NEAR(e.period, period, kPeriodRelTolerance * period);
  EXPECT_NEAR(e.amplitude, amplitude, kAmplitudeTolerance);
  EXPECT_LT((e.center - center).norm(), kCenterTolerance);
  axis.normalize();
  double est_phase = e.phase;
  if (sign_free_axis && e.axis.dot(axis) < 0.0) {
    // -axis w(s) = axis w(s + pi): the same motion with the other sign of the axis.
    est_phase += 0.5 * e.period;
    EXPECT_LT(std::acos(std::min(1.0, -e.axis.dot(axis))), kAxisAngleTolerance);
  } else {
    EXPECT_LT(std::acos(std::min(1.0, e.axis.dot(axis))), kAxisAngleTolerance);
  }
  EXPECT_LT(phaseError(est_phase, phase, period), kPhaseTolerance);
}

TEST(Identification, BackAndForth) {
  const Eigen::Vector3d c(21.6, 3.6, 2.2), axis(-0.37, 0.93, 0.0);
  const double amplitude = 1.5, speed = 2.0, phase = 0.4, period = 4.0 * amplitude / speed;
  const core::BackAndForthMotion truth(c, axis, amplitude, speed, phase);
  for (int s = 0; s < kSeeds; ++s) {
    const Identification r = run(truth, MotionModel::kBackAndForth, kDuration, kWarmup, 10 + s);
    SCOPED_TRACE(s);
    expectIdentified(r, MotionModel::kBackAndForth, c, axis, amplitude, period, phase, true);
    EXPECT_GT(r.reversals, 0);  // turning points were detected and re-locked on
  }
}

TEST(Identification, Sinusoid) {
  const Eigen::Vector3d c(40.8, 21.6, 2.4), axis(0.0, 0.3, 1.0);
  const double amplitude = 0.8, period = 4.0, phase = 1.1;
  const core::SinusoidMotion truth(c, axis, amplitude, period, phase);
  for (int s = 0; s < kSeeds; ++s) {
    const Identification r = run(truth, MotionModel::kSinusoid, kDuration, kWarmup, 20 + s);
    SCOPED_TRACE(s);
    expectIdentified(r, MotionModel::kSinusoid, c, axis, amplitude, period, phase, true);
  }
}

TEST(Identification, Circle) {
  const Eigen::Vector3d c(4.8, 30.0, 2.4), normal(-0.60, -0.80, 0.0);
  const double radius = 0.7, period = 5.0, phase = 0.7;
  const core::CircleMotion truth(c, normal, radius, period, phase);
  for (int s = 0; s < kSeeds; ++s) {
    const Identification r = run(truth, MotionModel::kCircle, kDuration, kWarmup, 30 + s);
    SCOPED_TRACE(s);
    expectIdentified(r, MotionModel::kCircle, c, normal, radius, period, phase, false);
  }
}

TEST(Identification, StaticAndConstantVelocity) {
  const core::StaticMotion still(Eigen::Vector3d(9.6, 0.0, 2.0));
  const core::LinearMotion linear(Eigen::Vector3d(9.6, 0.0, 2.0), Eigen::Vector3d(0.6, -0.4, 0.1),
                                  0.0);
  for (int s = 0; s < kSeeds; ++s) {
    EXPECT_EQ(run(still, MotionModel::kStatic, kDuration, kWarmup, 40 + s).selected,
              MotionModel::kStatic);
    EXPECT_EQ(run(linear, MotionModel::kConstantVelocity, kDuration, kWarmup, 50 + s).selected,
              MotionModel::kConstantVelocity);
  }
}

// ---------------------------------------------------------------------------------------------
// Prediction error, median and p95 over the seeds, after 6 s of detections.

struct ErrorCase {
  const char* name;
  std::function<core::TimeFunctionPtr()> make;
  MotionModel model;
  double max_median[3], max_p95[3];  // m at 0.25 / 0.5 / 1.0 s
};

// Bounds: a fitted periodic model's error is the parameter error propagated (a few cm: the
// amplitude and phase bounds above) and grows mildly with the horizon through the period
// error; p95 allows the frames right after a gap and the triangle's turning points.
const ErrorCase kErrorCases[] = {
    {"static",
     [] { return std::make_shared<core::StaticMotion>(Eigen::Vector3d(9.6, 0, 2)); },
     MotionModel::kStatic,
     {0.02, 0.02, 0.02},
     {0.04, 0.04, 0.04}},
    {"constant_velocity",
     [] {
       return std::make_shared<core::LinearMotion>(Eigen::Vector3d(9.6, 0, 2),
                                                   Eigen::Vector3d(0.6, -0.4, 0.1), 0.0);
     },
     MotionModel::kConstantVelocity,
     {0.04, 0.05, 0.08},
     {0.08, 0.10, 0.15}},
    {"back_and_forth",
     [] {
       return std::make_shared<core::BackAndForthMotion>(
           Eigen::Vector3d(21.6, 3.6, 2.2), Eigen::Vector3d(-0.37, 0.93, 0.0), 1.5, 2.0, 0.0);
     },
     MotionModel::kBackAndForth,
     {0.03, 0.03, 0.04},
     {0.08, 0.08, 0.10}},
    {"sinusoid",
     [] {
       return std::make_shared<core::SinusoidMotion>(Eigen::Vector3d(40.8, 21.6, 2.4),
                                                     Eigen::Vector3d::UnitZ(), 0.8, 4.0, 0.0);
     },
     MotionModel::kSinusoid,
     {0.03, 0.03, 0.04},
     {0.06, 0.06, 0.08}},
    {"circle",
     [] {
       return std::make_shared<core::CircleMotion>(Eigen::Vector3d(4.8, 30.0, 2.4),
                                                   Eigen::Vector3d(-0.6, -0.8, 0.0), 0.7, 5.0, 0.0);
     },
     MotionModel::kCircle,
     {0.03, 0.03, 0.04},
     {0.06, 0.06, 0.08}},
};

TEST(PredictionError, MedianAndP95AtHorizons) {
  std::printf(
      "| motion | median 0.25 s | median 0.5 s | median 1.0 s | p95 0.25 s | p95 0.5 s "
      "| p95 1.0 s |\n|---|---|---|---|---|---|---|\n");
  for (const ErrorCase& c : kErrorCases) {
    const core::TimeFunctionPtr truth = c.make();
    std::vector<double> errors[3];
    for (int s = 0; s < kSeeds; ++s) {
      const Identification r = run(*truth, c.model, kDuration, kWarmup, 60 + s);
      for (int h = 0; h < 3; ++h)
        errors[h].insert(errors[h].end(), r.errors[h].begin(), r.errors[h].end());
    }
    double median[3], p95[3];
    for (int h = 0; h < 3; ++h) {
      median[h] = percentile(errors[h], 0.5);
      p95[h] = percentile(errors[h], 0.95);
      EXPECT_LT(median[h], c.max_median[h]) << c.name << " " << kHorizons[h];
      EXPECT_LT(p95[h], c.max_p95[h]) << c.name << " " << kHorizons[h];
    }
    std::printf("| %s | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n", c.name, median[0], median[1],
                median[2], p95[0], p95[1], p95[2]);
  }
}

// ---------------------------------------------------------------------------------------------
// Short observations: an obstacle seen for a third of its period. The prediction's covariance
// must grow with the horizon and cover the truth (normalised error within the 99.7 % chi-square
// quantile of 3 dof, 14.16) in most of the predictions made.

TEST(ShortObservation, UncertaintyGrowsWithHorizonAndCoversTruth) {
  constexpr double kChiSquare997 = 14.16;
  constexpr double kMinCoverage = 0.9;  // fraction of (seed, horizon) predictions covered
  const core::SinusoidMotion truth(Eigen::Vector3d(2.4, 24.0, 2.2), Eigen::Vector3d::UnitX(), 2.5,
                                   5.0, 1.0);
  int covered = 0, total = 0;
  for (int s = 0; s < 8; ++s) {
    std::mt19937 rng(70 + s);
    MotionTracker tracker(Eigen::Vector3d(2.4, 24.0, 2.2), kPriorStd, 0.0, explicitModels());
    const double seen_for = 5.0 / 3.0;
    for (int i = 1; i <= static_cast<int>(seen_for * kRate); ++i)
      tracker.update(noisy(truth, i / kRate, &rng));
    const UncertainPredictionPtr p = tracker.uncertainPrediction();
    double previous_trace = 0.0;
    for (double h : kHorizons) {
      const double t = tracker.time() + h;
      const Eigen::Matrix3d cov = p->positionCovariance(t);
      EXPECT_GT(cov.trace(), previous_trace) << "seed " << s << " h " << h;
      previous_trace = cov.trace();
      const Eigen::Vector3d e = p->position(t) - truth.position(t);
      covered += e.dot(cov.ldlt().solve(e)) <= kChiSquare997;
      ++total;
    }
  }
  EXPECT_GE(covered, kMinCoverage * total) << covered << " / " << total;
}

// A turning point counts as seen only with detections close on both sides of it. A gate at
// 2 m/s between +-1.5 m turns at 0.75 s and 2.25 s; detected at 30 Hz over [0, 0.6] and
// [1.4, 2.0] s, its first turn falls in a 0.8 s gap (the fit may place it anywhere there), and
// is not seen; detected on over [2.0, 2.6] s, the second is.
TEST(TurningPoint, OneInAGapOfTheDetectionsIsNotSeen) {
  const Eigen::Vector3d center(10.0, 0.0, 2.0);
  const core::BackAndForthMotion truth(center, Eigen::Vector3d::UnitY(), 1.5, 2.0, 0.0);
  MotionTrackerOptions options = explicitModels();
  options.bounds.max_excursion = 1.5;
  options.bounds.max_speed = 2.0;
  std::mt19937 rng(11);
  MotionTracker tracker(center, kPriorStd, 0.0, options);
  auto detect = [&](double from, double to) {
    for (int i = static_cast<int>(std::lround(from * kRate));
         i <= static_cast<int>(std::lround(to * kRate)); ++i)
      tracker.update(noisy(truth, i / kRate, &rng));
  };
  detect(0.0, 0.6);
  detect(1.4, 2.0);
  const PeriodicWindowFilter* f = periodicFilter(tracker, MotionModel::kBackAndForth);
  ASSERT_NE(f, nullptr);
  ASSERT_TRUE(f->fitted());
  EXPECT_FALSE(f->turningPointObserved());
  detect(2.0 + 1.0 / kRate, 2.6);
  EXPECT_TRUE(f->turningPointObserved());
}

// Published bounds: the fitted amplitude never exceeds max_excursion and the implied speed
// never exceeds max_speed, even when only part of a back-and-forth leg has been seen.
TEST(Bounds, FitRespectsPublishedBounds) {
  constexpr double kTolerance = 1e-9;
  const core::BackAndForthMotion truth(Eigen::Vector3d(21.6, 3.6, 2.2),
                                       Eigen::Vector3d(-0.37, 0.93, 0.0), 1.5, 2.0, 0.0);
  MotionTrackerOptions options = explicitModels();
  options.bounds.max_excursion = 1.6;
  options.bounds.max_speed = 2.2;
  std::mt19937 rng(5);
  MotionTracker tracker(Eigen::Vector3d(21.6, 3.6, 2.2), kPriorStd, 0.0, options);
  for (int i = 1; i <= static_cast<int>(2.5 * kRate); ++i) {
    tracker.update(noisy(truth, i / kRate, &rng));
    const PeriodicWindowFilter* f = periodicFilter(tracker, MotionModel::kBackAndForth);
    ASSERT_NE(f, nullptr);
    if (!f->fitted()) continue;
    const PeriodicEstimate e = f->estimate();
    EXPECT_LE(e.amplitude, options.bounds.max_excursion + kTolerance);
    EXPECT_LE(4.0 * e.amplitude / e.period, options.bounds.max_speed + kTolerance);
  }
  MotionBounds invalid;
  invalid.max_speed = -1.0;
  std::string why;
  EXPECT_FALSE(invalid.isValid(&why));
  options.bounds = invalid;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("bounds.max_speed"), std::string::npos);
}

}  // namespace
}  // namespace racer::estimation
