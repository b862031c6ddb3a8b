#pragma once
// Software in the loop (`racer sitl`): the quadrotor simulator as a MAVLink vehicle on its own
// threads, on the wall clock, for the unchanged flight side (flight_link.h).
//
//   vehicle thread   SimVehicle (sim::QuadrotorSim answering like PX4 in offboard) on a
//                    Transport (UDP loopback in `racer sitl`), stepped to the wall clock, and the
//                    harness's scoring on the truth (gate passages through the opening, collisions,
//                    finish, timeout)
//   camera thread    the depth renderer at camera_rate at the true pose, frames to the flight
//                    side through a FrameChannel (an in-process datasets::LiveDevice)
//
// World time 0 is the moment the vehicle is armed in offboard (the race start); moving gates and
// obstacles run on world time, as in `racer simulate` where the race starts at t = 0. Before it
// the vehicle holds its start pose (SimVehicle's ideal hold) and no frames are rendered.
// ODOMETRY carries the true state through sim::OdometryErrorModel (sim.odometry, seeded as in
// harness::ClosedLoop: drift, noise, latency with IMU propagation), or the truth when disabled.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/track.h"
#include "racer/datasets/live.h"
#include "racer/harness/closed_loop.h"
#include "racer/link/sim_vehicle.h"
#include "racer/link/transport.h"
#include "racer/runtime/gate_progress.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/odometry_error.h"
#include "racer/sim/world.h"

namespace racer::link {

/// In-process depth frames: a single slot between the simulator's camera thread and the flight
/// side's grabber. A frame not taken before the next one is published is replaced (dropped).
/// Image stamps are capture times in SteadyClock seconds.
class FrameChannel final : public datasets::LiveDevice {
 public:
  explicit FrameChannel(core::PinholeCamera camera) : camera_(std::move(camera)) {}
  void publish(datasets::DepthImage image);
  /// Ends the stream: grab() returns kEnd once the slot is empty.
  void close();
  Grab grab(double timeout_s, datasets::DepthImage* image) override;
  const core::PinholeCamera& camera() const override { return camera_; }
  std::string name() const override { return "sitl"; }
  bool scheduled() const override { return true; }  // no frames before the race: not a failure
  std::int64_t published() const;
  std::int64_t replaced() const;

 private:
  core::PinholeCamera camera_;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::optional<datasets::DepthImage> slot_;
  bool closed_ = false;
  std::int64_t published_ = 0, replaced_ = 0;
};

struct SitlOptions {
  harness::SimOptions sim;  ///< seed, camera_rate, quadrotor (dynamics, wind), render, timeout,
                            ///< log_rate, threads (renderer rows)
  harness::ScoringOptions scoring;
  SimVehicleOptions vehicle;  ///< ids, ODOMETRY rate, setpoint timeout (its `sim` is replaced)
  //  sim.odometry: the odometry error model of ODOMETRY (enabled = false: the truth).
  int link_wait_ms = 1;  ///< ms the vehicle thread waits for setpoints per iteration
  bool isValid(std::string* why) const;
};

struct SitlResult {
  /// Scored on the truth like harness::ClosedLoop (completed, lap, crossings, collisions, the
  /// true-state log with the vehicle's setpoints, render_ms, frames); the flight side's fields
  /// (replans, plans, estimates) are left for the caller to fill.
  harness::RunSummary summary;
  SimVehicleStats vehicle;
  std::int64_t frames_rendered = 0;
  /// Capture instants not rendered: more than kMaxFrameLag behind when the renderer got to
  /// them, or stepped over by a stalled vehicle loop.
  std::int64_t frames_late = 0;
  std::int64_t frames_replaced = 0;  ///< published but replaced before the flight side took them
  double race_start = 0.0;           ///< s (SteadyClock) when the vehicle entered offboard
  std::vector<double> loop_gap_ms;   ///< ms between vehicle loop iterations while racing
  bool raced = false;
};

/// s: a capture instant the renderer reaches later than this is dropped (counted late); earlier
/// ones are rendered at their capture pose and time and arrive late, as from a camera with a
/// transfer delay. Bursts of slow renders on a loaded machine then cost latency, not frames.
constexpr double kMaxFrameLag = 0.1;

class SitlVehicle {
 public:
  /// `transport` and `frames` must outlive this. Throws std::invalid_argument on bad input.
  SitlVehicle(core::Track track, const core::QuadrotorParams& quadrotor,
              const core::PinholeCamera& camera, SitlOptions options, Transport& transport,
              FrameChannel& frames);
  ~SitlVehicle();
  void start();
  /// Stops and joins the threads, closes the frame channel.
  void stop();
  /// The lap ended (finish, last gate, a miss, a collision, a timeout, offboard left).
  bool lapEnded() const { return lap_ended_.load(); }
  /// s (SteadyClock) when the lap ended; 0 before.
  double lapEndedAt() const { return lap_ended_at_.load(); }
  /// After stop().
  SitlResult result() const;

 private:
  void vehicleLoop();
  void cameraLoop();
  bool score(double t_world, const sim::QuadrotorState& state);
  void endLap(double now_steady, const std::string& failure);
  void logRow(double t_world, const sim::QuadrotorState& state);

  core::Track track_;
  core::QuadrotorParams quadrotor_;
  core::PinholeCamera camera_;
  SitlOptions options_;
  Transport& transport_;
  FrameChannel& frames_;
  sim::World world_;
  SimVehicle vehicle_;
  sim::QuadrotorSim checker_;  // collision checks of the true state on world time
  std::unique_ptr<sim::OdometryErrorModel> odometry_error_;  // vehicle thread only
  runtime::GateProgress scoring_;
  double t0_steady_ = 0.0;

  std::atomic<bool> stop_{false}, lap_ended_{false};
  std::atomic<double> lap_ended_at_{0.0};
  std::thread vehicle_thread_, camera_thread_;

  // The true state at each capture instant, for the camera thread (rendered in order).
  struct Snapshot {
    long index = 0;  ///< capture instant: index / camera_rate on world time
    double t_world = 0.0, t_steady = 0.0;
    sim::QuadrotorState state;
  };
  std::mutex snapshot_mutex_;
  std::condition_variable snapshot_ready_;
  std::deque<Snapshot> captures_;                 // guarded by snapshot_mutex_
  std::vector<Snapshot> unqueued_;                // vehicle thread: captured, not yet in captures_
  long next_capture_ = 0;                         // vehicle thread
  std::atomic<double> latest_t_world_{0.0};       // s, the vehicle's world time
  std::atomic<std::int64_t> captures_missed_{0};  // instants the vehicle loop stepped over

  // Vehicle thread only (read after join).
  SitlResult result_;
  bool finished_ = false;
  long log_index_ = 0;
  std::vector<double> render_ms_;  // camera thread only
};

}  // namespace racer::link
