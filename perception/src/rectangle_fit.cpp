// Rectangle hypothesis of the gate detector: plane RANSAC, then a frame test in plane
// coordinates (extent, bar width, side and corner occupancy).
#include <Eigen/Eigenvalues>
#include <array>

#include "consensus_count.h"
#include "gate_detector_impl.h"

namespace racer::perception {

namespace {

/// Where the camera ray through p meets the plane n.x = plane_d; p itself for rays more
/// grazing than kMinRectRayCos.
Eigen::Vector3d rayPlanePoint(const Eigen::Vector3d& p, const Eigen::Vector3d& normal,
                              double plane_d) {
  const Eigen::Vector3d ray = p.normalized();
  const double rn = ray.dot(normal);
  return std::abs(rn) > kMinRectRayCos ? Eigen::Vector3d((plane_d / rn) * ray) : p;
}

}  // namespace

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

bool GateDetector::Impl::rectanglePlane(const std::vector<int>& cells, RectPlane* pl) {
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
    const int count = countUnlessBeaten(n, best, [&](int k) {
      return std::abs(nn.dot(seg.points[cells[k]].cast<double>()) + d) < band;
    });
    if (count > best) {
      best = count;
      best_n = nn;
      best_d = d;
    }
  }
  if (best < 0.6 * n) return false;
  pl->band = band;
  return refitRectanglePlane(cells, best_n, -best_d, pl);
}

bool GateDetector::Impl::refitRectanglePlane(const std::vector<int>& cells,
                                             const Eigen::Vector3d& normal, double offset,
                                             RectPlane* pl) {
  // Total least-squares plane of the inliers of n.p = offset.
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  int cnt = 0;
  for (int idx : cells) {
    const Eigen::Vector3d p = seg.points[idx].cast<double>();
    if (std::abs(normal.dot(p) - offset) < pl->band) {
      m += p;
      S += p * p.transpose();
      ++cnt;
    }
  }
  if (cnt < 3) return false;
  m /= cnt;
  S = S / cnt - m * m.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
  Eigen::Vector3d nn = eig.eigenvectors().col(0);
  if (nn.dot(m) < 0.0) nn = -nn;  // away from the camera
  // Seen more obliquely than max_rect_incidence_deg the plane's in-plane extents come from
  // depth differences (two poles at different ranges fit a steep plane), not from a frame.
  if (std::abs(nn.dot(m.normalized())) < std::cos(options.max_rect_incidence_deg * M_PI / 180.0))
    return false;
  Eigen::Vector3d ev = up_camera - up_camera.dot(nn) * nn;
  if (ev.norm() < 0.5) return false;  // a near-horizontal plane is not a gate
  ev.normalize();
  pl->m = m;
  pl->normal = nn;
  pl->ev = ev;
  pl->eu = ev.cross(nn);
  pl->inliers = cnt;
  return true;
}

void GateDetector::Impl::planeCoordinates(const std::vector<int>& cells, const RectPlane& pl) {
  // In-plane coordinates of the inliers from their rays' intersection with the plane, not
  // their orthogonal projection: depth noise (along the ray, sigma(z) sin(incidence) in the
  // plane) then does not spread the frame's edges and bars; only the pixel footprint does.
  scratch_a.clear();
  scratch_b.clear();
  const double plane_d = pl.normal.dot(pl.m);
  for (int idx : cells) {
    const Eigen::Vector3d p = seg.points[idx].cast<double>();
    if (std::abs(pl.normal.dot(p - pl.m)) >= pl.band) continue;
    const Eigen::Vector3d q = rayPlanePoint(p, pl.normal, plane_d);
    scratch_a.push_back((q - pl.m).dot(pl.eu));
    scratch_b.push_back((q - pl.m).dot(pl.ev));
  }
}

PointView GateDetector::Impl::rectanglePointView(const RectPlane& pl, double x, double y) const {
  const core::PinholeCamera& cam = *camera;
  const Eigen::Vector3d q = pl.m + x * pl.eu + y * pl.ev;
  if (q.z() < cam.min_range || q.z() > cam.max_range) return PointView::kOutside;
  const double u = cam.fx * q.x() / q.z() + cam.cx, v = cam.fy * q.y() / q.z() + cam.cy;
  if (u < 0.5 || v < 0.5 || u > cam.width - 1.5 || v > cam.height - 1.5) return PointView::kOutside;
  // Occluded when a cell next to the projection holds a surface clearly in front of the plane
  // (a pole): the frame's bar there cannot be seen, so an empty segment says nothing.
  const int gi = std::min(int(u) / seg.stride, seg.grid_width - 1);
  const int gj = std::min(int(v) / seg.stride, seg.grid_height - 1);
  // Several of the 3 x 3 cells must be in front: a lone flying pixel or a noise spike at
  // range does not hide a bar.
  const double margin = 0.05 + pl.band;
  int in_front = 0;
  for (int dj = -1; dj <= 1; ++dj) {
    for (int di = -1; di <= 1; ++di) {
      const int i = gi + di, j = gj + dj;
      if (i < 0 || j < 0 || i >= seg.grid_width || j >= seg.grid_height) continue;
      const float z = seg.points[j * seg.grid_width + i].z();
      in_front += z > 0.0f && z < q.z() - margin;
    }
  }
  return in_front >= kMinOccluderCells ? PointView::kOccluded : PointView::kVisible;
}

