#pragma once
// Constants and small helpers shared by the motion models' sources (motion_models.cpp: the
// filters and periodic shapes; periodic_window_filter.cpp: the windowed periodic fit). Not
// installed.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace racer::estimation::internal {
constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kLog2Pi = 1.8378770664093453;  // log(2 pi)
// Fundamental of the triangle wave: tri(s) = (8 / pi^2) sum_k (-1)^k sin((2k+1) s) / (2k+1)^2.
constexpr double kTriangleFundamental = 8.0 / (M_PI * M_PI);
// Peak speed per (amplitude * omega): triangle 2 / pi (slope of tri), sinusoid and circle 1.
constexpr double kTriangleSpeedFactor = 2.0 / M_PI;
// Information of the phase and orientation parameters' priors (1 / rad^2): none in effect, it
// only keeps the normal equations invertible before the data constrain them.
constexpr double kWeakInformation = 1e-6;
// Levenberg-Marquardt: initial damping, iterations of a search candidate / of a warm start.
constexpr double kInitialDamping = 1e-3;
constexpr int kSearchIterations = 15;
constexpr int kWarmIterations = 2;
// Candidates of the period grid refined by Gauss-Newton (the best local minima).
constexpr int kSearchCandidates = 3;
// Phases of the back-and-forth grid at the bounds' period (a turning point to 1/48 of a
// period: 0.06 s, 0.12 m on the default track's G2).
constexpr int kPhaseGrid = 48;
// Squared Mahalanobis distance of a detection from the current fit above which the period and
// phase are searched again at once (chi-square, 3 dof, p = 0.99).
constexpr double kSurpriseMahalanobis2 = 11.34;
// Reversal detection: slopes over this much of the newest data, s, with at least this many
// detections, and a speed threshold of this many slope standard deviations.
constexpr double kReversalSpan = 0.3;
constexpr int kReversalMinSamples = 4;
constexpr double kReversalSigmas = 3.0;
// Detections closer than this in time are thinned out of the window (the fit cost is linear
// in its size; 20 Hz keeps the update well under a millisecond), s.
constexpr double kMinSampleSpacing = 1.0 / 20.0;

inline double wrapAngle(double a) { return a - kTwoPi * std::floor((a + M_PI) / kTwoPi); }

inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return S;
}

inline Eigen::Matrix3d expSo3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity() + skew(w);
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

inline double logNormal3(const Eigen::Vector3d& y, const Eigen::Matrix3d& S) {
  const Eigen::LLT<Eigen::Matrix3d> llt(S);
  if (llt.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
  const Eigen::Matrix3d L = llt.matrixL();
  // Capped as in MotionTracker's scoring (motion_tracker.cpp): a 5-sigma miss at most.
  constexpr double kMaxScoredMahalanobis = 25.0;
  return -0.5 * (std::min(y.dot(llt.solve(y)), kMaxScoredMahalanobis) +
                 2.0 * L.diagonal().array().log().sum() + 3.0 * kLog2Pi);
}
}  // namespace racer::estimation::internal
