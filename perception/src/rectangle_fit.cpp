// Rectangle hypothesis of the gate detector: plane RANSAC, then a frame test in plane
// coordinates (extent, bar width, side and corner occupancy).
#include <Eigen/Eigenvalues>
#include <array>

#include "gate_detector_impl.h"

namespace racer::perception {

bool GateDetector::Impl::tryRectangle(const std::vector<int>& cells, GateDetection* gate) {
  const int n = static_cast<int>(cells.size());
  if (n < 30) return false;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int idx : cells) mean += seg.points[idx].cast<double>();
  mean /= n;
  const double band = options.rect_plane_band + options.inlier_sigmas * sigma(mean.z());
  // Deterministic RANSAC (xorshift) for the front plane of the frame.
  std::uint32_t state = 0x2545F491u;
  auto next = [&state]() {
    state ^= state << 13;
    state ^= state >> 17;
    state ^= state << 5;
    return state;
  };
  int best = 0;
  Eigen::Vector3d best_n = Eigen::Vector3d::UnitZ();
  double best_d = 0.0;
  for (int it = 0; it < 60; ++it) {
    const Eigen::Vector3d a = seg.points[cells[next() % n]].cast<double>();
    const Eigen::Vector3d b = seg.points[cells[next() % n]].cast<double>();
    const Eigen::Vector3d c = seg.points[cells[next() % n]].cast<double>();
    Eigen::Vector3d nn = (b - a).cross(c - a);
    if (!(nn.norm() > 1e-9)) continue;
    nn.normalize();
    const double d = -nn.dot(a);
    int count = 0;
    for (int idx : cells)
      if (std::abs(nn.dot(seg.points[idx].cast<double>()) + d) < band) ++count;
    if (count > best) {
      best = count;
      best_n = nn;
      best_d = d;
    }
  }
  if (best < 0.6 * n) return false;
  // Total least-squares plane of the inliers.
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  int cnt = 0;
  for (int idx : cells) {
    const Eigen::Vector3d p = seg.points[idx].cast<double>();
    if (std::abs(best_n.dot(p) + best_d) < band) {
      m += p;
      S += p * p.transpose();
      ++cnt;
    }
  }
  m /= cnt;
  S = S / cnt - m * m.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
  Eigen::Vector3d normal = eig.eigenvectors().col(0);
  if (normal.dot(m) < 0.0) normal = -normal;  // away from the camera
  Eigen::Vector3d ev = up_camera - up_camera.dot(normal) * normal;
  if (ev.norm() < 0.5) return false;  // a near-horizontal plane is not a gate
  ev.normalize();
  const Eigen::Vector3d eu = ev.cross(normal);
  scratch_a.clear();
  scratch_b.clear();
  for (int idx : cells) {
    const Eigen::Vector3d p = seg.points[idx].cast<double>();
    if (std::abs(normal.dot(p - m)) >= band) continue;
    scratch_a.push_back((p - m).dot(eu));
    scratch_b.push_back((p - m).dot(ev));
  }
  std::vector<double> a = scratch_a, b = scratch_b;
  const double a0 = quantile(&a, 0.01), a1 = quantile(&a, 0.99);
  const double b0 = quantile(&b, 0.01), b1 = quantile(&b, 0.99);
  const double W = a1 - a0, H = b1 - b0;
  if (W < options.min_rect_side || H < options.min_rect_side || W > options.max_rect_side ||
      H > options.max_rect_side)
    return false;
  scratch_e.clear();
  for (std::size_t i = 0; i < scratch_a.size(); ++i) {
    const double x = scratch_a[i], y = scratch_b[i];
    scratch_e.push_back(std::max(0.0, std::min({x - a0, a1 - x, y - b0, b1 - y})));
  }
  std::vector<double> e = scratch_e;
  const double t = quantile(&e, 0.95);
  if (!(t > 0.0) || t > options.max_bar_ratio * std::min(W, H)) return false;
  // Side occupancy (8 segments per side) and corner occupancy (rings leave corners empty).
  std::array<std::array<char, 8>, 4> side{};
  std::array<int, 4> corner{};
  const double tb = 1.2 * t;
  for (std::size_t i = 0; i < scratch_a.size(); ++i) {
    const double x = scratch_a[i], y = scratch_b[i];
    const int sx = std::clamp(int((x - a0) / W * 8), 0, 7);
    const int sy = std::clamp(int((y - b0) / H * 8), 0, 7);
    if (x - a0 <= tb) side[0][sy] = 1;
    if (a1 - x <= tb) side[1][sy] = 1;
    if (y - b0 <= tb) side[2][sx] = 1;
    if (b1 - y <= tb) side[3][sx] = 1;
    // Corner squares of 0.6 t: filled by a frame's bar ends, empty for a ring (whose nearest
    // point to a corner of its bounding square is 0.29 R from both sides, 0.29 R > t).
    const double tc = 0.6 * t;
    const bool left = x - a0 <= tc, right = a1 - x <= tc, low = y - b0 <= tc, high = b1 - y <= tc;
    if (left && low) ++corner[0];
    if (right && low) ++corner[1];
    if (left && high) ++corner[2];
    if (right && high) ++corner[3];
  }
  double min_occ = 1.0;
  for (const auto& s : side) {
    int k = 0;
    for (char v : s) k += v;
    min_occ = std::min(min_occ, k / 8.0);
  }
  if (min_occ < options.min_side_occupancy) return false;
  for (int k : corner)
    if (k < 1) return false;
  // The front faces lie t / 2 in front of the gate's mid-plane (square bars, depth = width).
  gate->shape = core::GateShape::kRectangle;
  gate->center = m + 0.5 * (a0 + a1) * eu + 0.5 * (b0 + b1) * ev + 0.5 * t * normal;
  gate->normal = normal;
  gate->size = Eigen::Vector2d(W - 2.0 * t, H - 2.0 * t);
  gate->radius = 0.5 * gate->size.minCoeff();
  gate->tube_radius = 0.5 * t;
  gate->inliers = static_cast<int>(scratch_a.size());
  gate->visible_fraction = 1.0;
  gate->confidence = std::clamp(min_occ * double(cnt) / n, 0.0, 1.0);
  // Approximate: depth noise and half the bar depth, averaged over the inliers.
  const double s2 = (sigma(m.z()) * sigma(m.z()) + 0.25 * t * t) / std::max(1, cnt);
  gate->center_covariance = s2 * Eigen::Matrix3d::Identity();
  return true;
}

}  // namespace racer::perception
