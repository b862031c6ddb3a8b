#pragma once
// Progress along the gate sequence: a passage of the next gate is a sign change (- to +) of
// n . (p - c(t)) between two samples, accepted only within crossing_zone gate extents of the
// centre (farther crossings of the infinite plane are ignored). The flight software runs it on
// its own estimates (odometry, tracked gates); the simulation harness runs it on the truth to
// score the run.

#include <Eigen/Core>
#include <optional>

#include "racer/core/track.h"

namespace racer::runtime {

struct GateCrossingEvent {
  int sequence_index = 0;
  double t = 0.0;                                    ///< s, interpolated plane crossing
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  ///< crossing point - gate centre, m
};

class GateProgress {
 public:
  GateProgress(const core::Track& track, double crossing_zone);
  /// Sample at t: position p and the next gate's centre c at t. Returns the crossing when the
  /// segment since the previous sample crossed the next gate's plane near it (and advances).
  std::optional<GateCrossingEvent> update(double t, const Eigen::Vector3d& p,
                                          const Eigen::Vector3d& c);
  int next() const { return next_; }
  bool sequenceDone() const { return next_ >= static_cast<int>(sequence_.size()); }

 private:
  std::vector<core::Gate> gates_;  // per sequence position
  std::vector<int> sequence_;
  double crossing_zone_;
  int next_ = 0;
  bool have_previous_ = false;
  double previous_t_ = 0.0, previous_side_ = 0.0;
  Eigen::Vector3d previous_p_ = Eigen::Vector3d::Zero(), previous_c_ = Eigen::Vector3d::Zero();
};

/// True when `offset` (crossing point - centre, in the gate plane) lies inside the opening.
bool insideOpening(const core::Gate& gate, const Eigen::Vector3d& offset);

}  // namespace racer::runtime
