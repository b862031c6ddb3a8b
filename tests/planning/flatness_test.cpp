#include "racer/planning/flatness.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <functional>
#include <random>

#include "racer/core/random.h"

namespace racer::planning {
namespace {

constexpr double kClosedFormTolerance = 1e-12;      // absolute, closed forms (O(1) quantities)
constexpr double kResidualTolerance = 1e-10;        // relative, dynamics residual with drag
constexpr double kRateConsistencyTolerance = 1e-6;  // relative, omega vs d/dt of attitude
constexpr double kHandValueTolerance = 1e-9;        // absolute, values written to 12 digits
constexpr double kGradientTolerance = 1e-5;         // relative, backward() vs finite differences
constexpr double kGradientFloor = 1e-3;             // relative-error denominator floor (x max|g|)
constexpr double kFdStep = 1e-3;                    // 4-point central-difference step
constexpr double kAttitudeFdStep = 1e-5;            // s, time step for d/dt of the attitude
constexpr int kRandomSamples = 50;

core::QuadrotorParams params(double dh, double dv, double cp) {
  core::QuadrotorParams q;
  q.mass = 0.9;
  q.gravity = 9.81;
  q.drag.dh = dh;
  q.drag.dv = dv;
  q.drag.cp = cp;
  return q;
}

core::QuadrotorParams noDrag() { return params(0.0, 0.0, 0.0); }
core::QuadrotorParams someDrag() { return params(0.35, 0.2, 0.03); }

Eigen::Matrix3d rotation(const Eigen::Vector4d& q) {
  return Eigen::Quaterniond(q(0), q(1), q(2), q(3)).toRotationMatrix();
}

Eigen::Vector3d vee(const Eigen::Matrix3d& s) {
  return Eigen::Vector3d(0.5 * (s(2, 1) - s(1, 2)), 0.5 * (s(0, 2) - s(2, 0)),
                         0.5 * (s(1, 0) - s(0, 1)));
}

struct Outputs {
  double thrust = 0;
  Eigen::Vector4d quat;
  Eigen::Vector3d omega;
};

Outputs run(FlatnessMap* map, const Eigen::Vector3d& v, const Eigen::Vector3d& a,
            const Eigen::Vector3d& j, double yaw, double yaw_rate) {
  Outputs o;
  map->forward(v, a, j, yaw, yaw_rate, &o.thrust, &o.quat, &o.omega);
  return o;
}

TEST(FlatnessMap, HoverIsLevelWithWeightThrustAndNoRates) {
  for (const auto& p : {noDrag(), someDrag()}) {
    FlatnessMap map(p);
    const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
    const Outputs o = run(&map, zero, zero, zero, 0.0, 0.0);
    EXPECT_NEAR(o.thrust, p.mass * p.gravity, kClosedFormTolerance);
    EXPECT_NEAR((o.quat - Eigen::Vector4d(1, 0, 0, 0)).norm(), 0.0, kClosedFormTolerance);
    EXPECT_NEAR(o.omega.norm(), 0.0, kClosedFormTolerance);
  }
}

TEST(FlatnessMap, HoverWithConstantYawRate) {
  FlatnessMap map(noDrag());
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const double yaw = 0.7, yaw_rate = -0.3;
  const Outputs o = run(&map, zero, zero, zero, yaw, yaw_rate);
  EXPECT_NEAR(o.thrust, 0.9 * 9.81, kClosedFormTolerance);
  const Eigen::Vector4d expected(std::cos(yaw / 2), 0, 0, std::sin(yaw / 2));
  EXPECT_NEAR((o.quat - expected).norm(), 0.0, kClosedFormTolerance);
  EXPECT_NEAR((o.omega - Eigen::Vector3d(0, 0, yaw_rate)).norm(), 0.0, kClosedFormTolerance);
}

// Steady level turn p = r (cos Wt, sin Wt, 0) with yaw following the circle: the attitude is
// R(t) = Rz(W t) R0 with R0 a pitch-free roll of the thrust towards the centre, so
// thrust = m sqrt(g^2 + (r W^2)^2) and omega = W R0^T e3 = W (sin th, 0, cos th).
TEST(FlatnessMap, BankedTurnClosedForm) {
  FlatnessMap map(noDrag());
  const double r = 4.0, w = 1.5, g = 9.81, m = 0.9;
  const Eigen::Vector3d v(0, r * w, 0), a(-r * w * w, 0, 0), j(0, -r * w * w * w, 0);
  const Outputs o = run(&map, v, a, j, 0.0, w);
  const double th = std::atan2(r * w * w, g);
  EXPECT_NEAR(o.thrust, m * std::hypot(g, r * w * w), kClosedFormTolerance);
  // Tilt about +y by -th takes e3 to (-sin th, 0, cos th), pointing to the centre (-x).
  const Eigen::Vector4d expected(std::cos(th / 2), 0, -std::sin(th / 2), 0);
  EXPECT_NEAR((o.quat - expected).norm(), 0.0, kClosedFormTolerance);
  EXPECT_NEAR((o.omega - w * Eigen::Vector3d(std::sin(th), 0, std::cos(th))).norm(), 0.0,
              kClosedFormTolerance);
}

// Model (published form): m v' = -m g e3 + f R e3 - R diag(dh,dh,dv) R^T (1 + cp |v|_e) v.
TEST(FlatnessMap, OutputsSatisfyTheDragDynamics) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uv(-12, 12), ua(-8, 8), uj(-40, 40), uyaw(-3, 3);
  for (const auto& p : {noDrag(), someDrag()}) {
    FlatnessMap map(p);
    for (int k = 0; k < kRandomSamples; ++k) {
      const Eigen::Vector3d v = core::drawVector3(uv, rng);
      const Eigen::Vector3d a = core::drawVector3(ua, rng);
      const Eigen::Vector3d j = core::drawVector3(uj, rng);
      const Outputs o = run(&map, v, a, j, uyaw(rng), uyaw(rng));
      const Eigen::Matrix3d R = rotation(o.quat);
      EXPECT_NEAR(o.quat.norm(), 1.0, kResidualTolerance);
      const Eigen::Vector3d d(p.drag.dh, p.drag.dh, p.drag.dv);
      const double speed = std::sqrt(v.squaredNorm() + map.speedSmoothing());
      const Eigen::Vector3d w = (1.0 + p.drag.cp * speed) * v;
      const Eigen::Vector3d model = -p.gravity * Eigen::Vector3d::UnitZ() +
                                    o.thrust / p.mass * R.col(2) -
                                    R * d.asDiagonal() * R.transpose() * w / p.mass;
      EXPECT_LT((model - a).norm(), kResidualTolerance * (1.0 + a.norm() + v.squaredNorm()));
      EXPECT_GT(o.thrust, 0.0);
    }
  }
}

// Hand-computed values (m = 0.9 kg, g = 9.81, dh = 0.35 kg/s, dv = 0.2 kg/s, cp = 0.03 s/m,
// eps = 1e-4 m^2/s^2), evaluated with a calculator from
//   |v|_e = sqrt(|v|^2 + eps), w = (1 + cp |v|_e) v, z_u = a + (dh/m) w + g e3,
//   z = z_u / |z_u|, f = z . (m (a + g e3) + dv w).
TEST(FlatnessMap, PublishedDragMapHandComputedValues) {
  FlatnessMap map(someDrag());
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  // Level cruise at 8 m/s: |v|_e = 8.00000625, w = 9.9200015 e1, z_u = (3.857778361, 0, 9.81).
  const Outputs cruise = run(&map, Eigen::Vector3d(8, 0, 0), zero, zero, 0, 0);
  const Eigen::Matrix3d cruise_R = rotation(cruise.quat);
  EXPECT_NEAR(cruise.thrust, 8.942589155833, kHandValueTolerance);
  EXPECT_NEAR(cruise_R(0, 2), 0.365968732883, kHandValueTolerance);
  EXPECT_NEAR(cruise_R(1, 2), 0.0, kHandValueTolerance);
  EXPECT_NEAR(cruise_R(2, 2), 0.930627146903, kHandValueTolerance);
  // v = (6, -3, 2), a = (1, 2, -1): |v|_e = 7.000007143, z_u = (3.823333833, 0.588333083,
  // 9.751111278).
  const Outputs general =
      run(&map, Eigen::Vector3d(6, -3, 2), Eigen::Vector3d(1, 2, -1), zero, 0, 0);
  const Eigen::Matrix3d general_R = rotation(general.quat);
  EXPECT_NEAR(general.thrust, 8.737567515317, kHandValueTolerance);
  EXPECT_NEAR(general_R(0, 2), 0.364460755267, kHandValueTolerance);
  EXPECT_NEAR(general_R(1, 2), 0.056083075464, kHandValueTolerance);
  EXPECT_NEAR(general_R(2, 2), 0.929528400059, kHandValueTolerance);
}

// omega must equal vee(R^T dR/dt) along a smooth trajectory (checks the jerk path and the
// drag-derivative terms of z_u').
TEST(FlatnessMap, BodyRatesAreTheDerivativeOfTheAttitude) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> uc(-3, 3);
  for (const auto& p : {noDrag(), someDrag()}) {
    FlatnessMap map(p);
    for (int k = 0; k < kRandomSamples; ++k) {
      // p(t) = sum c_i t^i (degree 5) per axis, yaw(t) = y0 + y1 t + y2 t^2; evaluate near t=0.
      Eigen::Matrix<double, 3, 6> c =
          Eigen::Matrix<double, 3, 6>::NullaryExpr([&] { return uc(rng); });
      c(2, 2) = 0.5 * std::abs(c(2, 2));  // keep the thrust away from free fall
      const double y0 = uc(rng), y1 = uc(rng), y2 = uc(rng);
      auto eval = [&](double t, Eigen::Vector3d* v, Eigen::Vector3d* a, Eigen::Vector3d* j) {
        v->setZero();
        a->setZero();
        j->setZero();
        for (int i = 1; i < 6; ++i) *v += i * std::pow(t, i - 1) * c.col(i);
        for (int i = 2; i < 6; ++i) *a += i * (i - 1) * std::pow(t, i - 2) * c.col(i);
        for (int i = 3; i < 6; ++i) *j += i * (i - 1) * (i - 2) * std::pow(t, i - 3) * c.col(i);
      };
      auto attitude = [&](double t) {
        Eigen::Vector3d v, a, j;
        eval(t, &v, &a, &j);
        return run(&map, v, a, j, y0 + y1 * t + y2 * t * t, y1 + 2 * y2 * t);
      };
      const double t = 0.1, h = kAttitudeFdStep;
      const Outputs o = attitude(t);
      const Eigen::Matrix3d Rp = rotation(attitude(t + h).quat);
      const Eigen::Matrix3d Rm = rotation(attitude(t - h).quat);
      const Eigen::Vector3d omega_fd = vee(rotation(o.quat).transpose() * (Rp - Rm) / (2 * h));
      EXPECT_LT((omega_fd - o.omega).norm(), kRateConsistencyTolerance * (1.0 + o.omega.norm()))
          << "sample " << k << " omega " << o.omega.transpose() << " fd " << omega_fd.transpose();
    }
  }
}

