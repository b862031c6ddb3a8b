#include "racer/harness/prediction_error.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace racer::harness {

PredictionScorer::PredictionScorer(std::vector<std::string> ids, std::vector<double> horizons,
                                   double sample_period)
    : ids_(std::move(ids)), horizons_(std::move(horizons)), sample_period_(sample_period) {
  if (!(std::isfinite(sample_period_) && sample_period_ >= 0.0))
    throw std::invalid_argument("PredictionScorer: sample_period must be >= 0");
  for (double h : horizons_)
    if (!(std::isfinite(h) && h > 0.0))
      throw std::invalid_argument("PredictionScorer: horizons must be > 0");
  last_kept_.assign(ids_.size(), -std::numeric_limits<double>::infinity());
  pending_.resize(horizons_.size());
  errors_.resize(ids_.size() * horizons_.size());
}

void PredictionScorer::record(double t, int object, core::TimeFunctionPtr prediction) {
  if (object < 0 || object >= static_cast<int>(ids_.size()) || !prediction) return;
  if (t - last_kept_[object] < sample_period_ - 1e-9) return;  // tolerant of sampled clocks
  last_kept_[object] = t;
  for (std::size_t h = 0; h < horizons_.size(); ++h)
    pending_[h].push_back({t + horizons_[h], object, prediction});
}

void PredictionScorer::score(double t, const std::function<Eigen::Vector3d(int)>& truth) {
  for (std::size_t h = 0; h < horizons_.size(); ++h) {
    std::deque<Pending>& queue = pending_[h];
    while (!queue.empty() && queue.front().due <= t + 1e-12) {
      const Pending& p = queue.front();
      const double error = (p.prediction->position(p.due) - truth(p.object)).norm();
      if (std::isfinite(error)) errors_[p.object * horizons_.size() + h].push_back(error);
      queue.pop_front();
    }
  }
}

std::vector<PredictionErrors> PredictionScorer::results() const {
  std::vector<PredictionErrors> out;
  for (std::size_t o = 0; o < ids_.size(); ++o)
    for (std::size_t h = 0; h < horizons_.size(); ++h)
      out.push_back({ids_[o], horizons_[h], errors_[o * horizons_.size() + h]});
  return out;
}

}  // namespace racer::harness
