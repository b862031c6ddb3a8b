#include "racer/planning/penalties.h"

#include <stdexcept>
#include <utility>

namespace racer::planning {

Eigen::Vector3d bodyZAxis(const Eigen::Vector4d& q) {
  const double w = q(0), x = q(1), y = q(2), z = q(3);
  return Eigen::Vector3d(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y));
}

// --- thrust ----------------------------------------------------------------------------------

ThrustPenaltyOptions ThrustPenaltyOptions::fromQuadrotor(const core::QuadrotorParams& q) {
  ThrustPenaltyOptions o;
  o.thrust_min = q.thrust_min;
  o.thrust_max = q.thrust_max;
  return o;
}

ThrustPenalty::ThrustPenalty(const ThrustPenaltyOptions& options)
    : options_(options),
      mean_(0.5 * (options.thrust_max + options.thrust_min)),
      radius_(0.5 * (options.thrust_max - options.thrust_min)) {
  weight_ = options.weight;
}

double ThrustPenalty::constraint(const PenaltySample& s, PenaltyGradient* grad) const {
  // Paper Eq. (physical_limits), G_t.
  const double d = s.flat.thrust - mean_;
  if (grad != nullptr) {
    grad->setZero();
    grad->thrust = 2.0 * d;
  }
  return d * d - radius_ * radius_;
}

// --- body rate -------------------------------------------------------------------------------

BodyRatePenaltyOptions BodyRatePenaltyOptions::fromQuadrotor(const core::QuadrotorParams& q) {
  BodyRatePenaltyOptions o;
  o.body_rate_max = q.body_rate_max;
  return o;
}

BodyRatePenalty::BodyRatePenalty(const BodyRatePenaltyOptions& options) : options_(options) {
  weight_ = options.weight;
}

double BodyRatePenalty::constraint(const PenaltySample& s, PenaltyGradient* grad) const {
  // Paper Eq. (physical_limits), G_b.
  if (grad != nullptr) {
    grad->setZero();
    grad->omega = 2.0 * s.flat.omega;
  }
  return s.flat.omega.squaredNorm() - options_.body_rate_max * options_.body_rate_max;
}

// --- narrow gap ------------------------------------------------------------------------------

GapTiltPenaltyOptions GapTiltPenaltyOptions::fromGateAttitude(const core::GateAttitude& attitude,
                                                              int segment, int sample_range) {
  GapTiltPenaltyOptions o;
  o.segment = segment;
  o.sample_range = sample_range;
  o.z_des = attitude.z_des;
  o.tolerance = attitude.tolerance;
  return o;
}

GapTiltPenalty::GapTiltPenalty(const GapTiltPenaltyOptions& options) : options_(options) {
  const double n = options_.z_des.norm();
  if (!(n > 0.0)) throw std::invalid_argument("GapTiltPenalty: z_des must be non-zero");
  options_.z_des /= n;
  weight_ = options.weight;
}

bool GapTiltPenalty::appliesTo(const PenaltySample& s) const {
  // Paper Eq. (narrow_gap): j <= n_ran on segment n_g, j >= kappa - n_ran on segment n_g - 1.
  if (s.segment < 0) return false;
  if (s.segment == options_.segment) return s.index <= options_.sample_range;
  if (s.segment == options_.segment - 1)
    return s.index >= s.samples_in_segment - options_.sample_range;
  return false;
}

double GapTiltPenalty::constraint(const PenaltySample& s, PenaltyGradient* grad) const {
  const Eigen::Vector4d& q = s.flat.quat;
  const Eigen::Vector3d e = bodyZAxis(q) - options_.z_des;
  if (grad != nullptr) {
    grad->setZero();
    // d(R e3)/dq, rows: components of R e3; columns: w, x, y, z.
    const double w = q(0), x = q(1), y = q(2), z = q(3);
    Eigen::Matrix<double, 3, 4> J;
    J << 2 * y, 2 * z, 2 * w, 2 * x,   //
        -2 * x, -2 * w, 2 * z, 2 * y,  //
        0, -4 * x, -4 * y, 0;
    grad->quat = 2.0 * J.transpose() * e;
  }
  return e.squaredNorm() - options_.tolerance;
}

// --- dynamic obstacle ------------------------------------------------------------------------

EllipsoidObstaclePenaltyOptions EllipsoidObstaclePenaltyOptions::fromObstacle(
    const core::Obstacle& obstacle, double threshold, core::TimeFunctionPtr prediction) {
  EllipsoidObstaclePenaltyOptions o;
  o.motion = prediction ? std::move(prediction) : obstacle.motion;
  o.shape = obstacle.shapeMatrix();
  o.threshold = threshold;
  return o;
}

EllipsoidObstaclePenalty::EllipsoidObstaclePenalty(EllipsoidObstaclePenaltyOptions options)
    : options_(std::move(options)) {
  if (!options_.motion) throw std::invalid_argument("EllipsoidObstaclePenalty: motion is null");
  options_.shape = 0.5 * (options_.shape + options_.shape.transpose()).eval();
  weight_ = options_.weight;
}

double EllipsoidObstaclePenalty::constraint(const PenaltySample& s, PenaltyGradient* grad) const {
  // Paper Eq. (dynamic): G_d = d_thr - (p - y(t))^T H (p - y(t)).
  const core::KinematicState y = options_.motion->evaluate(s.t);
  const Eigen::Vector3d d = s.pos - y.position;
  const Eigen::Vector3d Hd = options_.shape * d;
  if (grad != nullptr) {
    grad->setZero();
    grad->pos = -2.0 * Hd;
    grad->t = 2.0 * Hd.dot(y.velocity);  // dG/dt = 2 (p - y)^T H y'(t)
  }
  return options_.threshold - d.dot(Hd);
}

// --- speed -----------------------------------------------------------------------------------

SpeedPenalty::SpeedPenalty(const SpeedPenaltyOptions& options) : options_(options) {
  weight_ = options.weight;
}

double SpeedPenalty::constraint(const PenaltySample& s, PenaltyGradient* grad) const {
  if (grad != nullptr) {
    grad->setZero();
    grad->vel = 2.0 * s.vel;
  }
  return s.vel.squaredNorm() - options_.speed_max * options_.speed_max;
}

FloorPenalty::FloorPenalty(const FloorPenaltyOptions& options) : options_(options) {
  setWeight(options.weight);
}

double FloorPenalty::constraint(const PenaltySample& s, PenaltyGradient* grad) const {
  if (grad != nullptr) {
    grad->setZero();
    grad->pos.z() = -1.0;
  }
  return options_.height - s.pos.z();
}

}  // namespace racer::planning
