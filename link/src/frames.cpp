#include "racer/link/frames.h"

namespace racer::link {
namespace {

const Eigen::Matrix3d& nedRWorld() {
  static const Eigen::Matrix3d r = (Eigen::Matrix3d() << 0, 1, 0, 1, 0, 0, 0, 0, -1).finished();
  return r;
}
const Eigen::Matrix3d& frdRFlu() {
  static const Eigen::Matrix3d r = Eigen::Vector3d(1, -1, -1).asDiagonal();
  return r;
}
Eigen::Quaterniond canonical(Eigen::Quaterniond q) {
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return q;
}

}  // namespace

Eigen::Vector3d nedFromWorld(const Eigen::Vector3d& v_world) { return nedRWorld() * v_world; }
Eigen::Vector3d worldFromNed(const Eigen::Vector3d& v_ned) { return nedRWorld() * v_ned; }
Eigen::Vector3d frdFromFlu(const Eigen::Vector3d& v_flu) { return frdRFlu() * v_flu; }
Eigen::Vector3d fluFromFrd(const Eigen::Vector3d& v_frd) { return frdRFlu() * v_frd; }

Eigen::Quaterniond nedQFrdFromWorldQFlu(const Eigen::Quaterniond& world_q_flu) {
  const Eigen::Matrix3d ned_R_frd =
      nedRWorld() * world_q_flu.normalized().toRotationMatrix() * frdRFlu();
  return canonical(Eigen::Quaterniond(ned_R_frd));
}

Eigen::Quaterniond worldQFluFromNedQFrd(const Eigen::Quaterniond& ned_q_frd) {
  const Eigen::Matrix3d world_R_flu =
      nedRWorld() * ned_q_frd.normalized().toRotationMatrix() * frdRFlu();
  return canonical(Eigen::Quaterniond(world_R_flu));
}

}  // namespace racer::link
