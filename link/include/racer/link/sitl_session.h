#pragma once
// `racer sitl` as one call: the simulator as a MAVLink vehicle (SitlVehicle on IPv4 loopback
// UDP, depth frames through a FrameChannel) and `racer fly`'s flight side unchanged against it
// (FlightSession + runFlight over `udpout://127.0.0.1:PORT`, arming itself), with the prior map,
// planner and controller settings of `racer simulate` of the same seed. The lap is scored on the
// truth by the vehicle; the flight side's replans, plans and estimates are merged into it.

#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/track.h"
#include "racer/harness/closed_loop.h"

namespace racer::link {

struct SitlRunOptions {
  /// As `racer simulate`: sim (seed, threads, timeout, odometry error model: enabled = false
  /// sends the truth), scoring, pipeline (planner settings, prior or learnt motion), controller.
  harness::ClosedLoopOptions closed_loop;
  int port = 0;          ///< vehicle UDP port on 127.0.0.1 (0: ephemeral)
  bool verbose = false;  ///< one progress line per accepted plan
};

struct SitlReport {
  /// Scored on the truth like harness::ClosedLoop, with the flight side's fields (replans,
  /// plans, detections, gate estimates, timings) on world time.
  harness::RunSummary summary;
  /// {link: {setpoint rate and intervals, odometry age and rate, CRC errors and sequence gaps
  /// at both ends, ...}, depth_frames: {rendered, late, replaced_in_channel, perceived, ...},
  /// flight: {phase, reason, race_time, odometry_jumps, race_start_offset_ms}}
  nlohmann::json statistics;
  bool raced = false;  ///< the vehicle entered armed offboard flight
  /// The vehicle raced and the flight side did not end in a failsafe of its own.
  bool ok = false;
};

/// The vehicle's UDP port could not be opened.
struct SitlPortError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// One lap on the wall clock. `log` (may be empty) gets progress lines. Throws
/// std::invalid_argument for invalid options or inputs, SitlPortError for the port.
SitlReport runSitl(const core::Track& track, const core::QuadrotorParams& quadrotor,
                   const core::PinholeCamera& camera, const SitlRunOptions& options,
                   const std::function<void(const std::string&)>& log = {});

}  // namespace racer::link
