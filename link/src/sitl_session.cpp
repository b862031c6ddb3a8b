#include "racer/link/sitl_session.h"

#include <chrono>
#include <cmath>
#include <memory>
#include <thread>

#include "racer/link/flight_report.h"
#include "racer/link/sitl.h"
#include "racer/link/transport.h"

namespace racer::link {
namespace {

/// How long the vehicle may take to score the end after the flight side ended first.
constexpr int kEndPolls = 100;
constexpr auto kEndPollPeriod = std::chrono::milliseconds(5);

// The flight's reference and gate estimates into the true-state log (nearest flight row).
void mergeFlightLog(const FlightResult& flight, double offset, harness::RunSummary* s) {
  std::size_t k = 0;
  const std::vector<FlightLogRow>& rows = flight.log;
  if (rows.empty()) return;
  for (harness::LogRow& row : s->log) {
    while (k + 1 < rows.size() &&
           std::abs(rows[k + 1].t + offset - row.t) <= std::abs(rows[k].t + offset - row.t))
      ++k;
    row.p_ref_world = rows[k].p_ref_world;
    row.next_gate_estimate = rows[k].next_gate_estimate;
  }
}

FlightOptions flightOptions(const harness::ClosedLoopOptions& cl) {
  FlightOptions options;
  options.pipeline = cl.pipeline;  // as racer simulate (with its planner overrides)
  options.pipeline.threads = cl.sim.threads;
  options.controller = cl.controller;
  options.arm = true;
  options.timeout = cl.sim.timeout;
  // The lap ends when the truth reaches the finish (the vehicle's scoring, as racer simulate):
  // the flight side judging it on drifting odometry would land short of it once the drift
  // exceeds the radius (0.74 m measured on seed 3).
  options.end_at_finish = false;
  return options;
}

}  // namespace

SitlReport runSitl(const core::Track& track, const core::QuadrotorParams& quadrotor,
                   const core::PinholeCamera& camera, const SitlRunOptions& options,
                   const std::function<void(const std::string&)>& log) {
  const harness::ClosedLoopOptions& cl = options.closed_loop;
  std::string why;
  if (!cl.isValid(&why)) throw std::invalid_argument("options: " + why);
  // The vehicle: the simulator behind a loopback UDP port, frames through a channel.
  UdpOptions vehicle_udp;
  vehicle_udp.bind_address = "127.0.0.1";
  vehicle_udp.bind_port = options.port;
  std::unique_ptr<UdpTransport> vehicle_transport;
  try {
    vehicle_transport = std::make_unique<UdpTransport>(vehicle_udp);
  } catch (const std::runtime_error& e) {
    throw SitlPortError(e.what());
  }
  FrameChannel channel(camera);
  SitlOptions sitl;
  sitl.sim = cl.sim;
  sitl.scoring = cl.scoring;
  SitlVehicle vehicle(track, quadrotor, camera, sitl, *vehicle_transport, channel);

  // The flight side: racer fly's path with --mavlink udpout://127.0.0.1:PORT --arm.
  const std::string url = "udpout://127.0.0.1:" + std::to_string(vehicle_transport->localPort());
  LinkEndpoint endpoint;
  if (!parseLinkEndpoint(url, &endpoint, &why)) throw std::runtime_error(url + ": " + why);
  std::unique_ptr<Transport> transport = openTransport(endpoint);
  const FlightOptions flight_options = flightOptions(cl);
  const core::Track prior =
      harness::priorMap(track, cl.sim.seed, flight_options.pipeline.tracking.prior_motion);
  FlightSession session(*transport, quadrotor, camera, prior, flight_options, flightExecutor());
  const auto say = [&](const std::string& line) {
    if (log) log(line);
  };
  session.setLog(say, options.verbose);
  say("sitl seed " + std::to_string(cl.sim.seed) + ": vehicle on " + vehicle_transport->describe() +
      ", flight side " + url);

  vehicle.start();
  FlightRunOptions run_options;
  run_options.device_stamps_steady = true;
  const FlightRun run = runFlight(session, &channel, run_options, [&](double now) {
    if (vehicle.lapEnded()) session.finish(now, "the vehicle scored the end of the lap");
    return false;
  });
  // The flight may end first (a failsafe, its timeout): let the vehicle score the end.
  for (int i = 0; i < kEndPolls && !vehicle.lapEnded(); ++i)
    std::this_thread::sleep_for(kEndPollPeriod);
  vehicle.stop();
  const SitlResult v = vehicle.result();
  if (!v.summary.completed)
    say("sitl: FAILED: " + (v.summary.failure.empty() ? run.result.reason : v.summary.failure));

  SitlReport report;
  harness::RunSummary& s = report.summary;
  s = v.summary;
  if (!v.raced && s.failure.empty()) s.failure = "the vehicle never raced: " + run.result.reason;
  // Flight race time -> world time (the flight started racing when the ack arrived).
  const double offset =
      v.raced && run.result.race_start > 0.0 ? run.result.race_start - v.race_start : 0.0;
  addFlightToSummary(run.result, offset, &s);
  mergeFlightLog(run.result, offset, &s);
  for (const core::Gate& g : prior.gates) s.prior_gate_centers.push_back(g.center);
  s.frames_dropped = static_cast<int>(v.frames_late + v.frames_replaced + run.frames.dropped);

  nlohmann::json flight = flightJson(run, url);
  nlohmann::json& l = flight["link"];
  // Both ends' parsers: CRC errors and sequence gaps seen by the vehicle too.
  l["vehicle_crc_errors"] = v.vehicle.parser.crc_errors;
  l["vehicle_sequence_gaps"] = v.vehicle.parser.sequence_gaps;
  l["vehicle_setpoints_received"] = v.vehicle.setpoints_received;
  l["vehicle_odometry_sent"] = v.vehicle.odometry_sent;
  const core::TimingStats gaps = core::TimingStats::of(v.loop_gap_ms);
  l["vehicle_loop_gap_ms"] = {
      {"count", gaps.count}, {"median", gaps.median}, {"p95", gaps.p95}, {"max", gaps.max}};
  l["odometry_rate_hz"] = s.sim_time > 0.0 ? v.vehicle.odometry_sent / v.summary.wall_s : 0.0;
  flight["frames"]["rendered"] = v.frames_rendered;
  flight["frames"]["late"] = v.frames_late;
  flight["frames"]["replaced_in_channel"] = v.frames_replaced;
  report.statistics = {{"link", l},
                       {"depth_frames", flight["frames"]},
                       {"flight",
                        {{"phase", flight["phase"]},
                         {"reason", flight["reason"]},
                         {"race_time", flight["race_time"]},
                         {"odometry_jumps", flight["odometry_jumps"]},
                         {"race_start_offset_ms", offset * 1e3}}}};
  // A flight side that ended by itself in a failsafe, or a vehicle that never raced: no result.
  const bool stopped_by_us = run.result.reason == "stopped";
  report.raced = v.raced;
  report.ok = v.raced && !(run.result.phase == FlightPhase::kFailsafe && !stopped_by_us);
  return report;
}

}  // namespace racer::link