TEST(FlatnessMap, DragEffectSigns) {
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  FlatnessMap plain(noDrag());
  // Horizontal rotor drag: cruising forward at constant speed needs the thrust tilted forward.
  // The drag acts in the rotor plane only, so it also carries part of the weight: with
  // z_u = g e3 + (dh / m) v the thrust is m g^2 / |z_u| = m g cos(tilt) < m g.
  FlatnessMap horizontal(params(0.4, 0.0, 0.0));
  const Eigen::Vector3d forward(6, 0, 0);
  const double dh_v_over_m = 0.4 * 6 / 0.9;
  const Outputs level = run(&plain, forward, zero, zero, 0, 0);
  const Outputs cruise = run(&horizontal, forward, zero, zero, 0, 0);
  EXPECT_NEAR(level.thrust, 0.9 * 9.81, kClosedFormTolerance);
  EXPECT_NEAR(rotation(cruise.quat)(0, 2), dh_v_over_m / std::hypot(9.81, dh_v_over_m),
              kClosedFormTolerance);  // body z leans towards +x
  EXPECT_NEAR(cruise.thrust, 0.9 * 9.81 * 9.81 / std::hypot(9.81, dh_v_over_m),
              kClosedFormTolerance);
  // Isotropic linear drag (dh = dv) is a plain force -d v: thrust |m g e3 + d v| > m g.
  FlatnessMap isotropic(params(0.4, 0.4, 0.0));
  const Outputs iso = run(&isotropic, forward, zero, zero, 0, 0);
  EXPECT_NEAR(iso.thrust, std::hypot(0.9 * 9.81, 0.4 * 6), kClosedFormTolerance);
  // Vertical drag: climbing needs more thrust, descending less (force dv v, in N).
  FlatnessMap vertical(params(0.0, 0.3, 0.0));
  const Outputs climb = run(&vertical, Eigen::Vector3d(0, 0, 2), zero, zero, 0, 0);
  const Outputs sink = run(&vertical, Eigen::Vector3d(0, 0, -2), zero, zero, 0, 0);
  EXPECT_NEAR(climb.thrust, 0.9 * 9.81 + 0.3 * 2, kClosedFormTolerance);
  EXPECT_NEAR(sink.thrust, 0.9 * 9.81 - 0.3 * 2, kClosedFormTolerance);
  // cp scales the rotor drag by (1 + cp |v|_e): quadratic growth with speed on top of linear.
  FlatnessMap quadratic(params(0.0, 0.3, 0.05));
  const Outputs slow = run(&quadratic, Eigen::Vector3d(0, 0, 2), zero, zero, 0, 0);
  const Outputs fast = run(&quadratic, Eigen::Vector3d(0, 0, 4), zero, zero, 0, 0);
  const double eps = quadratic.speedSmoothing();
  EXPECT_NEAR(slow.thrust - 0.9 * 9.81, 0.3 * (1 + 0.05 * std::sqrt(4 + eps)) * 2, 1e-12);
  EXPECT_NEAR(fast.thrust - 0.9 * 9.81, 0.3 * (1 + 0.05 * std::sqrt(16 + eps)) * 4, 1e-12);
  // Without rotor drag, cp alone has no effect (it only scales dh and dv).
  FlatnessMap cp_only(params(0.0, 0.0, 0.05));
  const Outputs cp_fast = run(&cp_only, Eigen::Vector3d(3, 0, 4), Eigen::Vector3d(1, 0, 0),
                              Eigen::Vector3d(0, 2, 0), 0, 0);
  const Outputs plain_fast = run(&plain, Eigen::Vector3d(3, 0, 4), Eigen::Vector3d(1, 0, 0),
                                 Eigen::Vector3d(0, 2, 0), 0, 0);
  EXPECT_EQ(cp_fast.thrust, plain_fast.thrust);
  EXPECT_EQ(cp_fast.omega, plain_fast.omega);
  // Decelerating flight against drag needs less tilt than braking without drag.
  const Outputs brake_plain = run(&plain, forward, Eigen::Vector3d(-3, 0, 0), zero, 0, 0);
  const Outputs brake_drag = run(&horizontal, forward, Eigen::Vector3d(-3, 0, 0), zero, 0, 0);
  EXPECT_LT(rotation(brake_plain.quat)(0, 2), rotation(brake_drag.quat)(0, 2));
}

