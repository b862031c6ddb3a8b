#include "racer/perception/obstacle_detector.h"

#include <algorithm>
#include <cmath>

namespace racer::perception {
namespace {
/// Value at quantile f of v (partially sorts v).
float quantile(std::vector<float>* v, double f) {
  const std::size_t k =
      std::min(v->size() - 1, static_cast<std::size_t>(f * (v->size() - 1) + 0.5));
  std::nth_element(v->begin(), v->begin() + k, v->end());
  return (*v)[k];
}
}  // namespace

bool ObstacleDetectorOptions::isValid(std::string* why) const {
  if (min_points < 3) {
    if (why) *why = "min_points: must be >= 3";
    return false;
  }
  if (!(trim_fraction >= 0.0 && trim_fraction < 0.5)) {
    if (why) *why = "trim_fraction: must be in [0, 0.5)";
    return false;
  }
  if (!(min_semi_axis > 0.0)) {
    if (why) *why = "min_semi_axis: must be > 0";
    return false;
  }
  return true;
}

bool ObstacleDetector::fit(const std::vector<Eigen::Vector3f>& points_camera,
                           ObstacleDetection* out) {
  const int n = static_cast<int>(points_camera.size());
  if (n < options_.min_points) return false;
  xs_.resize(n);
  ys_.resize(n);
  zs_.resize(n);
  for (int i = 0; i < n; ++i) {
    xs_[i] = points_camera[i].x();
    ys_[i] = points_camera[i].y();
    zs_[i] = points_camera[i].z();
  }
  const double f = options_.trim_fraction;
  const double x0 = quantile(&xs_, f), x1 = quantile(&xs_, 1.0 - f);
  const double y0 = quantile(&ys_, f), y1 = quantile(&ys_, 1.0 - f);
  const double z0 = quantile(&zs_, f), z1 = quantile(&zs_, 1.0 - f);
  // Lateral semi-axes from the spread of the trimmed points: the image of a sphere or ellipsoid
  // is a uniformly sampled ellipse, whose semi-axis is exactly 2 standard deviations (for a
  // uniform segment, e.g. a pole, 2 sigma over-estimates the half-length by 15 %: conservative).
  double sx = 0.0, sy = 0.0, mx = 0.0, my = 0.0;
  int m_count = 0;
  for (int i = 0; i < n; ++i) {
    const double x = points_camera[i].x(), y = points_camera[i].y();
    if (x < x0 || x > x1 || y < y0 || y > y1) continue;
    mx += x;
    my += y;
    sx += x * x;
    sy += y * y;
    ++m_count;
  }
  if (m_count < 3) return false;
  mx /= m_count;
  my /= m_count;
  const double vx = std::max(0.0, sx / m_count - mx * mx),
               vy = std::max(0.0, sy / m_count - my * my);
  const double m = options_.min_semi_axis;
  const double ax = std::max({m, 2.0 * std::sqrt(vx), 0.5 * (x1 - x0)});
  const double ay = std::max({m, 2.0 * std::sqrt(vy), 0.5 * (y1 - y0)});
  // Only the front surface is visible: assume the object is at least as deep as its smaller
  // lateral semi-axis and put the centre that far behind the nearest (trimmed) surface.
  const double az = std::max({m, 0.5 * (z1 - z0), std::min(ax, ay)});
  out->center = Eigen::Vector3d(0.5 * (x0 + x1), 0.5 * (y0 + y1), z0 + az);
  out->extent = Eigen::Vector3d(ax, ay, az);
  out->points = n;
  return true;
}

}  // namespace racer::perception
