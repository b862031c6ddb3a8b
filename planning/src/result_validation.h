#pragma once
// Dense validation of a solved racing plan (internal to racer::planning): what
// RacingSummary::usable and its message say, and which failures a penalty escalation can fix.

#include <string>

#include "racer/planning/racing_optimizer.h"

namespace racer::planning {

/// Gate errors, dense limit / obstacle / floor checks, body-rate jumps at gates, path length
/// and the quality guard (detours, crawls) of result->trajectory; sets summary.usable,
/// summary.message (solver_message first) and kInfeasible when a solved plan is not usable.
void validateResult(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                    const RacingOptions& options, const std::string& solver_message,
                    RacingResult* result);

/// True when a validated result fails only on the limits (thrust, body rate) or the floor,
/// which stiffer penalties can fix; not for missed gates, detours or crawls, and not inside an
/// obstacle: escalated there, a direct path squeezed past an obstacle at exactly its margin
/// and beat the paths around it (6 obstacle collisions on the default track's seeds
/// 1000..1199 instead of 0).
bool penaltiesViolated(const RacingProblem& problem, const core::QuadrotorParams& quadrotor,
                       const RacingOptions& options, const RacingSummary& summary);

}  // namespace racer::planning
