#pragma once
// What `racer simulate` writes beside its JSON: the flight log as CSV, the run figure and the
// 3-D run viewer.

#include <nlohmann/json.hpp>
#include <string>

#include "racer/core/quadrotor.h"
#include "racer/core/track.h"
#include "racer/harness/closed_loop.h"
#include "racer/viz/viewer.h"

namespace racer::apps {

/// CSV flight log (header row; t, px..qz of the true state, then reference, commands, gate
/// estimates). Throws std::runtime_error when the file cannot be written.
void writeLogCsv(const harness::RunSummary& summary, const std::string& file);
/// The run figure (figure.h): top view and speed / thrust / body-rate panels against the
/// quadrotor's limits (speed_limit <= 0: none). False when the image could not be written.
bool writePlot(const harness::RunSummary& summary, const core::Track& track,
               const core::QuadrotorParams& quadrotor, double speed_limit, const std::string& file);
/// The track's gates and obstacles into a view: motions sampled from t0 to t0 + t_end on the
/// track's clock (s), stamped 0..t_end on the view's.
void addTrackToView(const core::Track& track, double t0, double t_end,
                    viz::viewer::RunViewData* view);
/// summary.json (j), log.csv, plot.png and view.html of a run into dir (created); warnings on
/// stderr when the figure or the viewer could not be written.
void writeRunOutputs(const harness::RunSummary& s, const nlohmann::json& j,
                     const core::Track& track, const core::QuadrotorParams& quadrotor,
                     double speed_limit, const std::string& dir);
/// view.html (viewer.h); false with *error set when it could not be written.
bool writeViewer(const harness::RunSummary& summary, const core::Track& track,
                 const std::string& file, std::string* error);

}  // namespace racer::apps
