#pragma once
// What `racer fly` and `racer sitl` share: the flight options from the configuration, the JSON
// of a flight (phase, reason, link statistics, frames) and its outputs (summary.json,
// detections.jsonl, log.csv, plot.png, view.html).

#include <nlohmann/json.hpp>
#include <string>

#include "racer/apps/run_outputs.h"
#include "racer/harness/closed_loop.h"
#include "racer/link/flight_link.h"

namespace racer::apps {

/// Flight options with the flight planner settings of <config_dir> (as `racer live`).
link::FlightOptions flightOptions(const std::string& config_dir);
/// {phase, reason, race_time, ...} and "link" / "frames" statistics of a flight.
nlohmann::json flightJson(const link::FlightRun& run, const std::string& endpoint);
/// The flight as a run summary for the log / plot writers: the estimates stand in for the true
/// state (a real flight has no truth). Times are race time.
harness::RunSummary flightRunSummary(const link::FlightResult& result);
/// The flight side's fields of a run summary (replans, plans, detections, timings, gate
/// estimates) filled from a flight; `offset` s is added to the flight's race times.
void addFlightToSummary(const link::FlightResult& result, double offset, harness::RunSummary* s);
/// detections.jsonl of a flight into dir (created): one line per perceived frame.
void writeFlightDetections(const link::FlightResult& result, const std::string& dir);

}  // namespace racer::apps
