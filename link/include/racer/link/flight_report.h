#pragma once
// What a flight reports (`racer fly`, `racer sitl`): the JSON of its outcome and link statistics,
// and the flight as a harness::RunSummary for the log, plot and viewer writers.

#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "racer/harness/closed_loop.h"
#include "racer/link/flight_link.h"

namespace racer::link {

/// `racer fly` as one call: a FlightSession on `transport` (the map: `track`, nullopt holds the
/// start position) with the flight planner (flightExecutor), flown by runFlight with frames from
/// `device` until it ends or `stop`. `log` (may be empty) gets progress lines, one per accepted
/// plan with verbose. Throws std::invalid_argument for invalid options or inputs.
FlightRun fly(Transport& transport, const core::QuadrotorParams& quadrotor,
              datasets::LiveDevice& device, const std::optional<core::Track>& track,
              const FlightOptions& options, const FlightRunOptions& run_options, bool verbose,
              const std::function<void(const std::string&)>& log, const FlightStop& stop);

/// {phase, reason, race_time, odometry_jumps, failsafe_hover_sent, land_sent, link: {endpoint,
/// setpoint rate and intervals while racing, odometry age, heartbeats, parser counters}, frames:
/// {captured, processed, dropped, perceived, ...}, mpc_ms}. Timings are {count, median, p95, max}.
nlohmann::json flightJson(const FlightRun& run, const std::string& endpoint);
/// The flight side's fields of a run summary (replans, plans, detections, timings, gate
/// estimates) from a flight; `offset` s is added to the flight's race times.
void addFlightToSummary(const FlightResult& result, double offset, harness::RunSummary* s);
/// The flight as a run summary: the estimates stand in for the true state (a real flight has no
/// truth). Times are race time.
harness::RunSummary flightRunSummary(const FlightResult& result);
/// One object per perceived frame: {t, gates: [{center, normal, radius}], obstacles: [{center,
/// extent}]} (the lines of detections.jsonl).
std::vector<nlohmann::json> detectionsJson(const FlightResult& result);

}  // namespace racer::link
