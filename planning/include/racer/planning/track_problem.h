#pragma once
// Builds racing problems from a track: the gates of its flying order (and the finish) as
// GateTargets, its obstacles as ObstaclePredictions.

#include <vector>

#include "racer/core/track.h"
#include "racer/planning/racing_optimizer.h"

namespace racer::planning {

/// Gate target for a track gate: centre motion, normal and attitude.
GateTarget gateTarget(const core::Gate& gate);
/// Obstacle prediction from the track's own (true) motion.
ObstaclePrediction obstaclePrediction(const core::Obstacle& obstacle);

/// Problem through sequence positions [first, first + count) (clamped to the sequence), plus
/// the finish as a last static target when the range reaches the end of the sequence and
/// `include_finish` is set. Start state and time as given.
RacingProblem trackProblem(const core::Track& track, const BoundaryState& start, double start_time,
                           int first, int count, bool include_finish = true);

}  // namespace racer::planning
