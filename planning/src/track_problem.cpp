#include "racer/planning/track_problem.h"

#include <algorithm>
#include <memory>

namespace racer::planning {

GateTarget gateTarget(const core::Gate& gate) {
  GateTarget target;
  target.center = gate.motion ? gate.motion : std::make_shared<core::StaticMotion>(gate.center);
  target.normal = gate.normal();
  target.attitude = gate.attitude;
  const double r = gate.openingRadius();
  target.opening = gate.shape == core::GateShape::kRing
                       ? makeOpening(OpeningShape::kDisk, Eigen::Vector2d(r, r), target.normal)
                       : makeOpening(OpeningShape::kRectangle, 0.5 * gate.size, target.normal);
  return target;
}

ObstaclePrediction obstaclePrediction(const core::Obstacle& obstacle) {
  ObstaclePrediction p;
  p.motion =
      obstacle.motion ? obstacle.motion : std::make_shared<core::StaticMotion>(obstacle.center);
  p.shape = obstacle.shapeMatrix();
  p.min_semi_axis = obstacle.semi_axes.minCoeff();
  return p;
}

RacingProblem trackProblem(const core::Track& track, const BoundaryState& start, double start_time,
                           int first, int count, bool include_finish) {
  RacingProblem problem;
  problem.start = start;
  problem.start_time = start_time;
  const int total = static_cast<int>(track.sequence.size());
  const int last = std::min(total, first + count);
  for (int k = std::max(0, first); k < last; ++k)
    problem.gates.push_back(gateTarget(track.sequenceGate(k)));
  if (include_finish && last == total && track.finish_position) {
    GateTarget finish;
    finish.center = std::make_shared<core::StaticMotion>(*track.finish_position);
    const Eigen::Vector3d from = problem.gates.empty()
                                     ? Eigen::Vector3d(start.col(0))
                                     : problem.gates.back().center->position(start_time);
    const Eigen::Vector3d dir = *track.finish_position - from;
    finish.normal =
        dir.norm() > 1e-9 ? Eigen::Vector3d(dir.normalized()) : Eigen::Vector3d::UnitX();
    problem.gates.push_back(finish);
  }
  for (const auto& o : track.obstacles) problem.obstacles.push_back(obstaclePrediction(o));
  return problem;
}

}  // namespace racer::planning
