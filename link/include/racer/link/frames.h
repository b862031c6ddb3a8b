#pragma once
// The one place where MAVLink frame conventions are converted (REP-103 / MAVROS convention):
//   wire:   local NED (x north, y east, z down), body FRD (x forward, y right, z down)
//   racer:  world z-up ENU-like (x east, y north, z up), body FLU (x forward, y left, z up)
// ned = R_ned_world * world with R_ned_world = [[0,1,0],[1,0,0],[0,0,-1]] (swap x/y, negate z);
// frd = R_frd_flu * flu with R_frd_flu = diag(1,-1,-1). Both are their own inverses.
// Attitudes: ned_R_frd = R_ned_world * world_R_flu * R_flu_frd, so a drone level with its nose
// along world +x (east) has NED yaw +90 deg.

#include <Eigen/Geometry>

namespace racer::link {

/// World (z up) vector -> local NED vector, and back (the map is an involution).
Eigen::Vector3d nedFromWorld(const Eigen::Vector3d& v_world);
Eigen::Vector3d worldFromNed(const Eigen::Vector3d& v_ned);
/// Body FLU vector -> body FRD vector, and back.
Eigen::Vector3d frdFromFlu(const Eigen::Vector3d& v_flu);
Eigen::Vector3d fluFromFrd(const Eigen::Vector3d& v_frd);
/// world_q_body (FLU) -> ned_q_frd, and back. Results are normalised with w >= 0.
Eigen::Quaterniond nedQFrdFromWorldQFlu(const Eigen::Quaterniond& world_q_flu);
Eigen::Quaterniond worldQFluFromNedQFrd(const Eigen::Quaterniond& ned_q_frd);

}  // namespace racer::link