TEST(FlatnessMap, FreeFallAndInvertedStayFinite) {
  FlatnessMap map(someDrag());
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const Eigen::Vector3d jerk(3, -2, 1);
  const std::array<Eigen::Vector3d, 3> accs = {Eigen::Vector3d(0, 0, -9.81),
                                               Eigen::Vector3d(1e-9, 0, -9.81),
                                               Eigen::Vector3d(0, 0, -2 * 9.81)};
  for (const auto& a : accs) {
    const Outputs o = run(&map, zero, a, jerk, 0.4, 0.2);
    EXPECT_TRUE(std::isfinite(o.thrust));
    EXPECT_TRUE(o.quat.allFinite());
    EXPECT_TRUE(o.omega.allFinite());
    Eigen::Vector3d gv, ga, gj;
    double gy, gyr;
    map.backward(1.0, Eigen::Vector4d::Ones(), Eigen::Vector3d::Ones(), &gv, &ga, &gj, &gy, &gyr);
    EXPECT_TRUE(gv.allFinite() && ga.allFinite() && gj.allFinite());
    EXPECT_TRUE(std::isfinite(gy) && std::isfinite(gyr));
  }
  const Outputs fall = run(&map, zero, accs[0], jerk, 0.0, 0.0);
  EXPECT_NEAR(fall.thrust, 0.0, kClosedFormTolerance);
}

