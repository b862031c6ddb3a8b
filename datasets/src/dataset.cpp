#include "racer/datasets/dataset.h"

#include <algorithm>
#include <cmath>

namespace racer::datasets {

void SkipLog::add(const std::string& reason, const std::string& detail) {
  ++counts_[reason];
  if (examples_.size() < kMaxExamples) examples_.push_back(detail + ": " + reason);
}

int SkipLog::total() const {
  int n = 0;
  for (const auto& [reason, count] : counts_) n += count;
  return n;
}

int SkipLog::count(const std::string& reason) const {
  const auto it = counts_.find(reason);
  return it == counts_.end() ? 0 : it->second;
}

void SkipLog::merge(const SkipLog& other) {
  for (const auto& [reason, count] : other.counts_) counts_[reason] += count;
  for (const std::string& e : other.examples_)
    if (examples_.size() < kMaxExamples) examples_.push_back(e);
}

bool PoseHistory::add(const StampedPose& pose) {
  if (!std::isfinite(pose.t) || !pose.world_T_body.matrix().allFinite()) return false;
  if (poses_.empty() || pose.t > poses_.back().t) {
    poses_.push_back(pose);
    return true;
  }
  const auto it = std::lower_bound(poses_.begin(), poses_.end(), pose.t,
                                   [](const StampedPose& p, double t) { return p.t < t; });
  if (it != poses_.end() && it->t == pose.t) return false;
  poses_.insert(it, pose);
  return true;
}

std::optional<Eigen::Isometry3d> PoseHistory::at(double t, double max_gap) const {
  if (poses_.empty() || !std::isfinite(t) || t < poses_.front().t || t > poses_.back().t)
    return std::nullopt;
  // First pose with time >= t.
  const auto hi = std::lower_bound(poses_.begin(), poses_.end(), t,
                                   [](const StampedPose& p, double tt) { return p.t < tt; });
  if (hi->t == t) return hi->world_T_body;
  const auto lo = hi - 1;
  if (hi->t - lo->t > max_gap) return std::nullopt;
  const double a = (t - lo->t) / (hi->t - lo->t);
  const Eigen::Quaterniond q0(lo->world_T_body.rotation()), q1(hi->world_T_body.rotation());
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = q0.slerp(a, q1).normalized().toRotationMatrix();
  out.translation() =
      (1.0 - a) * lo->world_T_body.translation() + a * hi->world_T_body.translation();
  return out;
}

}  // namespace racer::datasets
