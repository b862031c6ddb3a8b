#include "racer/planning/trajectory_check.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "racer/planning/flatness.h"

namespace racer::planning {

TrajectoryStats checkTrajectory(const core::PiecewisePolynomial& trajectory,
                                const core::QuadrotorParams& quadrotor, int samples_per_piece,
                                const std::vector<ObstaclePrediction>& obstacles,
                                bool yaw_free_body_rate) {
  TrajectoryStats stats;
  stats.min_thrust = std::numeric_limits<double>::infinity();
  stats.min_obstacle_clearance = std::numeric_limits<double>::infinity();
  stats.min_height = std::numeric_limits<double>::infinity();
  FlatnessMap map(quadrotor);
  const int n = std::max(1, samples_per_piece);
  double piece_start = trajectory.startTime();
  for (const auto& piece : trajectory.pieces()) {
    for (int j = 0; j <= n; ++j) {
      const double tau = piece.duration * j / n;
      const Eigen::Vector3d pos = core::PiecewisePolynomial::evaluatePiece(piece, tau, 0);
      const Eigen::Vector3d vel = core::PiecewisePolynomial::evaluatePiece(piece, tau, 1);
      const Eigen::Vector3d acc = core::PiecewisePolynomial::evaluatePiece(piece, tau, 2);
      const Eigen::Vector3d jerk = core::PiecewisePolynomial::evaluatePiece(piece, tau, 3);
      double thrust = 0.0;
      Eigen::Vector3d omega;
      map.forward(vel, acc, jerk, 0.0, 0.0, &thrust, nullptr, &omega);
      if (yaw_free_body_rate) omega = map.bodyZRate();
      if (!pos.allFinite() || !vel.allFinite() || !std::isfinite(thrust) || !omega.allFinite()) {
        stats.finite = false;
        continue;
      }
      stats.max_thrust = std::max(stats.max_thrust, thrust);
      stats.min_thrust = std::min(stats.min_thrust, thrust);
      stats.max_body_rate = std::max(stats.max_body_rate, omega.norm());
      stats.max_speed = std::max(stats.max_speed, vel.norm());
      stats.min_height = std::min(stats.min_height, pos.z());
      for (const auto& obstacle : obstacles) {
        const Eigen::Vector3d d = pos - obstacle.motion->position(piece_start + tau);
        const double e = d.dot(obstacle.shape * d);
        stats.min_obstacle_clearance =
            std::min(stats.min_obstacle_clearance, (std::sqrt(e) - 1.0) * obstacle.min_semi_axis);
      }
    }
    piece_start += piece.duration;
  }
  if (trajectory.empty()) stats.finite = false;
  return stats;
}

bool withinLimits(const TrajectoryStats& stats, const core::QuadrotorParams& quadrotor,
                  double tolerance, std::string* why) {
  std::ostringstream out;
  if (!stats.finite) {
    out << "trajectory is not finite";
  } else if (stats.max_thrust > quadrotor.thrust_max * (1.0 + tolerance)) {
    out << "thrust " << stats.max_thrust << " N above thrust_max " << quadrotor.thrust_max;
  } else if (stats.min_thrust < quadrotor.thrust_min - tolerance * quadrotor.thrust_max) {
    out << "thrust " << stats.min_thrust << " N below thrust_min " << quadrotor.thrust_min;
  } else if (stats.max_body_rate > quadrotor.body_rate_max * (1.0 + tolerance)) {
    out << "body rate " << stats.max_body_rate << " rad/s above body_rate_max "
        << quadrotor.body_rate_max;
  } else {
    return true;
  }
  if (why) *why = out.str();
  return false;
}

}  // namespace racer::planning
