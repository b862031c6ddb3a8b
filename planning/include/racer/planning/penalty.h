#pragma once
// Penalty-term interface shared by all inequality constraints of the racing planner (paper
// §IV-B, Eq. (inequality_cost)):
//   J_x = sum_n T_n / kappa_n sum_j w_j max(G_x(n, j), 0)^3,   cost = sum_x lambda_x J_x,
// with trapezoid weights w_j. A term evaluates its constraint function G at one constraint point
// (sample) and its gradient w.r.t. the sample's quantities; PenaltyAccumulator does the
// weighting, the cubic penalty and the per-term bookkeeping, so that no caller re-implements the
// penalty loop. FlatOutputs gradients are chained to vel/acc/jerk with backpropagateFlatOutputs.

#include <Eigen/Core>
#include <limits>
#include <vector>

#include "racer/planning/flatness.h"

namespace racer::planning {

struct FlatOutputs {
  double thrust = 0;                                ///< collective thrust, N
  Eigen::Vector4d quat{1, 0, 0, 0};                 ///< w, x, y, z; body -> world
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();  ///< body rates, rad/s
};

/// One constraint point: sampled derivatives at absolute time t, flat outputs computed from them.
struct PenaltySample {
  double t = 0;  // absolute time, s
  Eigen::Vector3d pos = Eigen::Vector3d::Zero(), vel = Eigen::Vector3d::Zero(),
                  acc = Eigen::Vector3d::Zero(), jerk = Eigen::Vector3d::Zero();
  FlatOutputs flat;
  int segment = 0;             // index of the segment (gate ahead) the sample is on
  int index = 0;               // j in 0..kappa of the sample within the segment
  int samples_in_segment = 0;  // kappa of that segment
};

/// Gradient of a term's constraint function G w.r.t. the sample's quantities. `t` is the partial
/// derivative w.r.t. the explicit time (pos, vel, ... held fixed), e.g. through an obstacle
/// prediction y(t); the dependence of the sampled derivatives on time is the caller's.
struct PenaltyGradient {
  double t = 0;
  Eigen::Vector3d pos = Eigen::Vector3d::Zero(), vel = Eigen::Vector3d::Zero(),
                  acc = Eigen::Vector3d::Zero(), jerk = Eigen::Vector3d::Zero();
  double thrust = 0;
  Eigen::Vector4d quat = Eigen::Vector4d::Zero();
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();
  void setZero() {
    t = 0.0;
    pos.setZero();
    vel.setZero();
    acc.setZero();
    jerk.setZero();
    thrust = 0.0;
    quat.setZero();
    omega.setZero();
  }
};

/// *dst += scale * src, field by field. (Inline, as setZero(): the planner calls both for
/// every active term at every constraint point.)
inline void addScaled(const PenaltyGradient& src, double scale, PenaltyGradient* dst) {
  dst->t += scale * src.t;
  dst->pos += scale * src.pos;
  dst->vel += scale * src.vel;
  dst->acc += scale * src.acc;
  dst->jerk += scale * src.jerk;
  dst->thrust += scale * src.thrust;
  dst->quat += scale * src.quat;
  dst->omega += scale * src.omega;
}

/// Interface of one inequality constraint G_x(sample) <= 0. Implementations are immutable after
/// construction (apart from the weight) and their constraint() is thread-safe and allocation-free.
class PenaltyTerm {
 public:
  virtual ~PenaltyTerm() = default;
  virtual const char* name() const = 0;
  double weight() const { return weight_; }  // lambda_x
  void setWeight(double weight) { weight_ = weight; }
  /// Whether the term is evaluated at this sample (e.g. the gap term only near its gate).
  virtual bool appliesTo(const PenaltySample& s) const { return true; }
  /// Constraint value G (G > 0 means violated) and, if grad != nullptr, dG (overwritten).
  /// G must not depend on whether grad is given: PenaltyAccumulator asks for the value alone
  /// and for the gradient only where G > 0.
  virtual double constraint(const PenaltySample& s, PenaltyGradient* grad) const = 0;

