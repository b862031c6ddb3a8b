#pragma once
// What differs between the modes, besides the frames: where the pose estimate comes from,
// where commands go, and which clock runs. Frames come from datasets::DepthSource (TUM, ROS1
// bag), datasets::LiveDevice (OpenNI2, V4L2, replay at the recorded rate) or the simulator's
// renderer (harness).

#include <optional>

#include "racer/core/quadrotor_state.h"

namespace racer::runtime {

/// The pose (and velocity) estimate the flight software uses at time t.
class OdometrySource {
 public:
  virtual ~OdometrySource() = default;
  /// nullopt when no estimate exists at t.
  virtual std::optional<core::QuadrotorState> estimate(double t) = 0;
};

/// Where the controller's commands go: the simulated quadrotor, later a flight controller.
class CommandSink {
 public:
  virtual ~CommandSink() = default;
  virtual void send(double t, const core::ThrustRateCommand& command) = 0;
};

/// The time of a mode: simulated (advanced by its owner) or the wall clock.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual double now() const = 0;  ///< s
};

class SimulatedClock final : public Clock {
 public:
  double now() const override { return t_; }
  void set(double t) { t_ = t; }

 private:
  double t_ = 0.0;
};

}  // namespace racer::runtime
