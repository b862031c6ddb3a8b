#include "racer/planning/penalty.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace racer::planning {

void PenaltyGradient::setZero() {
  t = 0.0;
  pos.setZero();
  vel.setZero();
  acc.setZero();
  jerk.setZero();
  thrust = 0.0;
  quat.setZero();
  omega.setZero();
}

void addScaled(const PenaltyGradient& src, double scale, PenaltyGradient* dst) {
  dst->t += scale * src.t;
  dst->pos += scale * src.pos;
  dst->vel += scale * src.vel;
  dst->acc += scale * src.acc;
  dst->jerk += scale * src.jerk;
  dst->thrust += scale * src.thrust;
  dst->quat += scale * src.quat;
  dst->omega += scale * src.omega;
}

double cubicPenalty(double G, double* dpenalty_dG) {
  // Paper Eq. (inequality_cost): max(G, 0)^3, C^2 at G = 0.
  const double v = std::max(G, 0.0);
  if (dpenalty_dG != nullptr) *dpenalty_dG = 3.0 * v * v;
  return v * v * v;
}

double trapezoidWeight(int j, int kappa) {
  if (kappa <= 0) return 1.0;
  return (j == 0 || j == kappa) ? 0.5 : 1.0;
}

void PenaltyAccumulator::setTerms(std::vector<const PenaltyTerm*> terms) {
  terms_.clear();
  for (const PenaltyTerm* t : terms)
    if (t != nullptr) terms_.push_back(t);
  costs_.assign(terms_.size(), 0.0);
  max_constraint_.assign(terms_.size(), -std::numeric_limits<double>::infinity());
  violations_.assign(terms_.size(), 0);
}

void PenaltyAccumulator::clear() {
  std::fill(costs_.begin(), costs_.end(), 0.0);
  std::fill(max_constraint_.begin(), max_constraint_.end(),
            -std::numeric_limits<double>::infinity());
  std::fill(violations_.begin(), violations_.end(), 0);
}

double PenaltyAccumulator::accumulate(const PenaltySample& s, double factor,
                                      PenaltyGradient* grad) {
  double unscaled = 0.0;
  for (size_t k = 0; k < terms_.size(); ++k) {
    const PenaltyTerm& term = *terms_[k];
    if (!term.appliesTo(s)) continue;
    const double G = term.constraint(s, grad != nullptr ? &scratch_ : nullptr);
    if (std::isnan(G)) {
      // Propagate instead of hiding: the caller's finiteness guard must see it.
      ++violations_[k];
      max_constraint_[k] = G;
      costs_[k] = G;
      unscaled = G;
      continue;
    }
    max_constraint_[k] = std::max(max_constraint_[k], G);
    if (G <= 0.0) continue;
    ++violations_[k];
    double dp = 0.0;
    const double p = term.weight() * cubicPenalty(G, &dp);
    unscaled += p;
    costs_[k] += factor * p;
    if (grad != nullptr) addScaled(scratch_, factor * term.weight() * dp, grad);
  }
  return unscaled;
}

double PenaltyAccumulator::total() const {
  double sum = 0.0;
  for (double c : costs_) sum += c;
  return sum;
}

void backpropagateFlatOutputs(const FlatnessMap& map, PenaltyGradient* grad, double* grad_yaw,
                              double* grad_yaw_rate) {
  Eigen::Vector3d gv, ga, gj;
  map.backward(grad->thrust, grad->quat, grad->omega, &gv, &ga, &gj, grad_yaw, grad_yaw_rate);
  grad->vel += gv;
  grad->acc += ga;
  grad->jerk += gj;
}

}  // namespace racer::planning
