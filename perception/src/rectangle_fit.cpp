// Rectangle hypothesis of the gate detector: plane RANSAC, then a frame test in plane
// coordinates (extent, bar width, side and corner occupancy).
#include <Eigen/Eigenvalues>
#include <array>

#include "gate_detector_impl.h"

namespace racer::perception {

double GateDetector::Impl::barWidth(double a0, double a1, double b0, double b1,
                                    const Eigen::Vector3d& m, const Eigen::Vector3d& normal,
                                    const Eigen::Vector3d& eu, const Eigen::Vector3d& ev,
                                    double t_apparent) {
  // Distance to the nearest outer edge, split by the bars: vertical bars (left / right
  // edges, spread along eu) and horizontal bars (spread along ev).
  scratch_e.clear();
  std::vector<double>& horizontal = scratch_h;
  horizontal.clear();
  for (std::size_t i = 0; i < scratch_a.size(); ++i) {
    const double x = scratch_a[i], y = scratch_b[i];
    const double du = std::min(x - a0, a1 - x), dv = std::min(y - b0, b1 - y);
    if (du <= dv)
      scratch_e.push_back(std::max(0.0, du));
    else
      horizontal.push_back(std::max(0.0, dv));
  }
  // Seen at an angle, a bar of width w and depth w shows its side face too: its apparent width
  // in the front plane is w (1 + tan(theta)), theta the incidence across the bar (ray vs
  // normal, in the plane spanned by the normal and the bar's cross direction).
  const Eigen::Vector3d ray = m.normalized();
  const double rn = std::max(kMinRectRayCos, std::abs(ray.dot(normal)));
  const double tan_u = std::abs(ray.dot(eu)) / rn, tan_v = std::abs(ray.dot(ev)) / rn;
  double sum = 0.0;
  int used = 0;
  if (static_cast<int>(scratch_e.size()) >= kMinBarPoints) {
    sum += quantile(&scratch_e, 0.95) / (1.0 + tan_u);
    ++used;
  }
  if (static_cast<int>(horizontal.size()) >= kMinBarPoints) {
    sum += quantile(&horizontal, 0.95) / (1.0 + tan_v);
    ++used;
  }
  return used > 0 ? sum / used : t_apparent;
}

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
  // In-plane coordinates of the inliers from their rays' intersection with the plane, not
  // their orthogonal projection: depth noise (along the ray, sigma(z) sin(incidence) in the
  // plane) then does not spread the frame's edges and bars; only the pixel footprint does.
  scratch_a.clear();
  scratch_b.clear();
  const double plane_d = normal.dot(m);
  for (int idx : cells) {
    const Eigen::Vector3d p = seg.points[idx].cast<double>();
    if (std::abs(normal.dot(p - m)) >= band) continue;
    const Eigen::Vector3d ray = p.normalized();
    const double rn = ray.dot(normal);
    const Eigen::Vector3d q =
        std::abs(rn) > kMinRectRayCos ? Eigen::Vector3d((plane_d / rn) * ray) : p;
    scratch_a.push_back((q - m).dot(eu));
    scratch_b.push_back((q - m).dot(ev));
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
  const double tc = barWidth(a0, a1, b0, b1, m, normal, eu, ev, t);
  gate->center = m + 0.5 * (a0 + a1) * eu + 0.5 * (b0 + b1) * ev + 0.5 * tc * normal;
  gate->normal = normal;
  gate->size = Eigen::Vector2d(W - 2.0 * tc, H - 2.0 * tc);
  gate->radius = 0.5 * gate->size.minCoeff();
  gate->tube_radius = 0.5 * tc;
  gate->inliers = static_cast<int>(scratch_a.size());
  gate->visible_fraction = 1.0;
  gate->confidence = std::clamp(min_occ * double(cnt) / n, 0.0, 1.0);
  // Centre covariance in the plane frame (eu, ev, normal). In the plane: each edge comes from
  // a quantile of the ray-plane intersections, good to about one grid cell's footprint
  // (s z / f over the cosine of the incidence along the axis); the centre is the mean of two
  // edges. Along the normal: depth noise averaged over the inliers (inflated for the stereo
  // noise's correlation) and half the bar width's error (the bars' depth is taken as their
  // width), the bar width coming from a quantile of the same footprint.
  {
    const double cos_inc = std::max(kMinRectRayCos, std::abs(m.normalized().dot(normal)));
    const double footprint = seg.stride * m.z() / camera->fx;
    const double s_edge_u = footprint / cos_inc, s_edge_v = footprint;
    const double s_t = footprint / cos_inc;
    const double n_eff = std::max(1.0, double(cnt) / rectNoiseInflation());
    const double s_n2 = sq(sigma(m.z())) / n_eff + sq(0.5 * s_t);
    Eigen::Matrix3d B;
    B << eu, ev, normal;
    const Eigen::Vector3d var(0.5 * sq(s_edge_u), 0.5 * sq(s_edge_v), s_n2);
    gate->center_covariance = B * var.asDiagonal() * B.transpose();
  }
  return true;
}

}  // namespace racer::perception
