#pragma once
// Shared by the penalty tests: named tolerances, the sample <-> field indexing, and the
// finite-difference check every penalty term's gradient goes through.

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>

#include "racer/core/random.h"
#include "racer/planning/penalty.h"

namespace racer::planning {

constexpr double kExactTolerance = 1e-12;    // absolute, closed-form values of O(1..100)
constexpr double kGradientTolerance = 1e-5;  // relative, analytic vs finite differences
constexpr double kGradientFloor = 1e-4;      // relative-error denominator floor (x max|g|)
constexpr double kFdStep = 1e-4;             // 4-point central-difference step
constexpr double kChainFdStep = 1e-4;        // step for the flatness + penalty chain
constexpr int kRandomSamples = 30;

// --- helpers ---------------------------------------------------------------------------------

constexpr int kNumFields = 21;  // t, pos 3, vel 3, acc 3, jerk 3, thrust, quat 4, omega 3
const char* const kFieldNames[kNumFields] = {
    "t",      "pos.x",  "pos.y",  "pos.z",  "vel.x",   "vel.y",   "vel.z",
    "acc.x",  "acc.y",  "acc.z",  "jerk.x", "jerk.y",  "jerk.z",  "thrust",
    "quat.w", "quat.x", "quat.y", "quat.z", "omega.x", "omega.y", "omega.z"};

inline double& sampleField(PenaltySample* s, int k) {
  if (k == 0) return s->t;
  if (k < 4) return s->pos(k - 1);
  if (k < 7) return s->vel(k - 4);
  if (k < 10) return s->acc(k - 7);
  if (k < 13) return s->jerk(k - 10);
  if (k == 13) return s->flat.thrust;
  if (k < 18) return s->flat.quat(k - 14);
  return s->flat.omega(k - 18);
}

inline double gradientField(const PenaltyGradient& g, int k) {
  if (k == 0) return g.t;
  if (k < 4) return g.pos(k - 1);
  if (k < 7) return g.vel(k - 4);
  if (k < 10) return g.acc(k - 7);
  if (k < 13) return g.jerk(k - 10);
  if (k == 13) return g.thrust;
  if (k < 18) return g.quat(k - 14);
  return g.omega(k - 18);
}

inline double fivePoint(const std::function<double(double)>& f, double h) {
  return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h);
}

/// Compares `analytic(k)` with finite differences of `value` along every sample field.
inline void expectGradientMatches(const std::function<double(const PenaltySample&)>& value,
                                  const std::function<double(int)>& analytic,
                                  const PenaltySample& s, const std::string& what) {
  double scale = 1.0;
  for (int k = 0; k < kNumFields; ++k) scale = std::max(scale, std::abs(analytic(k)));
  for (int k = 0; k < kNumFields; ++k) {
    const double fd = fivePoint(
        [&](double d) {
          PenaltySample p = s;
          sampleField(&p, k) += d;
          return value(p);
        },
        kFdStep);
    const double denom = std::max(std::abs(analytic(k)), kGradientFloor * scale);
    EXPECT_LT(std::abs(fd - analytic(k)) / denom, kGradientTolerance)
        << what << " field " << kFieldNames[k] << " analytic " << analytic(k) << " fd " << fd;
  }
}

inline void expectTermGradientMatches(const PenaltyTerm& term, const PenaltySample& s) {
  PenaltyGradient g;
  g.t = std::numeric_limits<double>::quiet_NaN();  // must be overwritten
  g.pos.setConstant(std::numeric_limits<double>::quiet_NaN());
  term.constraint(s, &g);
  expectGradientMatches([&](const PenaltySample& p) { return term.constraint(p, nullptr); },
                        [&](int k) { return gradientField(g, k); }, s, term.name());
}

inline PenaltySample randomSample(std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  PenaltySample s;
  s.t = 3.0 * u(*rng) + 3.0;
  s.pos = 5.0 * core::drawVector3(u, *rng);
  s.vel = 10.0 * core::drawVector3(u, *rng);
  s.acc = 10.0 * core::drawVector3(u, *rng);
  s.jerk = 30.0 * core::drawVector3(u, *rng);
  s.flat.thrust = 20.0 * u(*rng) + 15.0;
  s.flat.quat = Eigen::Vector4d(u(*rng), u(*rng), u(*rng), u(*rng)).normalized();
  s.flat.omega = 8.0 * core::drawVector3(u, *rng);
  return s;
}

inline PenaltySample withThrust(double f) {
  PenaltySample s;
  s.flat.thrust = f;
  return s;
}

// --- cubic penalty, trapezoid ------------------------------------------------------------------

}  // namespace racer::planning
