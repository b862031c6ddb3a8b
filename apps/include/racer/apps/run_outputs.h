#pragma once
// What `racer simulate` writes beside its JSON: the flight log as CSV and the plot.

#include <string>

#include "racer/core/track.h"
#include "racer/harness/closed_loop.h"

namespace racer::apps {

/// CSV flight log (header row; t, px..qz of the true state, then reference, commands, gate
/// estimates). Throws std::runtime_error when the file cannot be written.
void writeLogCsv(const harness::RunSummary& summary, const std::string& file);
/// Top view (gates, obstacles, flown path coloured by speed, planned reference) above a speed
/// plot, as PNG. Returns false when the image could not be written.
bool writePlot(const harness::RunSummary& summary, const core::Track& track,
               const std::string& file);

}  // namespace racer::apps
