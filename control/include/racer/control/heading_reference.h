#pragma once
// The MPC reference of a plan with the heading looking ahead along it: yaw(t) is the direction
// of p(t + lookahead) - p(t) in the horizontal plane, so that a forward camera sees where the
// drone is going (the planner leaves the heading free). The yaw rate is its central
// difference. Past the plan's end: constant velocity from its end state (the polynomial's own
// extrapolation diverges).

#include <memory>

#include "racer/control/flat_reference.h"
#include "racer/core/piecewise_polynomial.h"
#include "racer/core/quadrotor.h"

namespace racer::control {

/// lookahead: s; fallback_yaw: rad, used where the path is (nearly) vertical or at rest.
ReferenceFunction headingReference(const core::QuadrotorParams& quadrotor,
                                   std::shared_ptr<const core::PiecewisePolynomial> plan,
                                   double lookahead, double fallback_yaw);

}  // namespace racer::control
