#pragma once
// Shared by the racing cost and optimiser tests: the test quadrotor and a moving obstacle.

#include <Eigen/Core>
#include <memory>

#include "racer/core/quadrotor.h"
#include "racer/core/time_function.h"
#include "racer/planning/racing_optimizer.h"

namespace racer::planning {

inline core::QuadrotorParams testQuadrotor(bool drag) {
  core::QuadrotorParams q;
  q.mass = 1.0;
  q.thrust_min = 1.0;
  q.thrust_max = 25.0;
  q.body_rate_max = 8.0;
  // Published drag form (kg/s, kg/s, s/m): the rotor-plane drag 0.3 (1 + |v| / 30) |v| N.
  if (drag) q.drag = {0.3, 0.16, 1.0 / 30.0};
  return q;
}

/// A sphere of radius 0.8 m swinging +-1.5 m along y about `center` with a 3 s period.
inline ObstaclePrediction swingingObstacle(const Eigen::Vector3d& center) {
  ObstaclePrediction o;
  o.motion =
      std::make_shared<core::SinusoidMotion>(center, Eigen::Vector3d::UnitY(), 1.5, 3.0, 0.0);
  o.shape = Eigen::Vector3d(1 / 0.64, 1 / 0.64, 1 / 0.64).asDiagonal();
  o.min_semi_axis = 0.8;
  return o;
}

}  // namespace racer::planning
