#include "racer/runtime/evaluation.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace racer::runtime {

// ---------------------------------------------------------------------------------------------
// Ground truth

std::vector<int> visibleGates(const core::Track& track, double t,
                              const Eigen::Isometry3d& world_T_camera,
                              const core::PinholeCamera& camera, double max_view_angle_deg) {
  const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
  const double cos_max = std::cos(max_view_angle_deg * M_PI / 180.0);
  std::vector<int> visible;
  for (std::size_t i = 0; i < track.gates.size(); ++i) {
    const core::Gate& gate = track.gates[i];
    const Eigen::Vector3d c_world = gate.motion->position(t);
    const Eigen::Vector3d sight = c_world - world_T_camera.translation();
    if (!(std::abs(sight.normalized().dot(gate.normal())) > cos_max)) continue;
    const Eigen::Vector3d c_camera = camera_T_world * c_world;
    const double z = c_camera.z();
    if (!(z >= camera.min_range && z <= camera.max_range)) continue;
    const double u = camera.fx * c_camera.x() / z + camera.cx;
    const double v = camera.fy * c_camera.y() / z + camera.cy;
    if (u >= 0.0 && u <= camera.width - 1.0 && v >= 0.0 && v <= camera.height - 1.0)
      visible.push_back(static_cast<int>(i));
  }
  return visible;
}

FrameMatch matchDetections(const std::vector<perception::GateDetection>& gates_world,
                           const core::Track& truth, double t,
                           const Eigen::Isometry3d& world_T_camera,
                           const core::PinholeCamera& camera, double match_distance,
                           double max_view_angle_deg) {
  FrameMatch m;
  m.visible = visibleGates(truth, t, world_T_camera, camera, max_view_angle_deg);
  m.detection_gate.assign(gates_world.size(), -1);
  m.detection_error.assign(gates_world.size(), 0.0);
  struct Pair {
    double distance;
    int detection, gate;
  };
  std::vector<Pair> pairs;
  for (std::size_t d = 0; d < gates_world.size(); ++d)
    for (std::size_t g = 0; g < truth.gates.size(); ++g) {
      if (truth.gates[g].shape != gates_world[d].shape) continue;
      const double dist = (truth.gates[g].motion->position(t) - gates_world[d].center).norm();
      if (dist < match_distance) pairs.push_back({dist, int(d), int(g)});
    }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
    return a.distance < b.distance || (a.distance == b.distance && a.detection < b.detection);
  });
  std::vector<bool> gate_taken(truth.gates.size(), false);
  for (const Pair& p : pairs) {
    if (m.detection_gate[p.detection] >= 0 || gate_taken[p.gate]) continue;
    m.detection_gate[p.detection] = p.gate;
    m.detection_error[p.detection] = p.distance;
    gate_taken[p.gate] = true;
  }
  return m;
}

DetectionMetrics::DetectionMetrics(int num_gates) : gates_(num_gates) {}

void DetectionMetrics::add(const FrameMatch& match) {
  std::vector<bool> matched(gates_.size(), false);
  for (std::size_t d = 0; d < match.detection_gate.size(); ++d) {
    ++detections_;
    const int g = match.detection_gate[d];
    if (g < 0 || g >= static_cast<int>(gates_.size())) continue;
    ++true_positives_;
    ++gates_[g].true_positives;
    gates_[g].center_errors.push_back(match.detection_error[d]);
    matched[g] = true;
  }
  for (int g : match.visible) {
    if (g < 0 || g >= static_cast<int>(gates_.size())) continue;
    ++gates_[g].visible;
    if (matched[g]) ++gates_[g].visible_detected;
  }
}

int DetectionMetrics::visible() const {
  int n = 0;
  for (const Gate& g : gates_) n += g.visible;
  return n;
}

int DetectionMetrics::visibleDetected() const {
  int n = 0;
  for (const Gate& g : gates_) n += g.visible_detected;
  return n;
}

double DetectionMetrics::recall() const {
  const int v = visible();
  return v ? double(visibleDetected()) / v : std::numeric_limits<double>::quiet_NaN();
}

double DetectionMetrics::precision() const {
  return detections_ ? double(true_positives_) / detections_
                     : std::numeric_limits<double>::quiet_NaN();
}

std::vector<double> DetectionMetrics::centerErrors() const {
  std::vector<double> all;
  for (const Gate& g : gates_)
    all.insert(all.end(), g.center_errors.begin(), g.center_errors.end());
  return all;
}

}  // namespace racer::runtime
