#include "racer/planning/penalty.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace racer::planning {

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
  totals_.assign(terms_.size(), TermTotals());
}

void PenaltyAccumulator::clear() { std::fill(totals_.begin(), totals_.end(), TermTotals()); }

std::vector<double> PenaltyAccumulator::costs() const {
  std::vector<double> out;
  for (const TermTotals& t : totals_) out.push_back(t.cost);
  return out;
}

std::vector<double> PenaltyAccumulator::maxConstraint() const {
  std::vector<double> out;
  for (const TermTotals& t : totals_) out.push_back(t.max_constraint);
  return out;
}

std::vector<int> PenaltyAccumulator::violations() const {
  std::vector<int> out;
  for (const TermTotals& t : totals_) out.push_back(t.violations);
  return out;
}

double PenaltyAccumulator::accumulate(const PenaltySample& s, double factor,
                                      PenaltyGradient* grad) {
  return accumulate(s, factor, grad, nullptr);
}

double PenaltyAccumulator::accumulate(const PenaltySample& s, double factor, PenaltyGradient* grad,
                                      double* contributions) {
  double unscaled = 0.0;
  for (size_t k = 0; k < terms_.size(); ++k) {
    const PenaltyTerm& term = *terms_[k];
    TermTotals& totals = totals_[k];
    if (contributions != nullptr) contributions[k] = 0.0;
    if (!term.appliesTo(s)) continue;
    // The value alone first: most terms are inactive at most points, and their gradient
    // would be thrown away. Active terms are evaluated again with it (the same G).
    const double G = term.constraint(s, nullptr);
    if (std::isnan(G)) {
      // Propagate instead of hiding: the caller's finiteness guard must see it.
      ++totals.violations;
      totals.max_constraint = G;
      if (contributions != nullptr)
        contributions[k] = G;
      else
        totals.cost = G;
      unscaled = G;
      continue;
    }
    totals.max_constraint = std::max(totals.max_constraint, G);
    if (G <= 0.0) continue;
    ++totals.violations;
    double dp = 0.0;
    const double p = term.weight() * cubicPenalty(G, &dp);
    unscaled += p;
    if (contributions != nullptr)
      contributions[k] = factor * p;
    else
      totals.cost += factor * p;
    if (grad != nullptr) {
      term.constraint(s, &scratch_);
      addScaled(scratch_, factor * term.weight() * dp, grad);
    }
  }
  return unscaled;
}

void PenaltyAccumulator::addCosts(const double* contributions) {
  // A term that did not apply contributes +0: adding it leaves the (non-negative) sum as it is.
  for (size_t k = 0; k < totals_.size(); ++k) totals_[k].cost += contributions[k];
}

void PenaltyAccumulator::mergeStatistics(const PenaltyAccumulator& other) {
  for (size_t k = 0; k < totals_.size() && k < other.totals_.size(); ++k) {
    TermTotals& mine = totals_[k];
    const TermTotals& theirs = other.totals_[k];
    // NaN marks a failed term (accumulate()): it must survive the merge.
    mine.max_constraint = std::isnan(theirs.max_constraint)
                              ? theirs.max_constraint
                              : std::max(mine.max_constraint, theirs.max_constraint);
    mine.violations += theirs.violations;
  }
}

double PenaltyAccumulator::total() const {
  double sum = 0.0;
  for (const TermTotals& t : totals_) sum += t.cost;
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