bool GateDetector::Impl::frameTest(const RectPlane& pl, int n_cells, bool* reached,
                                   GateDetection* gate) {
  *reached = false;
  const Eigen::Vector3d& m = pl.m;
  const Eigen::Vector3d& normal = pl.normal;
  const Eigen::Vector3d& eu = pl.eu;
  const Eigen::Vector3d& ev = pl.ev;
  const int cnt = pl.inliers;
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
  *reached = true;
  // The opening must be empty: a disc or a sphere's cap (corners empty, but maybe hidden by a
  // pole in front) fills it with plane inliers, a frame leaves only stray points there.
  {
    const double in = 1.5 * t;
    int inside = 0;
    for (std::size_t i = 0; i < scratch_a.size(); ++i) {
      const double x = scratch_a[i], y = scratch_b[i];
      inside += x > a0 + in && x < a1 - in && y > b0 + in && y < b1 - in;
    }
    if (inside > options.max_opening_share * double(scratch_a.size())) return false;
  }
  // Side occupancy (8 segments per side) and corner occupancy (rings leave corners empty).
  std::array<std::array<char, kRectSegments>, 4> side{};
  std::array<int, 4> corner{};
  const double tb = 1.2 * t;
  // Corner squares of 0.6 t: filled by a frame's bar ends, empty for a ring (whose nearest
  // point to a corner of its bounding square is 0.29 R from both sides, 0.29 R > t).
  const double tc = 0.6 * t;
  for (std::size_t i = 0; i < scratch_a.size(); ++i) {
    const double x = scratch_a[i], y = scratch_b[i];
    const int sx = std::clamp(int((x - a0) / W * kRectSegments), 0, kRectSegments - 1);
    const int sy = std::clamp(int((y - b0) / H * kRectSegments), 0, kRectSegments - 1);
    if (x - a0 <= tb) side[0][sy] = 1;
    if (a1 - x <= tb) side[1][sy] = 1;
    if (y - b0 <= tb) side[2][sx] = 1;
    if (b1 - y <= tb) side[3][sx] = 1;
    const bool left = x - a0 <= tc, right = a1 - x <= tc, low = y - b0 <= tc, high = b1 - y <= tc;
    if (left && low) ++corner[0];
    if (right && low) ++corner[1];
    if (left && high) ++corner[2];
    if (right && high) ++corner[3];
  }
  // Empty segments and corners count only where the frame could be seen: inside the image and
  // not behind an occluder (a pole in front cuts the frame; its pieces are joined upstream).
  double min_occ = 1.0;
  int observable_total = 0;
  for (int s = 0; s < 4; ++s) {
    int occupied = 0, observable = 0;
    for (int k = 0; k < kRectSegments; ++k) {
      if (side[s][k]) {
        ++occupied;
        ++observable;
        continue;
      }
      const double along = (k + 0.5) / kRectSegments;
      const double x = s == 0 ? a0 + 0.5 * t : s == 1 ? a1 - 0.5 * t : a0 + along * W;
      const double y = s == 2 ? b0 + 0.5 * t : s == 3 ? b1 - 0.5 * t : b0 + along * H;
      if (rectanglePointView(pl, x, y) == PointView::kVisible) ++observable;
    }
    observable_total += observable;
    if (observable < options.min_observable_segments) return false;
    min_occ = std::min(min_occ, double(occupied) / observable);
  }
  int filled_corners = 0;
  for (int k = 0; k < 4; ++k) {
    if (corner[k] >= 1) {
      ++filled_corners;
      continue;
    }
    const double x = (k % 2 == 0) ? a0 + 0.5 * tc : a1 - 0.5 * tc;
    const double y = (k < 2) ? b0 + 0.5 * tc : b1 - 0.5 * tc;
    // An empty corner counts only where it could be seen (the sides' occupancy has already
    // shown that each edge is a bar, not the image border).
    if (rectanglePointView(pl, x, y) == PointView::kVisible) return false;
  }
  if (min_occ < options.min_side_occupancy) return false;
  if (filled_corners < options.min_rect_corners) return false;
  // The front faces lie t / 2 in front of the gate's mid-plane (square bars, depth = width).
  gate->shape = core::GateShape::kRectangle;
  const double tw = barWidth(a0, a1, b0, b1, m, normal, eu, ev, t);
  gate->center = m + 0.5 * (a0 + a1) * eu + 0.5 * (b0 + b1) * ev + 0.5 * tw * normal;
  gate->normal = normal;
  gate->size = Eigen::Vector2d(W - 2.0 * tw, H - 2.0 * tw);
  gate->radius = 0.5 * gate->size.minCoeff();
  gate->tube_radius = 0.5 * tw;
  gate->inliers = static_cast<int>(scratch_a.size());
  gate->visible_fraction = double(observable_total) / (4 * kRectSegments);
  gate->confidence = std::clamp(min_occ * double(cnt) / n_cells, 0.0, 1.0);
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

bool GateDetector::Impl::tryRectangle(const std::vector<int>& cells, GateDetection* gate,
                                      bool* piece) {
  *piece = false;
  RectPlane pl;
  if (!rectanglePlane(cells, &pl)) return false;
  planeCoordinates(cells, pl);
  return frameTest(pl, static_cast<int>(cells.size()), piece, gate);
}

bool GateDetector::Impl::tryRectangleCompleted(const std::vector<int>& cells, GateDetection* gate) {
  RectPlane pl;
  if (!rectanglePlane(cells, &pl)) return false;
  planeCoordinates(cells, pl);
  // In-plane box of the piece.
  double a0 = 1e9, a1 = -1e9, b0 = 1e9, b1 = -1e9;
  for (std::size_t i = 0; i < scratch_a.size(); ++i) {
    a0 = std::min(a0, scratch_a[i]);
    a1 = std::max(a1, scratch_a[i]);
    b0 = std::min(b0, scratch_b[i]);
    b1 = std::max(b1, scratch_b[i]);
  }
  candidates.assign(cells.begin(), cells.end());
  for (int idx : cells) in_candidates[idx] = 1;
  const double plane_d = pl.normal.dot(pl.m);
  const double gap = options.rect_join_gap;
  // Span tolerance: the bar width allowed by max_bar_ratio on the piece's smaller side, at
  // least kJoinSpanFootprints grid cells at the piece's range.
  const double footprint = seg.stride * pl.m.z() / camera->fx;
  const double span_tol =
      std::max(kJoinSpanFootprints * footprint, options.max_bar_ratio * std::min(a1 - a0, b1 - b0));
  int joined = 0;
  // Other unconsumed components in the plane's band whose in-plane box lies within the join
  // gap of the piece's (the other side of a pole in front) join it.
  for (const Cluster& other : seg.clusters) {
    int in_band = 0, total = 0;
    double c0 = 1e9, c1 = -1e9, d0 = 1e9, d1 = -1e9;
    for (int idx : other.cells) {
      if (in_candidates[idx] || consumed[idx]) continue;
      ++total;
      const Eigen::Vector3d p = seg.points[idx].cast<double>();
      if (std::abs(pl.normal.dot(p - pl.m)) >= pl.band) continue;
      ++in_band;
      const Eigen::Vector3d q = rayPlanePoint(p, pl.normal, plane_d);
      const double x = (q - pl.m).dot(pl.eu), y = (q - pl.m).dot(pl.ev);
      c0 = std::min(c0, x);
      c1 = std::max(c1, x);
      d0 = std::min(d0, y);
      d1 = std::max(d1, y);
    }
    if (total < options.segmentation.min_cluster_cells || in_band < 0.6 * total) continue;
    // Beside the piece with the same span across the gap (a vertical pole leaves the top and
    // bottom bars on both sides), or inside the piece's box.
    const double gap_u = std::max({0.0, c0 - a1, a0 - c1});
    const double gap_v = std::max({0.0, d0 - b1, b0 - d1});
    const bool same_v = std::abs(d0 - b0) <= span_tol && std::abs(d1 - b1) <= span_tol;
    const bool same_u = std::abs(c0 - a0) <= span_tol && std::abs(c1 - a1) <= span_tol;
    const bool inside =
        c0 >= a0 - span_tol && c1 <= a1 + span_tol && d0 >= b0 - span_tol && d1 <= b1 + span_tol;
    if (!((same_v && gap_u <= gap) || (same_u && gap_v <= gap) || inside)) continue;
    for (int idx : other.cells) {
      if (in_candidates[idx] || consumed[idx]) continue;
      candidates.push_back(idx);
      in_candidates[idx] = 1;
    }
    ++joined;
  }
  for (int idx : candidates) in_candidates[idx] = 0;
  if (joined == 0) return false;
  if (!refitRectanglePlane(candidates, pl.normal, plane_d, &pl)) return false;
  planeCoordinates(candidates, pl);
  bool reached;
  return frameTest(pl, static_cast<int>(candidates.size()), &reached, gate);
}

}  // namespace racer::perception
