#pragma once
// Dense validation of a planned trajectory against the quadrotor's limits through the drag
// flatness map. The planner validates every result with this before handing it on.

#include <vector>

#include "racer/core/piecewise_polynomial.h"
#include "racer/core/quadrotor.h"
#include "racer/core/time_function.h"

namespace racer::planning {

/// An ellipsoid obstacle as the planner sees it: predicted centre and shape matrix H
/// (inside: (x - y)^T H (x - y) < 1), plus its smallest semi-axis for clearance in metres.
struct ObstaclePrediction {
  core::TimeFunctionPtr motion;
  Eigen::Matrix3d shape = Eigen::Matrix3d::Identity();
  double min_semi_axis = 1.0;  ///< m
};

struct TrajectoryStats {
  bool finite = true;
  double max_thrust = 0.0;     ///< N
  double min_thrust = 0.0;     ///< N
  double max_body_rate = 0.0;  ///< rad/s
  double max_speed = 0.0;      ///< m/s
  double min_height = 0.0;     ///< m, lowest z of the samples
  /// Lower bound of the distance to the nearest obstacle surface, (sqrt(E) - 1) * a_min, m;
  /// +inf without obstacles (negative inside).
  double min_obstacle_clearance = 0.0;
};

/// Samples every piece at `samples_per_piece` + 1 points (>= 1). With `yaw_free_body_rate`
/// the body rate is the tilt rate |d z_b/dt| (heading free, omega_z cancelled by yaw);
/// otherwise the body rates of zero yaw.
TrajectoryStats checkTrajectory(const core::PiecewisePolynomial& trajectory,
                                const core::QuadrotorParams& quadrotor, int samples_per_piece,
                                const std::vector<ObstaclePrediction>& obstacles = {},
                                bool yaw_free_body_rate = true);

/// Whether stats satisfy the limits with a relative overshoot `tolerance` (e.g. 0.03).
bool withinLimits(const TrajectoryStats& stats, const core::QuadrotorParams& quadrotor,
                  double tolerance, std::string* why = nullptr);

}  // namespace racer::planning
