#pragma once
// A simulated MAVLink vehicle: sim::QuadrotorSim behind a Transport, answering like a PX4
// autopilot in offboard mode. It sends HEARTBEAT (4 Hz, as PX4 with its stream raised) and ODOMETRY
// (default 200 Hz), accepts SET_ATTITUDE_TARGET body rates + normalised thrust (or, with the rates
// ignored, an attitude flown by a proportional attitude loop: the failsafe hover),
// MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE (PX4 OFFBOARD) and MAV_CMD_NAV_LAND (leaves
// offboard; the ideal hold stands in for the landing) with COMMAND_ACKs. Like PX4 it only enters
// offboard while setpoints are streaming and leaves it when they stop (setpoint_timeout). Outside
// armed offboard flight it is an ideal position hold: the state is frozen (velocity and rates
// zero). Time is the caller's `now_s` (no clock inside), so tests run on simulated time.

#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "racer/core/quadrotor.h"
#include "racer/link/mavlink.h"
#include "racer/link/messages.h"
#include "racer/link/offboard_client.h"
#include "racer/link/transport.h"
#include "racer/sim/quadrotor_sim.h"

namespace racer::link {

struct SimVehicleOptions {
  std::uint8_t system_id = 1;
  std::uint8_t component_id = 1;  ///< MAV_COMP_ID_AUTOPILOT1
  double odometry_rate = 200.0;   ///< Hz, ODOMETRY stream
  /// s: 4 Hz, so that one or two lost heartbeats never reach the 0.95 s kHeartbeatTimeout
  double heartbeat_period = 0.25;
  double setpoint_timeout = 0.5;  ///< s: offboard ends when setpoints are older (PX4 0.5 s)
  double hover_throttle = -1.0;   ///< ThrustMap of the vehicle; <= 0 derives it from params
  double attitude_gain = 8.0;     ///< 1/s: body rate per rad of attitude error (attitude setpoints)
  sim::QuadrotorSimOptions sim;

  bool isValid(std::string* why) const;
};

struct SimVehicleStats {
  ParserStats parser;
  std::uint64_t setpoints_received = 0;
  std::uint64_t commands_received = 0;
  std::uint64_t odometry_sent = 0;  ///< frames that left (no UDP peer yet: not sent)
  std::uint64_t heartbeats_sent = 0;
  std::uint64_t acks_sent = 0;
  std::uint64_t land_requests = 0;
};

class SimVehicle {
 public:
  /// Throws std::invalid_argument for invalid options / params. `transport` must outlive this.
  SimVehicle(Transport& transport, const core::QuadrotorParams& params,
             const SimVehicleOptions& options = {}, const sim::QuadrotorState& initial = {},
             double t0 = 0.0);

  /// Handles received frames (waiting at most wait_ms for the first chunk), advances the
  /// simulation to now_s and sends the heartbeat / odometry that are due.
  void update(double now_s, int wait_ms = 0);

  /// Maps the true state (racer conventions, time_usec set) to the odometry the vehicle sends,
  /// e.g. a seeded error model; empty (default) sends the truth.
  using OdometryModel = std::function<OdometrySample(const OdometrySample& truth)>;
  void setOdometryModel(OdometryModel model) { odometry_model_ = std::move(model); }

  /// A silent vehicle stops sending (as if the link or the autopilot died).
  void setSilent(bool heartbeat_silent, bool odometry_silent) {
    heartbeat_silent_ = heartbeat_silent;
    odometry_silent_ = odometry_silent;
  }
  bool armed() const { return armed_; }
  bool offboard() const { return offboard_; }
  const sim::QuadrotorSim& sim() const { return sim_; }
  /// Latest setpoint as a simulator command (FLU rates, thrust in N).
  const std::optional<sim::QuadrotorCommand>& setpoint() const { return setpoint_; }
  SimVehicleStats stats() const;

 private:
  void handle(const Frame& frame, double now_s);
  void acknowledge(std::uint16_t command, std::uint8_t result, const Frame& request);
  template <typename Message>
  bool sendMessage(const Message& message);

  Transport& transport_;
  SimVehicleOptions options_;
  ThrustMap thrust_map_;
  sim::QuadrotorSim sim_;
  Parser parser_;
  std::vector<Frame> frames_;
  std::uint8_t seq_ = 0;
  double t0_;
  bool armed_ = false;
  bool offboard_ = false;
  bool heartbeat_silent_ = false;
  bool odometry_silent_ = false;
  OdometryModel odometry_model_;
  std::optional<sim::QuadrotorCommand> setpoint_;
  std::optional<Eigen::Quaterniond> attitude_target_;  ///< world_q_body; set: rates follow it
  std::optional<double> last_setpoint_time_;
  std::optional<double> last_heartbeat_;
  std::optional<double> last_odometry_;
  SimVehicleStats stats_;
};

}  // namespace racer::link
