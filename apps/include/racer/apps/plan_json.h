#pragma once
// JSON views of planner results shared by `racer plan` and the experiment commands.

#include <nlohmann/json.hpp>

#include "racer/core/piecewise_polynomial.h"
#include "racer/planning/racing_optimizer.h"

namespace racer::apps {

/// {"pieces": [{"duration", "coeffs": [[c0..c5] x 3 axes]}]} (ascending powers, local time).
nlohmann::json trajectoryJson(const core::PiecewisePolynomial& trajectory);
/// Finite number or null (JSON has no inf/NaN).
nlohmann::json finiteOrNull(double value);

}  // namespace racer::apps
