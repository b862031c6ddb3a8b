#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "racer/core/random.h"
#include "racer/estimation/motion_tracker.h"
#include "racer/estimation/prediction.h"

namespace racer::estimation {
namespace {

// Central differences, h = 1e-6 on O(1) states: truncation ~h^2 |f'''| ~ 1e-12, rounding
// ~1e-16 / h = 1e-10; 1e-7 leaves margin.
constexpr double kFdStep = 1e-6;
constexpr double kFdTolerance = 1e-7;

TEST(HarmonicFilter, TransitionJacobianMatchesFiniteDifferences) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  for (int num_harmonics : {1, 3, 5}) {
    const int n = HarmonicFilter::stateSize(num_harmonics);
    for (int trial = 0; trial < 20; ++trial) {
      Eigen::VectorXd x(n);
      for (int i = 0; i < n; ++i) x(i) = u(rng);
      x(n - 1) = 0.5 + std::abs(u(rng)) * 3.0;  // omega > 0
      const double dt = 0.01 + 0.3 * std::abs(u(rng));
      Eigen::MatrixXd J;
      HarmonicFilter::transition(x, dt, num_harmonics, &J);
      ASSERT_EQ(J.rows(), n);
      for (int j = 0; j < n; ++j) {
        Eigen::VectorXd xp = x, xm = x;
        xp(j) += kFdStep;
        xm(j) -= kFdStep;
        const Eigen::VectorXd column =
            (HarmonicFilter::transition(xp, dt, num_harmonics, nullptr) -
             HarmonicFilter::transition(xm, dt, num_harmonics, nullptr)) /
            (2.0 * kFdStep);
        EXPECT_LT((column - J.col(j)).norm(), kFdTolerance)
            << "K=" << num_harmonics << " col " << j;
      }
    }
  }
}

// The first Fourier term with d = p - c, e = v / omega is the harmonic closed form
// p(t + tau) = c + (p - c) cos(omega tau) + (v / omega) sin(omega tau): it reproduces
// core::SinusoidMotion exactly, with velocity and acceleration.
TEST(HarmonicPrediction, MatchesSinusoidClosedForm) {
  constexpr double kTolerance = 1e-12;
  const Eigen::Vector3d c(1.0, 2.0, 3.0), axis = Eigen::Vector3d(1.0, 1.0, 0.0).normalized();
  const core::SinusoidMotion truth(c, axis, 0.7, 2.2, 0.3);
  const double t0 = 1.3;
  const core::KinematicState s0 = truth.evaluate(t0);
  const double omega = 2.0 * M_PI / 2.2;
  const HarmonicPrediction prediction(t0, c, omega, {s0.position - c}, {s0.velocity / omega});
  for (double t = t0 - 1.0; t < t0 + 5.0; t += 0.37) {
    const core::KinematicState a = prediction.evaluate(t), b = truth.evaluate(t);
    EXPECT_LT((a.position - b.position).norm(), kTolerance);
    EXPECT_LT((a.velocity - b.velocity).norm(), kTolerance);
    EXPECT_LT((a.acceleration - b.acceleration).norm(), kTolerance);
  }
}

TEST(HarmonicFilter, FrequencyConvergesFromBankHypothesis) {
  // An EKF seeded 15% off the true frequency must converge to it from noisy samples.
  constexpr double kOmegaTolerance = 0.01;  // rad/s after 20 s of 30 Hz, 5 cm noise
  const double omega_true = 2.0 * M_PI / 2.5;
  const core::SinusoidMotion truth(Eigen::Vector3d(3, 0, 1), Eigen::Vector3d::UnitY(), 1.0, 2.5,
                                   0.0);
  MotionTrackerOptions options;
  HarmonicFilter filter(0.0, Eigen::Vector3d(3, 0, 1), 0.2, 1.0, 1.15 * omega_true,
                        0.2 * omega_true, 1, options);
  std::mt19937 rng(9);
  std::normal_distribution<double> noise(0.0, 0.05);
  for (int i = 1; i <= 600; ++i) {
    const double t = i / 30.0;
    filter.predictTo(t);
    filter.update(truth.position(t) + core::drawVector3(noise, rng),
                  Eigen::Matrix3d::Identity() * 0.0025);
  }
  EXPECT_NEAR(filter.omega(), omega_true, kOmegaTolerance);
}

TEST(MotionTrackerOptions, RejectsInvalid) {
  MotionTrackerOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why)) << why;
  o.max_period = 0.5 * o.min_period;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("max_period"), std::string::npos);
  o = MotionTrackerOptions();
  o.num_harmonics = 0;
  EXPECT_FALSE(o.isValid(&why));
  o = MotionTrackerOptions();
  o.cv_acceleration_psds = {-1.0};
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_THROW(MotionTracker(Eigen::Vector3d::Zero(), 0.1, 0.0, o), std::invalid_argument);
  o = MotionTrackerOptions();
  o.cv_velocity_time_constant = -0.5;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("cv_velocity_time_constant"), std::string::npos);
}

TEST(MotionTracker, RejectsStaleMeasurement) {
  MotionTracker tracker(Eigen::Vector3d::Zero(), 0.1, 0.0, MotionTrackerOptions());
  PositionMeasurement m;
  m.t = 1.0;
  EXPECT_TRUE(tracker.update(m));
  m.t = 0.5;
  EXPECT_FALSE(tracker.update(m));
  EXPECT_EQ(tracker.numUpdates(), 1);
}

}  // namespace
}  // namespace racer::estimation