// Four-point central difference of f at x along coordinate k.
double derivative(const std::function<double(const Eigen::Matrix<double, 11, 1>&)>& f,
                  Eigen::Matrix<double, 11, 1> x, int k) {
  const double x0 = x(k), h = kFdStep;
  auto at = [&](double d) {
    x(k) = x0 + d;
    return f(x);
  };
  return (-at(2 * h) + 8 * at(h) - 8 * at(-h) + at(-2 * h)) / (12 * h);
}

void checkBackward(const core::QuadrotorParams& p, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uv(-10, 10), ua(-10, 10), uj(-50, 50), uyaw(-3.1, 3.1),
      uw(-2, 2);
  FlatnessMap map(p);
  int checked = 0;
  while (checked < kRandomSamples) {
    Eigen::Matrix<double, 11, 1> x;
    for (int k = 0; k < 3; ++k) {
      x(k) = uv(rng);
      x(3 + k) = ua(rng);
      x(6 + k) = uj(rng);
    }
    x(9) = uyaw(rng);
    x(10) = uw(rng);
    // Stay away from free fall and the upside-down singularity.
    Outputs o = run(&map, x.segment<3>(0), x.segment<3>(3), x.segment<3>(6), x(9), x(10));
    if (o.thrust < 0.3 * p.mass * p.gravity || rotation(o.quat)(2, 2) < -0.3) continue;
    ++checked;
    const double wf = uw(rng);
    const Eigen::Vector4d wq(uw(rng), uw(rng), uw(rng), uw(rng));
    const Eigen::Vector3d ww = core::drawVector3(uw, rng);
    // Each output channel alone, then all together.
    for (int mode = 0; mode < 4; ++mode) {
      const double gf = (mode == 0 || mode == 3) ? wf : 0.0;
      const Eigen::Vector4d gq = (mode == 1 || mode == 3) ? wq : Eigen::Vector4d::Zero();
      const Eigen::Vector3d gw = (mode == 2 || mode == 3) ? ww : Eigen::Vector3d::Zero();
      auto loss = [&](const Eigen::Matrix<double, 11, 1>& y) {
        FlatnessMap m(p);
        const Outputs out = run(&m, y.segment<3>(0), y.segment<3>(3), y.segment<3>(6), y(9), y(10));
        return gf * out.thrust + gq.dot(out.quat) + gw.dot(out.omega);
      };
      run(&map, x.segment<3>(0), x.segment<3>(3), x.segment<3>(6), x(9), x(10));
      Eigen::Vector3d gv, ga, gj;
      double gy = 0, gyr = 0;
      map.backward(gf, gq, gw, &gv, &ga, &gj, &gy, &gyr);
      Eigen::Matrix<double, 11, 1> analytic;
      analytic << gv, ga, gj, gy, gyr;
      const double scale = std::max(1.0, analytic.cwiseAbs().maxCoeff());
      for (int k = 0; k < 11; ++k) {
        const double fd = derivative(loss, x, k);
        const double denom = std::max(std::abs(analytic(k)), kGradientFloor * scale);
        EXPECT_LT(std::abs(fd - analytic(k)) / denom, kGradientTolerance)
            << "seed " << seed << " sample " << checked << " mode " << mode << " input " << k
            << " analytic " << analytic(k) << " fd " << fd;
      }
    }
  }
}

TEST(FlatnessMap, BackwardMatchesFiniteDifferencesWithoutDrag) { checkBackward(noDrag(), 3); }
TEST(FlatnessMap, BackwardMatchesFiniteDifferencesWithDrag) { checkBackward(someDrag(), 5); }
TEST(FlatnessMap, BackwardMatchesFiniteDifferencesWithStrongDrag) {
  checkBackward(params(1.2, 0.8, 0.15), 9);
}

}  // namespace
}  // namespace racer::planning
