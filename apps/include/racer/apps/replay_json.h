#pragma once
// JSON of what the runtime pipeline made of recorded or live frames, shared by `racer replay`,
// `racer live` and `racer record`.

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "racer/core/track.h"
#include "racer/runtime/replay.h"

namespace racer::apps {

nlohmann::json vec(const Eigen::Vector3d& v);
/// One line of detections.jsonl: the frame's gates (world frame) with whether the tracks used
/// them and, with ground truth, which true gate each matched; its obstacles; the visible gates.
nlohmann::json frameJson(const runtime::ReplayFrame& r, const std::string& origin,
                         const std::optional<core::Track>& truth);
/// Detection metrics against `truth`: recall, precision, counts, centre errors, per gate.
nlohmann::json detectionMetricsJson(const runtime::DetectionMetrics& m, const core::Track& truth);

}  // namespace racer::apps
