#include "racer/apps/replay_json.h"

#include <cmath>

#include "racer/apps/simulate_setup.h"

namespace racer::apps {

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json frameJson(const runtime::ReplayFrame& r, const std::string& origin,
                         const std::optional<core::Track>& truth) {
  const runtime::MeasurementBatch& b = r.batch;
  nlohmann::json gates = nlohmann::json::array(), obstacles = nlohmann::json::array();
  for (std::size_t i = 0; i < b.gates_world.size(); ++i) {
    const perception::GateDetection& g = b.gates_world[i];
    nlohmann::json jg = {{"center", vec(g.center)},
                         {"normal", vec(g.normal)},
                         {"radius", g.radius},
                         {"shape", g.shape == core::GateShape::kRing ? "ring" : "rectangle"},
                         {"confidence", g.confidence},
                         {"used", i < b.gate_used.size() && b.gate_used[i]}};
    if (g.shape == core::GateShape::kRectangle) jg["size"] = {g.size.x(), g.size.y()};
    if (truth && i < r.match.detection_gate.size()) {
      const int m = r.match.detection_gate[i];
      jg["true_gate"] = m >= 0 ? nlohmann::json(truth->gates[m].id) : nullptr;
      if (m >= 0) jg["center_error"] = r.match.detection_error[i];
    }
    gates.push_back(jg);
  }
  for (const perception::ObstacleDetection& ob : b.obstacles_world)
    obstacles.push_back(
        {{"center", vec(ob.center)}, {"extent", vec(ob.extent)}, {"truncated", ob.truncated}});
  nlohmann::json line = {{"t", b.t}, {"frame", origin}, {"gates", gates}, {"obstacles", obstacles}};
  if (!b.ok) line["error"] = b.message;
  if (truth) {
    nlohmann::json visible = nlohmann::json::array();
    for (int g : r.match.visible) visible.push_back(truth->gates[g].id);
    line["visible_gates"] = visible;
  }
  return line;
}

nlohmann::json detectionMetricsJson(const runtime::DetectionMetrics& m, const core::Track& truth) {
  nlohmann::json per_gate = nlohmann::json::array();
  for (std::size_t g = 0; g < m.gates().size(); ++g) {
    const runtime::DetectionMetrics::Gate& pg = m.gates()[g];
    per_gate.push_back(
        {{"id", truth.gates[g].id},
         {"visible", pg.visible},
         {"detected", pg.visible_detected},
         {"recall", pg.visible ? nlohmann::json(double(pg.visible_detected) / pg.visible)
                               : nlohmann::json(nullptr)},
         {"true_positives", pg.true_positives},
         {"center_error", timingJson(pg.center_errors)}});
  }
  // A ratio over an empty set is null with the reason beside it, never NaN.
  nlohmann::json j = {{"visible", m.visible()},
                      {"visible_detected", m.visibleDetected()},
                      {"detections", m.detections()},
                      {"true_positives", m.truePositives()},
                      {"center_error", timingJson(m.centerErrors())},
                      {"per_gate", per_gate}};
  const auto ratio = [&j](const char* key, double value, const char* why_undefined) {
    if (std::isfinite(value)) {
      j[key] = value;
    } else {
      j[key] = nullptr;
      j[std::string(key) + "_undefined"] = why_undefined;
    }
  };
  ratio("recall", m.recall(), "no gate was visible in any frame");
  ratio("precision", m.precision(), "no gate was detected in any frame");
  return j;
}

}  // namespace racer::apps
