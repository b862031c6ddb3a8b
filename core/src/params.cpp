#include <algorithm>
#include <cmath>
#include <limits>

#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/track.h"

namespace racer::core {
namespace {
bool fail(std::string* why, const char* msg) {
  if (why) *why = msg;
  return false;
}
bool finitePositive(double x) { return std::isfinite(x) && x > 0.0; }
bool inRange(double x, double lo, double hi) { return x >= lo && x <= hi; }  // false for NaN

// Physical plausibility bounds (far outside any racing drone or depth camera, but small enough
// that products such as mass * gravity or z * depth_scale stay finite and meaningful).
constexpr double kMaxMass = 1e3;       // kg
constexpr double kMaxGravity = 100.0;  // m/s^2
constexpr double kMaxThrust = 1e6;     // N
constexpr double kMaxBodyRate = 1e3;   // rad/s
constexpr double kMaxDragCoefficient = 1e3;
constexpr double kMaxInertia = 1e3;             // kg m^2
constexpr double kMaxArmLength = 100.0;         // m
constexpr double kMaxMotorTimeConstant = 10.0;  // s
constexpr double kMinFocal = 1.0;               // px
constexpr double kMaxFocal = 1e6;               // px
constexpr double kMaxPrincipalOffset = 1e6;     // px, |cx|, |cy|
constexpr double kMinDepthScale = 1e-3;         // units per metre
constexpr double kMaxDepthScale = 1e6;
constexpr double kMaxRange = 1e4;         // m
constexpr double kMaxCameraOffset = 1e3;  // m, |T_body_camera translation|
}  // namespace

bool QuadrotorParams::isValid(std::string* why) const {
  if (!finitePositive(mass) || mass > kMaxMass) return fail(why, "mass: must be in (0, 1000] kg");
  if (!finitePositive(gravity) || gravity > kMaxGravity)
    return fail(why, "gravity: must be in (0, 100] m/s^2");
  if (!inRange(thrust_min, 0.0, kMaxThrust)) return fail(why, "thrust_min: must be in [0, 1e6] N");
  if (!inRange(thrust_max, 0.0, kMaxThrust) || thrust_max <= thrust_min)
    return fail(why, "thrust_max: must be > thrust_min and <= 1e6 N");
  if (!finitePositive(body_rate_max) || body_rate_max > kMaxBodyRate)
    return fail(why, "body_rate_max: must be in (0, 1000] rad/s");
  if (!inRange(drag.dh, 0.0, kMaxDragCoefficient))
    return fail(why, "drag.dh: must be in [0, 1000]");
  if (!inRange(drag.dv, 0.0, kMaxDragCoefficient))
    return fail(why, "drag.dv: must be in [0, 1000]");
  if (!inRange(drag.cp, 0.0, kMaxDragCoefficient))
    return fail(why, "drag.cp: must be in [0, 1000]");
  if (!(inertia.array() > 0.0).all() || !(inertia.array() <= kMaxInertia).all())
    return fail(why, "inertia: must be three numbers in (0, 1000] kg m^2");
  if (!finitePositive(arm_length) || arm_length > kMaxArmLength)
    return fail(why, "arm_length: must be in (0, 100] m");
  if (!inRange(motor_time_constant, 0.0, kMaxMotorTimeConstant))
    return fail(why, "motor_time_constant: must be in [0, 10] s");
  return true;
}

double PinholeCamera::horizontalFov() const { return 2.0 * std::atan(0.5 * width / fx); }

bool PinholeCamera::isValid(std::string* why) const {
  if (width <= 0 || width > 8192) return fail(why, "width: must be in 1..8192");
  if (height <= 0 || height > 8192) return fail(why, "height: must be in 1..8192");
  if (!inRange(fx, kMinFocal, kMaxFocal)) return fail(why, "fx: must be in [1, 1e6] px");
  if (!inRange(fy, kMinFocal, kMaxFocal)) return fail(why, "fy: must be in [1, 1e6] px");
  if (!inRange(cx, -kMaxPrincipalOffset, kMaxPrincipalOffset))
    return fail(why, "cx: must be in [-1e6, 1e6] px");
  if (!inRange(cy, -kMaxPrincipalOffset, kMaxPrincipalOffset))
    return fail(why, "cy: must be in [-1e6, 1e6] px");
  if (!inRange(depth_scale, kMinDepthScale, kMaxDepthScale))
    return fail(why, "depth_scale: must be in [1e-3, 1e6] units per metre");
  if (!inRange(min_range, 0.0, kMaxRange)) return fail(why, "min_range: must be in [0, 1e4] m");
  if (!inRange(max_range, 0.0, kMaxRange) || max_range <= min_range)
    return fail(why, "max_range: must be > min_range and <= 1e4 m");
  if (!body_T_camera.matrix().allFinite()) return fail(why, "T_body_camera: must be finite");
  if (!(body_T_camera.translation().cwiseAbs().maxCoeff() <= kMaxCameraOffset))
    return fail(why, "T_body_camera: translation must be within +-1000 m");
  const Eigen::Matrix3d r = body_T_camera.linear();
  if (!(r * r.transpose()).isApprox(Eigen::Matrix3d::Identity(), 1e-6))
    return fail(why, "T_body_camera: rotation part is not orthonormal");
  // An orthonormal matrix with determinant -1 is a mirror image, not a rotation.
  if (!(r.determinant() > 0.0))
    return fail(why,
                "T_body_camera: rotation part is a reflection (determinant -1), not a rotation");
  const StereoDepthModel& st = stereo;
  if (!std::isfinite(st.baseline) || st.baseline < 0.0)
    return fail(why, "stereo.baseline: must be >= 0");
  if (st.enabled()) {
    if (!std::isfinite(st.subpixel) || st.subpixel < 0.0)
      return fail(why, "stereo.subpixel: must be >= 0");
    if (!std::isfinite(st.noise_k) || st.noise_k < 0.0)
      return fail(why, "stereo.noise_k: must be >= 0");
    if (!(st.correlation_px >= 1.0 && st.correlation_px <= 32.0))
      return fail(why, "stereo.correlation_px: must be in [1, 32]");
    if (!(st.correlated_share >= 0.0 && st.correlated_share <= 1.0))
      return fail(why, "stereo.correlated_share: must be in [0, 1]");
    if (!std::isfinite(st.disparity_step) || st.disparity_step < 0.0)
      return fail(why, "stereo.disparity_step: must be >= 0");
    if (!(st.hole_fraction >= 0.0 && st.hole_fraction < 0.5))
      return fail(why, "stereo.hole_fraction: must be in [0, 0.5)");
    if (!(st.hole_size_px >= 1.0 && st.hole_size_px <= 32.0))
      return fail(why, "stereo.hole_size_px: must be in [1, 32]");
    if (!(st.flying_pixel_fraction >= 0.0 && st.flying_pixel_fraction <= 1.0))
      return fail(why, "stereo.flying_pixel_fraction: must be in [0, 1]");
    if (!(st.edge_jump > 0.0) || !std::isfinite(st.edge_jump))
      return fail(why, "stereo.edge_jump: must be > 0");
  }
  return true;
}

Eigen::Vector3d Gate::normal() const {
  const double yaw = yaw_deg * M_PI / 180.0;
  return {std::cos(yaw), std::sin(yaw), 0.0};
}

double Gate::openingRadius() const {
  if (shape == GateShape::kRing) return radius - 0.5 * thickness;
  return 0.5 * std::min(size.x(), size.y());
}

double Gate::frameDistance(double t, const Eigen::Vector3d& p_world) const {
  const Eigen::Vector3d c = motion ? motion->position(t) : center;
  const Eigen::Vector3d n = normal();
  const Eigen::Vector3d d = p_world - c;
  if (shape == GateShape::kRing) {
    // Torus: distance to the centre-line circle minus the tube radius.
    const double axial = d.dot(n);
    const double radial = (d - axial * n).norm();
    return std::max(std::hypot(radial - radius, axial) - 0.5 * thickness, 0.0);
  }
  // Distance to an axis-aligned box of half extents h centred at the origin.
  auto box = [](const Eigen::Vector3d& local, const Eigen::Vector3d& h) {
    return (local.cwiseAbs() - h).cwiseMax(0.0).norm();
  };
  const Eigen::Vector3d u = Eigen::Vector3d::UnitZ().cross(n).normalized();
  const Eigen::Vector3d local(d.dot(n), d.dot(u), d.z());
  const double w = size.x(), h = size.y(), th = thickness;
  double best = std::numeric_limits<double>::infinity();
  for (double sign : {-1.0, 1.0}) {
    const Eigen::Vector3d horizontal_bar(0.0, 0.0, sign * (0.5 * h + 0.5 * th));
    best = std::min(best,
                    box(local - horizontal_bar, Eigen::Vector3d(0.5 * th, 0.5 * w + th, 0.5 * th)));
    const Eigen::Vector3d vertical_bar(0.0, sign * (0.5 * w + 0.5 * th), 0.0);
    best = std::min(best, box(local - vertical_bar, Eigen::Vector3d(0.5 * th, 0.5 * th, 0.5 * h)));
  }
  return best;
}

double Gate::extent() const { return shape == GateShape::kRing ? radius : 0.5 * size.maxCoeff(); }

namespace {
bool moves(const TimeFunctionPtr& motion, const std::optional<MotionBound>& bound) {
  if (bound && (bound->max_speed > 0.0 || bound->max_excursion > 0.0)) return true;
  return motion && dynamic_cast<const StaticMotion*>(motion.get()) == nullptr;
}
}  // namespace

bool Gate::isMoving() const { return moves(motion, motion_bound); }
bool Obstacle::isMoving() const { return moves(motion, motion_bound); }

MotionBound sampleMotionBound(const TimeFunction& motion, const Eigen::Vector3d& center,
                              double horizon, double step) {
  MotionBound bound;
  const long n = std::max(1L, static_cast<long>(std::ceil(horizon / step)));
  for (long k = 0; k <= n; ++k) {
    const KinematicState s = motion.evaluate(k * step);
    bound.max_excursion = std::max(bound.max_excursion, (s.position - center).norm());
    bound.max_speed = std::max(bound.max_speed, s.velocity.norm());
  }
  return bound;
}

Eigen::Matrix3d Obstacle::worldRotation() const {
  const Eigen::Vector3d r = rpy_deg * M_PI / 180.0;
  return (Eigen::AngleAxisd(r.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(r.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(r.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Matrix3d Obstacle::shapeMatrix() const {
  const Eigen::Matrix3d r = worldRotation();
  const Eigen::Vector3d inv_sq = semi_axes.cwiseProduct(semi_axes).cwiseInverse();
  return r * inv_sq.asDiagonal() * r.transpose();
}

double Obstacle::ellipsoidValue(double t, const Eigen::Vector3d& p_world, double inflation) const {
  const Eigen::Vector3d c = motion ? motion->position(t) : center;
  const Eigen::Vector3d local = worldRotation().transpose() * (p_world - c);
  const Eigen::Vector3d axes = semi_axes.array() + inflation;
  return local.cwiseQuotient(axes).squaredNorm();
}

}  // namespace racer::core
