// Ring completion of the gate detector: the cells a fitted circle takes back from the ground
// and from removed wall planes, and rings assembled from small pieces (a pole in front, a thin
// tube breaking up at range) before the per-component fits.
#include <algorithm>
#include <cmath>

#include "gate_detector_impl.h"

namespace racer::perception {

double GateDetector::Impl::removedPlaneDepth(const Eigen::Vector3d& ray, double z) const {
  double best = 0.0, best_gap = 1e300;
  for (const Eigen::Vector4d& pl : seg.planes) {
    // n.(s ray) + d = 0 -> s = -d / n.ray; the depth is s ray.z.
    const double nr = pl.head<3>().dot(ray);
    if (std::abs(nr) < 1e-6) continue;
    const double depth = -pl[3] / nr * ray.z();
    if (!(depth > 0.0)) continue;
    if (std::abs(depth - z) < best_gap) {
      best_gap = std::abs(depth - z);
      best = depth;
    }
  }
  return best;
}

void GateDetector::Impl::completeCandidates(const std::vector<int>& cells, const Circle3& circle,
                                            double thr) {
  candidates.assign(cells.begin(), cells.end());
  for (int idx : cells) in_candidates[idx] = 1;
  // Cells of other, unconsumed components on the RANSAC circle (3-D distance). The distance
  // to a circle is 1-Lipschitz, and a cell's bias-corrected point lies within extent + shift of
  // its component's centroid: a component whose centroid is farther than thr + extent + shift
  // from the circle has no cell within thr (the 1 mm absorbs rounding).
  const double shift = options.tube_bias * tube_r;
  for (std::size_t k = 0; k < seg.clusters.size(); ++k) {
    const Cluster& other = seg.clusters[k];
    if (pointToCircle(other.centroid.cast<double>(), circle) >
        thr + cluster_extent[k] + shift + 1e-3)
      continue;
    for (int idx : other.cells) {
      if (in_candidates[idx] || consumed[idx]) continue;
      if (distanceToCircle(idx, circle) <= thr) {
        candidates.push_back(idx);
        in_candidates[idx] = 1;
      }
    }
  }
  // Cells the ground removal took inside the circle's image bounding box (its band grows
  // with sigma(z), so it swallows the lower arc of a ring standing on or near the ground).
  // Their depth is too noisy to decide, so the test is lateral: the cell's ray meets the ring
  // plane within the tube (+ the cell footprint) of the circle, and its depth is within the
  // RANSAC band. Cells of a removed wall plane pass the same tests only when they also lie
  // ring_plane_cell_sigmas sigma(z) in front of that plane: a wall close behind a ring at range
  // takes the tube's cells into its band (3 sigma(z) is 0.6 m at 7 m), and those sit about
  // 1 sigma in front of it (median; the mixed pixels of a thin tube), while the wall's own
  // cells beside the tube scatter around it. Taking every wall cell in the lateral band
  // pulled gate estimates towards the wall (closed loop, default track, seed 5: lap 21.8 s
  // instead of 19.1 s). Speckle cells are not taken.
  Eigen::Vector3d e1, e2;
  tangentBasis(circle.normal, &e1, &e2);
  const core::PinholeCamera& cam = *camera;
  double u_min = 1e9, u_max = -1e9, v_min = 1e9, v_max = -1e9;
  constexpr int kOutlineSamples = 24;
  for (int k = 0; k < kOutlineSamples; ++k) {
    const double phi = 2.0 * M_PI * k / kOutlineSamples;
    const Eigen::Vector3d p =
        circle.center + circle.radius * (std::cos(phi) * e1 + std::sin(phi) * e2);
    if (p.z() < cam.min_range) {  // behind or at the camera: no ground cells
      // Clear the marks here too: left set, they hid these cells from later completions.
      for (int idx : candidates) in_candidates[idx] = 0;
      return;
    }
    const double u = cam.fx * p.x() / p.z() + cam.cx, v = cam.fy * p.y() / p.z() + cam.cy;
    u_min = std::min(u_min, u);
    u_max = std::max(u_max, u);
    v_min = std::min(v_min, v);
    v_max = std::max(v_max, v);
  }
  const int s = seg.stride, gw = seg.grid_width, gh = seg.grid_height;
  const int margin = 2;  // cells: the tube's projected half-width and the footprint
  const int i0 = std::max(0, int(u_min) / s - margin),
            i1 = std::min(gw - 1, int(u_max) / s + margin);
  const int j0 = std::max(0, int(v_min) / s - margin),
            j1 = std::min(gh - 1, int(v_max) / s + margin);
  const double plane_d = circle.normal.dot(circle.center);
  constexpr double kMinRayNormalCos = 0.3;  // below: the ray grazes the ring plane
  for (int gj = j0; gj <= j1; ++gj) {
    for (int gi = i0; gi <= i1; ++gi) {
      const int idx = gj * gw + gi;
      const int label = seg.labels[idx];
      const bool plane_cell = label == kPlaneLabel && options.ring_plane_cell_sigmas > 0.0;
      if ((label != kGroundLabel && !plane_cell) || in_candidates[idx] || consumed[idx]) continue;
      const Eigen::Vector3d p = seg.points[idx].cast<double>();
      if (!(p.z() > 0.0)) continue;
      const Eigen::Vector3d ray = p.normalized();
      if (plane_cell) {
        const double wall = removedPlaneDepth(ray, p.z());
        if (!(wall > 0.0) || p.z() > wall - options.ring_plane_cell_sigmas * sigma(wall)) continue;
      }
      const double rn = ray.dot(circle.normal);
      if (std::abs(rn) < kMinRayNormalCos) continue;
      const Eigen::Vector3d on_plane = (plane_d / rn) * ray;
      const double lateral = std::abs((on_plane - circle.center).norm() - circle.radius);
      const double footprint = s * on_plane.z() / cam.fx;
      if (lateral > tube_r + footprint) continue;
      if (std::abs(p.z() - on_plane.z()) > thr) continue;
      candidates.push_back(idx);
      in_candidates[idx] = 1;
    }
  }
  for (int idx : candidates) in_candidates[idx] = 0;
}

void GateDetector::Impl::joinRingPieces(const std::function<bool(GateDetection*)>& rectangle,
                                        std::vector<GateDetection>* gates) {
  const GateDetectorOptions& o = options;
  struct Piece {
    int cluster;
    int i0, i1, j0, j1;  // grid box
    double z;            // centroid depth
  };
  std::vector<Piece> pieces;
  for (std::size_t k = 0; k < seg.clusters.size(); ++k) {
    const Cluster& c = seg.clusters[k];
    // Larger than a ring's diameter, or a component that can carry its own circle (its
    // completion takes the smaller pieces): not a piece to join.
    if (cluster_extent[k] > 2.0 * o.max_radius) continue;
    if (static_cast<int>(c.cells.size()) > kMaxRingPieceCells) continue;
    Piece p{static_cast<int>(k), seg.grid_width, -1, seg.grid_height, -1, c.centroid.z()};
    bool fresh = true;
    for (int idx : c.cells) {
      if (consumed[idx]) {
        fresh = false;
        break;
      }
      const int u = idx % seg.grid_width, v = idx / seg.grid_width;
      p.i0 = std::min(p.i0, u);
      p.i1 = std::max(p.i1, u);
      p.j0 = std::min(p.j0, v);
      p.j1 = std::max(p.j1, v);
    }
    if (fresh && p.z > 0.0) pieces.push_back(p);
  }
  const int n = static_cast<int>(pieces.size());
  if (n < 2) return;
  std::vector<int> parent(n);
  for (int i = 0; i < n; ++i) parent[i] = i;
  auto root = [&parent](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      const Piece &pa = pieces[a], &pb = pieces[b];
      const Eigen::Vector3f& ca = seg.clusters[pa.cluster].centroid;
      const Eigen::Vector3f& cb = seg.clusters[pb.cluster].centroid;
      if ((ca - cb).norm() > 2.0 * o.max_radius) continue;
      // The join gap in grid cells at the nearer piece's range.
      const double z = std::min(pa.z, pb.z);
      const double gap_cells = o.ring_join_gap * camera->fx / (z * seg.stride);
      const int du = std::max({0, pb.i0 - pa.i1, pa.i0 - pb.i1});
      const int dv = std::max({0, pb.j0 - pa.j1, pa.j0 - pb.j1});
      if (std::hypot(double(du), double(dv)) > gap_cells) continue;
      parent[root(a)] = root(b);
    }
  }
  // The pass leaves the RANSAC generator as it found it: the later fits draw what they drew
  // without it, so only the cells a joined ring takes change them.
  const boost::mt19937 generator = circle_model->generator();
  std::vector<int> members;
  for (int r = 0; r < n; ++r) {
    if (root(r) != r) continue;
    members.clear();
    for (int i = 0; i < n; ++i)
      if (root(i) == r) members.push_back(i);
    if (members.size() < 2) continue;
    remaining.clear();
    for (int i : members)
      for (int idx : seg.clusters[pieces[i].cluster].cells)
        if (!consumed[idx]) remaining.push_back(idx);
    GateDetection gate;
    if (!tryRing(remaining, &gate)) continue;
    // The group must be what carries the ring: at least two of its pieces on the circle (else
    // one piece carried it, and its own fit decides later, as without the join). Its cells
    // are given back.
    int pieces_on_ring = 0;
    for (int i : members) {
      int on = 0;
      for (int idx : seg.clusters[pieces[i].cluster].cells) on += consumed[idx];
      if (on >= kMinJoinedPieceCells) ++pieces_on_ring;
    }
    // And the noise band must be narrower than the circle: 3 sigma(z) of 1.2 m at 10 m lets
    // pieces of clutter near the ground form a 1 m circle (stereo closed loop, seed 1000).
    const bool resolved = options.inlier_sigmas * sigma(gate.center.z()) < gate.radius;
    if (pieces_on_ring < 2 || !resolved) {
      for (int idx : candidates) consumed[idx] = 0;
      continue;
    }
    GateDetection rect;
    gates->push_back(rectangle && rectangle(&rect) ? rect : gate);
  }
  circle_model->setGenerator(generator);
}

}  // namespace racer::perception
