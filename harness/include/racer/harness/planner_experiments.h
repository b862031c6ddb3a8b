#pragma once
// The paper's planner experiments as library calls (`racer experiment` prints and writes them):
//  - hard vs soft gates (§V-A.2): 5 gates, the third moving 2 m/s back and forth;
//  - topologies (§V-A.3): two gates and an ellipsoid moving between them;
//  - replans along a whole Split-S flight, with and without an SE(3) banked gate;
//  - a real narrow gap (§IV-B.2, §V-B): a slot narrower than half the drone's span.
// Each returns its rows; none reads or writes files.

#include <limits>
#include <string>
#include <vector>

#include "racer/core/track.h"
#include "racer/planning/replanner.h"

namespace racer::harness {

/// Settings the gates and topologies experiments were measured with: finer constraint
/// sampling (16 per piece), 97 % of the limits, converged to 1e-10.
planning::RacingOptions paperExperimentOptions();

struct GatesRow {
  planning::GateConstraintMode mode = planning::GateConstraintMode::kHard;
  double rho = 0.0;              ///< time weight
  double lambda_gate = 0.0;      ///< soft-gate weight (0 for hard)
  double mean_gate_error = 0.0;  ///< m, mean distance of the crossings from the gate centres
  double flight_time = 0.0;      ///< s
  double compute_ms = 0.0;
  bool usable = false;
};
/// rho in {1e3, 1e4, 1e5}, each hard and soft with lambda in {1e2, 1e3, 1e4}.
std::vector<GatesRow> hardVersusSoftGates(const core::QuadrotorParams& quadrotor);

/// One replan of the topologies scene; its candidates are the rows.
planning::ReplanOutcome topologies(const core::QuadrotorParams& quadrotor);
/// Path length of the chosen candidate (0 when none was chosen).
double chosenLength(const planning::ReplanOutcome& outcome);

struct ReplanSample {
  double t = 0.0;  ///< s on the global plan, where the replan starts
  int next_gate = 0;
  bool accepted = false;
  double compute_ms = 0.0;
  int iterations = 0;
  std::string reject_reason;
  /// m, lateral extent of the drone in the slot (narrow gap only, accepted replans).
  double extent_in_slot = std::numeric_limits<double>::quiet_NaN();
};
struct ReplanSeries {
  std::string variant;
  std::vector<ReplanSample> samples;
  int accepted = 0;
  int fit_slot = 0;  ///< narrow gap: accepted replans whose extent fits the slot
  std::vector<double> computeMs() const;
};
struct ReplanExperiment {
  bool ok = false;
  std::string message;  ///< why not ok (the global plan failed)
  double global_lap = 0.0, global_ms = 0.0;
  std::vector<ReplanSeries> series;
  double span = 0.0, slot = 0.0, global_extent_in_slot = 0.0;  ///< m, narrow gap only
};

/// Replans (the replanner's N, M) every 0.1 s from states along a global Split-S plan:
/// variant "no_gap", then "gap" (G2 crossed banked 30 degrees).
ReplanExperiment replanAlongFlight(const core::Track& split_s,
                                   const core::QuadrotorParams& quadrotor,
                                   const planning::RacingOptions& global,
                                   const planning::ReplannerOptions& replanner, int horizon);

/// A vertical slot of 0.45 x the span, to be crossed rolled 75 +- 10 degrees: a global plan
/// with the SE(3) constraint, then replans every 50 ms up to the slot, with ("se3_gap") and
/// without ("no_constraint") the constraint.
ReplanExperiment narrowGap(const core::QuadrotorParams& quadrotor, planning::RacingOptions global,
                           planning::ReplannerOptions replanner);

}  // namespace racer::harness
