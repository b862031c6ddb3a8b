#include "racer/runtime/gate_progress.h"

#include <cmath>

namespace racer::runtime {

GateProgress::GateProgress(const core::Track& track, double crossing_zone)
    : sequence_(track.sequence), crossing_zone_(crossing_zone) {
  for (int index : track.sequence) gates_.push_back(track.gates[index]);
}

std::optional<GateCrossingEvent> GateProgress::update(double t, const Eigen::Vector3d& p,
                                                      const Eigen::Vector3d& c) {
  if (sequenceDone()) return std::nullopt;
  const core::Gate& gate = gates_[next_];
  const double side = gate.normal().dot(p - c);
  std::optional<GateCrossingEvent> event;
  if (have_previous_ && previous_side_ < 0.0 && side >= 0.0) {
    const double a = -previous_side_ / (side - previous_side_);
    const Eigen::Vector3d offset =
        (previous_p_ + a * (p - previous_p_)) - (previous_c_ + a * (c - previous_c_));
    if (offset.norm() < crossing_zone_ * gate.extent()) {
      event = GateCrossingEvent{next_, previous_t_ + a * (t - previous_t_), offset};
      ++next_;
      have_previous_ = false;  // the next gate starts with the next sample
      return event;
    }
  }
  previous_side_ = side;
  previous_p_ = p;
  previous_c_ = c;
  previous_t_ = t;
  have_previous_ = true;
  return event;
}

bool insideOpening(const core::Gate& gate, const Eigen::Vector3d& offset) {
  if (gate.shape == core::GateShape::kRing) return offset.norm() < gate.openingRadius();
  // Gate-frame axes: normal n, horizontal in-plane h = normalise(e_z x n), vertical w = n x h.
  const Eigen::Vector3d n = gate.normal();
  Eigen::Vector3d h = Eigen::Vector3d::UnitZ().cross(n);
  if (h.norm() < 1e-9) h = Eigen::Vector3d::UnitY();
  h.normalize();
  const Eigen::Vector3d w = n.cross(h);
  return std::abs(offset.dot(h)) < 0.5 * gate.size.x() &&
         std::abs(offset.dot(w)) < 0.5 * gate.size.y();
}

}  // namespace racer::runtime
