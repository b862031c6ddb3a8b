#pragma once
// Things that move as functions of time (gates, obstacles, predictions): position, velocity and
// acceleration at absolute time t. Motion models follow docs/ARCHITECTURE.md ("motion" in track files).

#include <Eigen/Core>
#include <memory>

#include "racer/core/piecewise_polynomial.h"

namespace racer::core {

struct KinematicState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
};

/// Interface: a point moving in the world frame. Implementations are immutable and thread-safe.
class TimeFunction {
 public:
  virtual ~TimeFunction() = default;
  virtual KinematicState evaluate(double t) const = 0;
  Eigen::Vector3d position(double t) const { return evaluate(t).position; }
  Eigen::Vector3d velocity(double t) const { return evaluate(t).velocity; }
  Eigen::Vector3d acceleration(double t) const { return evaluate(t).acceleration; }
};

using TimeFunctionPtr = std::shared_ptr<const TimeFunction>;

/// A time function shifted by a constant offset: the perturbed prior map, and a known motion
/// pattern plus an estimated offset.
class OffsetMotion final : public TimeFunction {
 public:
  OffsetMotion(TimeFunctionPtr base, const Eigen::Vector3d& offset)
      : base_(std::move(base)), offset_(offset) {}
  KinematicState evaluate(double t) const override;
  const Eigen::Vector3d& offset() const { return offset_; }

 private:
  TimeFunctionPtr base_;
  Eigen::Vector3d offset_;
};

/// p(t) = c.
class StaticMotion final : public TimeFunction {
 public:
  explicit StaticMotion(const Eigen::Vector3d& center) : center_(center) {}
  KinematicState evaluate(double t) const override;

 private:
  Eigen::Vector3d center_;
};

/// p(t) = c + velocity (t + phase).
class LinearMotion final : public TimeFunction {
 public:
  LinearMotion(const Eigen::Vector3d& center, const Eigen::Vector3d& velocity, double phase);
  KinematicState evaluate(double t) const override;

 private:
  Eigen::Vector3d center_, velocity_;
  double phase_;
};

/// p(t) = c + axis A tri((t + phase) v / A); tri has period 4 and goes 0 -> 1 -> 0 -> -1 -> 0
/// with slope +-1. Constant speed v between c - A axis and c + A axis; zero acceleration
/// except at the turning points (where it is reported as zero).
class BackAndForthMotion final : public TimeFunction {
 public:
  /// axis is normalised; amplitude (m) and speed (m/s) must be > 0.
  BackAndForthMotion(const Eigen::Vector3d& center, const Eigen::Vector3d& axis, double amplitude,
                     double speed, double phase);
  KinematicState evaluate(double t) const override;

 private:
  Eigen::Vector3d center_, axis_;
  double amplitude_, speed_, phase_;
};

/// p(t) = c + axis A sin(2 pi (t + phase) / P).
class SinusoidMotion final : public TimeFunction {
 public:
  SinusoidMotion(const Eigen::Vector3d& center, const Eigen::Vector3d& axis, double amplitude,
                 double period, double phase);
  KinematicState evaluate(double t) const override;

 private:
  Eigen::Vector3d center_, axis_;
  double amplitude_, omega_, phase_;
};

/// Circle of radius r about c in the plane normal to `axis`:
/// p(t) = c + r (u cos th + w sin th), th = 2 pi (t + phase) / P, where
/// u = normalise(axis x e_z) (e_x when axis is parallel to e_z) and w = axis x u, so the motion
/// is counter-clockwise about axis.
class CircleMotion final : public TimeFunction {
 public:
  CircleMotion(const Eigen::Vector3d& center, const Eigen::Vector3d& axis, double radius,
               double period, double phase);
  KinematicState evaluate(double t) const override;

 private:
  Eigen::Vector3d center_, u_, w_;
  double radius_, omega_, phase_;
};

/// A PiecewisePolynomial on the absolute clock (clamped and extrapolated past its ends).
class TrajectoryMotion final : public TimeFunction {
 public:
  explicit TrajectoryMotion(PiecewisePolynomial trajectory) : trajectory_(std::move(trajectory)) {}
  KinematicState evaluate(double t) const override;
  const PiecewisePolynomial& trajectory() const { return trajectory_; }

 private:
  PiecewisePolynomial trajectory_;
};

}  // namespace racer::core