 protected:
  double weight_ = 1.0;
};

/// Cubic penalty of paper Eq. (inequality cost): returns max(G,0)^3 and sets *dpenalty_dG = 3
/// max(G,0)^2 (dpenalty_dG may be null).
double cubicPenalty(double G, double* dpenalty_dG);

/// Trapezoid weight (1/2 at j = 0 and j = kappa, 1 otherwise; 1 for kappa = 0).
double trapezoidWeight(int j, int kappa);

/// Sums lambda_x * factor * max(G_x, 0)^3 over a fixed list of terms, sample by sample, keeping
/// a per-term cost breakdown and accumulating the gradient. `factor` is what the caller's
/// quadrature assigns to the sample, normally trapezoidWeight(j, kappa) * T_n / kappa_n.
/// Terms are not owned and must outlive the accumulator. No allocation after setTerms().
/// Not thread-safe per instance (one accumulator per thread; terms may be shared).
class PenaltyAccumulator {
 public:
  PenaltyAccumulator() = default;
  explicit PenaltyAccumulator(std::vector<const PenaltyTerm*> terms) { setTerms(std::move(terms)); }

  /// Replaces the term list (null entries are ignored) and clears the costs.
  void setTerms(std::vector<const PenaltyTerm*> terms);
  const std::vector<const PenaltyTerm*>& terms() const { return terms_; }

  /// Zeroes the per-term costs and the violation counters.
  void clear();

  /// Adds factor * sum_x lambda_x max(G_x, 0)^3 over the terms that apply to `s` to the costs
  /// and, if grad != nullptr, factor * sum_x lambda_x 3 max(G_x, 0)^2 dG_x to *grad (accumulated,
  /// NOT overwritten). Returns the unscaled sum_x lambda_x max(G_x, 0)^3, i.e. d(added cost) /
  /// d(factor), which the caller needs for the dependence of factor on the durations.
  /// A NaN constraint value is propagated into the returned value, costs() and total() (and
  /// counted as a violation), never silently dropped; the gradient is then not updated.
  double accumulate(const PenaltySample& s, double factor, PenaltyGradient* grad);
  /// Same, but the weighted costs are written to contributions[k] (0 for a term that does not
  /// apply or is satisfied) instead of being added: parts of one sum evaluated on several
  /// threads are then added with addCosts() in one fixed order, as one thread would have.
  double accumulate(const PenaltySample& s, double factor, PenaltyGradient* grad,
                    double* contributions);
  /// Adds contributions[k] (one per term, as written by accumulate()) to the costs.
  void addCosts(const double* contributions);
  /// Keeps the larger constraint values and adds the violation counts of another accumulator
  /// over the same terms (costs are not touched: see addCosts()).
  void mergeStatistics(const PenaltyAccumulator& other);

  /// Accumulated weighted cost sum_x lambda_x J_x.
  double total() const;
  /// Per-term costs lambda_x J_x, in the order of terms().
  std::vector<double> costs() const;
  /// Per-term largest G seen since clear() (-inf when the term never applied).
  std::vector<double> maxConstraint() const;
  /// Per-term number of samples with G > 0 since clear().
  std::vector<int> violations() const;

 private:
  // One cache line per term: accumulators used by different threads at once (one per
  // planner evaluation thread) must not share lines they write for every sample.
  struct alignas(64) TermTotals {
    double cost = 0.0;
    double max_constraint = -std::numeric_limits<double>::infinity();
    int violations = 0;
  };
  std::vector<const PenaltyTerm*> terms_;
  std::vector<TermTotals> totals_;
  PenaltyGradient scratch_;
};

/// Chains the flat-output part of `grad` (thrust, quat, omega) through map.backward() at the
/// point of the map's last forward() and ADDS the result to grad->vel, acc, jerk; the yaw and
/// yaw-rate gradients are returned through the optional pointers (overwritten). The thrust,
/// quat and omega fields of `grad` are left unchanged. No allocation.
void backpropagateFlatOutputs(const FlatnessMap& map, PenaltyGradient* grad,
                              double* grad_yaw = nullptr, double* grad_yaw_rate = nullptr);

}  // namespace racer::planning
