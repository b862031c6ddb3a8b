#include "racer/control/quadrotor_model.h"

#include <cmath>

namespace racer::control {
namespace {
Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d s;
  s << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return s;
}
}  // namespace

Eigen::Quaterniond expQuaternion(const Eigen::Vector3d& phi) {
  const double angle = phi.norm();
  if (angle < 1e-8) {
    // Second-order Taylor expansion; normalised.
    return Eigen::Quaterniond(1.0 - angle * angle / 8.0, 0.5 * phi.x(), 0.5 * phi.y(),
                              0.5 * phi.z())
        .normalized();
  }
  const Eigen::Vector3d axis = phi / angle;
  const double s = std::sin(0.5 * angle);
  return Eigen::Quaterniond(std::cos(0.5 * angle), s * axis.x(), s * axis.y(), s * axis.z());
}

Eigen::Vector3d logQuaternion(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // shortest rotation
  const Eigen::Vector3d u = q.vec();
  const double s = u.norm();
  if (s < 1e-10) return 2.0 * u / q.w();
  return 2.0 * std::atan2(s, q.w()) * u / s;
}

Eigen::Matrix3d rightJacobian(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const Eigen::Matrix3d S = skew(phi);
  if (theta < 1e-5) return Eigen::Matrix3d::Identity() - 0.5 * S + S * S / 6.0;
  const double t2 = theta * theta;
  return Eigen::Matrix3d::Identity() - (1.0 - std::cos(theta)) / t2 * S +
         (theta - std::sin(theta)) / (t2 * theta) * S * S;
}

Eigen::Matrix3d inverseRightJacobian(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  const Eigen::Matrix3d S = skew(phi);
  if (theta < 1e-5) return Eigen::Matrix3d::Identity() + 0.5 * S + S * S / 12.0;
  const double coefficient =
      1.0 / (theta * theta) - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Eigen::Matrix3d::Identity() + 0.5 * S + coefficient * S * S;
}

TangentVector stateDifference(const ModelState& x, const ModelState& y) {
  TangentVector d;
  d.head<3>() = x.p_world - y.p_world;
  d.segment<3>(3) = x.v_world - y.v_world;
  d.tail<3>() = logQuaternion(y.world_q_body.conjugate() * x.world_q_body);
  return d;
}

ModelState stateRetract(const ModelState& x, const TangentVector& dx) {
  ModelState out;
  out.p_world = x.p_world + dx.head<3>();
  out.v_world = x.v_world + dx.segment<3>(3);
  out.world_q_body = (x.world_q_body * expQuaternion(dx.tail<3>())).normalized();
  return out;
}

QuadrotorModel::QuadrotorModel(const core::QuadrotorParams& params, double speed_epsilon)
    : params_(params), speed_epsilon_(speed_epsilon) {}

Eigen::Vector3d QuadrotorModel::acceleration(const Eigen::Vector3d& v, const Eigen::Vector3d& z,
                                             double thrust) const {
  // Published rotor-drag force -(dh I + (dv - dh) z z^T) (1 + cp |v|_e) v (Wang et al. 2022).
  const core::DragParams& d = params_.drag;
  const double speed = std::sqrt(v.squaredNorm() + speed_epsilon_);
  const Eigen::Vector3d w = (1.0 + d.cp * speed) * v;
  return thrust / params_.mass * z - params_.gravity * Eigen::Vector3d::UnitZ() -
         (d.dh * w + (d.dv - d.dh) * z.dot(w) * z) / params_.mass;
}

ModelState QuadrotorModel::step(const ModelState& x, const ModelInput& u, double dt,
                                StateJacobian* A, InputJacobian* B) const {
  const core::DragParams& d = params_.drag;
  const double m = params_.mass;
  const Eigen::Matrix3d world_R_body = x.world_q_body.toRotationMatrix();
  const Eigen::Vector3d phi = u.body_rate * dt;
  const Eigen::Vector3d phi_half = 0.5 * phi;
  const Eigen::Quaterniond q_half = expQuaternion(phi_half);
  const Eigen::Matrix3d body_R_mid = q_half.toRotationMatrix();
  const Eigen::Matrix3d world_R_mid = world_R_body * body_R_mid;
  const Eigen::Vector3d z_world = world_R_mid.col(2);
  const Eigen::Vector3d& v = x.v_world;
  const Eigen::Vector3d a = acceleration(v, z_world, u.thrust);

  const Eigen::Quaterniond q_step = expQuaternion(phi);
  ModelState next;
  next.world_q_body = (x.world_q_body * q_step).normalized();
  next.v_world = v + a * dt;
  next.p_world = x.p_world + v * dt + 0.5 * dt * dt * a;
  if (!A && !B) return next;

  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const double speed = std::sqrt(v.squaredNorm() + speed_epsilon_);
  const double speed_factor = 1.0 + d.cp * speed;
  const Eigen::Vector3d w = speed_factor * v;
  const Eigen::Matrix3d da_dz =
      (u.thrust / m) * I - ((d.dv - d.dh) / m) * (z_world.dot(w) * I + z_world * w.transpose());
  // dw/dv = (1 + cp |v|_e) I + cp v v^T / |v|_e.
  const Eigen::Matrix3d dw_dv = speed_factor * I + (d.cp / speed) * v * v.transpose();
  const Eigen::Matrix3d da_dv =
      -((d.dh * I + (d.dv - d.dh) * z_world * z_world.transpose()) * dw_dv) / m;
  if (A) {
    // z = R Exp(dtheta) R_half e3 ~ z - R [R_half e3]x dtheta.
    const Eigen::Matrix3d dz_dtheta = -world_R_body * skew(body_R_mid.col(2));
    const Eigen::Matrix3d da_dtheta = da_dz * dz_dtheta;
    A->setZero();
    A->block<3, 3>(0, 0) = I;
    A->block<3, 3>(0, 3) = dt * I + 0.5 * dt * dt * da_dv;
    A->block<3, 3>(0, 6) = 0.5 * dt * dt * da_dtheta;
    A->block<3, 3>(3, 3) = I + dt * da_dv;
    A->block<3, 3>(3, 6) = dt * da_dtheta;
    // q+ (+) dtheta+ = q Exp(dtheta) E  =>  dtheta+ = E^T dtheta (E = rotation of q_step).
    A->block<3, 3>(6, 6) = q_step.toRotationMatrix().transpose();
  }
  if (B) {
    // R_half(omega + d omega) ~ R_half Exp(Jr(phi/2) dt/2 d omega).
    const Eigen::Matrix3d dz_domega =
        -world_R_mid * skew(Eigen::Vector3d::UnitZ()) * rightJacobian(phi_half) * (0.5 * dt);
    const Eigen::Matrix3d da_domega = da_dz * dz_domega;
    B->setZero();
    B->block<3, 1>(0, 0) = 0.5 * dt * dt * z_world / m;
    B->block<3, 3>(0, 1) = 0.5 * dt * dt * da_domega;
    B->block<3, 1>(3, 0) = dt * z_world / m;
    B->block<3, 3>(3, 1) = dt * da_domega;
    B->block<3, 3>(6, 1) = rightJacobian(phi) * dt;
  }
  return next;
}

}  // namespace racer::control
