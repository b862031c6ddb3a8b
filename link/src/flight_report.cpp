#include "racer/link/flight_report.h"

#include <algorithm>

namespace racer::link {
namespace {

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

nlohmann::json timing(const std::vector<double>& values) {
  const core::TimingStats s = core::TimingStats::of(values);
  return {{"count", s.count}, {"median", s.median}, {"p95", s.p95}, {"max", s.max}};
}

}  // namespace

FlightRun fly(Transport& transport, const core::QuadrotorParams& quadrotor,
              datasets::LiveDevice& device, const std::optional<core::Track>& track,
              const FlightOptions& options, const FlightRunOptions& run_options, bool verbose,
              const std::function<void(const std::string&)>& log, const FlightStop& stop) {
  FlightSession session(transport, quadrotor, device.camera(), track, options, flightExecutor());
  const auto say = [&](const std::string& line) {
    if (log) log(line);
  };
  session.setLog(say, verbose);
  say("fly " + device.name() + " over " + transport.describe() +
      (track ? ", " + std::to_string(track->gates.size()) + " gates" : ", no track: hold") +
      (options.arm ? ", arming ourselves" : ", the pilot arms"));
  return runFlight(session, &device, run_options, stop);
}

nlohmann::json flightJson(const FlightRun& run, const std::string& endpoint) {
  const FlightResult& r = run.result;
  nlohmann::json j;
  j["phase"] = toString(r.phase);
  j["reason"] = r.reason;
  j["race_time"] = r.race_time;
  j["odometry_jumps"] = r.odometry_jumps;
  j["failsafe_hover_sent"] = r.failsafe_hover_sent;
  j["land_sent"] = r.land_sent;

  // Setpoint stream while racing: rate and gaps between consecutive SET_ATTITUDE_TARGETs.
  std::vector<double> racing, intervals_ms;
  for (double t : r.setpoint_times)
    if (r.race_time > 0.0 && t >= r.race_start && t <= r.race_start + r.race_time)
      racing.push_back(t);
  std::sort(racing.begin(), racing.end());
  for (std::size_t i = 1; i < racing.size(); ++i)
    intervals_ms.push_back((racing[i] - racing[i - 1]) * 1e3);
  const OffboardClientStats& s = r.link;
  nlohmann::json l;
  l["endpoint"] = endpoint;
  l["setpoints_sent"] = s.setpoints_sent;
  l["setpoint_rate_hz"] = r.race_time > 0.0 ? racing.size() / r.race_time : 0.0;
  l["setpoint_interval_ms"] = timing(intervals_ms);
  l["odometry_received"] = s.odometry_received;
  l["odometry_age_ms"] = timing(r.odometry_age_ms);
  l["control_tick_late_ms"] = timing(run.tick_late_ms);
  l["heartbeats_sent"] = s.heartbeats_sent;
  l["heartbeats_received"] = s.heartbeats_received;
  l["commands_sent"] = s.commands_sent;
  l["send_failures"] = s.send_failures;
  l["crc_errors"] = s.parser.crc_errors;
  l["garbage_bytes"] = s.parser.garbage_bytes;
  l["unknown_ids"] = s.parser.unknown_ids;
  l["sequence_gaps"] = s.parser.sequence_gaps;
  l["mavlink_frames_dropped"] = s.parser.frames_dropped;
  l["foreign_frames"] = s.foreign_frames;
  j["link"] = l;

  const datasets::LiveStats& f = run.frames;
  j["frames"] = {{"captured", f.captured},
                 {"processed", f.processed},
                 {"dropped", f.dropped},
                 {"perceived", r.frames_perceived},
                 {"without_pose", r.frames_without_pose},
                 {"before_start", r.frames_before_start},
                 {"latency_ms", timing(f.latency_ms)},
                 {"process_ms", timing(f.process_ms)}};
  j["mpc_ms"] = timing(r.mpc_ms);
  return j;
}

void addFlightToSummary(const FlightResult& r, double offset, harness::RunSummary* s) {
  const runtime::PipelineStats& ps = r.pipeline;
  s->replan_ms = core::TimingStats::of(ps.replan_ms);
  s->detect_ms = core::TimingStats::of(ps.detect_ms);
  s->mpc_ms = core::TimingStats::of(r.mpc_ms);
  s->replans = ps.replans;
  s->replans_rejected = ps.replans_rejected;
  s->replans_kept_previous = ps.replans_kept_previous;
  s->reject_reasons = ps.reject_reasons;
  s->topologies_tried = ps.topologies_tried;
  s->global_plan_ms = ps.global_plan_ms;
  s->global_lap = ps.global_lap;
  s->global_usable = ps.global_usable;
  s->global_reference = ps.global_reference;
  s->final_gate_estimates = r.final_gate_estimates;
  s->final_estimate_time = r.race_time + offset;
  for (const FlightPlanRecord& p : r.plans) s->plans.push_back({p.t + offset, p.points});
  for (const runtime::MeasurementBatch& b : r.batches)
    for (std::size_t i = 0; i < b.gates_world.size(); ++i)
      if (i < b.gate_used.size() && b.gate_used[i])
        s->detections.push_back({b.t + offset, b.gates_world[i].center, b.gates_world[i].radius});
}

harness::RunSummary flightRunSummary(const FlightResult& r) {
  harness::RunSummary s;
  s.completed = r.ok();
  if (!r.ok()) s.failure = r.reason;
  s.lap_time = r.ok() ? r.race_time : 0.0;
  s.sim_time = r.race_time;
  s.min_obstacle_clearance = 0.0;
  for (const FlightLogRow& row : r.log) {
    harness::LogRow l;
    l.t = row.t;
    l.p_world = row.estimate.p_world;
    l.v_world = row.estimate.v_world;
    l.world_q_body = row.estimate.world_q_body;
    l.p_ref_world = row.p_ref_world;
    l.command = row.command;
    l.next_gate = row.next_gate;
    l.next_gate_estimate = row.next_gate_estimate;
    l.next_gate_true = row.next_gate_estimate;  // no truth in flight
    s.max_speed = std::max(s.max_speed, row.estimate.v_world.norm());
    s.log.push_back(l);
  }
  addFlightToSummary(r, 0.0, &s);
  return s;
}

std::vector<nlohmann::json> detectionsJson(const FlightResult& r) {
  std::vector<nlohmann::json> lines;
  for (const runtime::MeasurementBatch& b : r.batches) {
    nlohmann::json gates = nlohmann::json::array(), obstacles = nlohmann::json::array();
    for (const perception::GateDetection& g : b.gates_world)
      gates.push_back({{"center", vec(g.center)}, {"normal", vec(g.normal)}, {"radius", g.radius}});
    for (const perception::ObstacleDetection& ob : b.obstacles_world)
      obstacles.push_back({{"center", vec(ob.center)}, {"extent", vec(ob.extent)}});
    lines.push_back({{"t", b.t}, {"gates", gates}, {"obstacles", obstacles}});
  }
  return lines;
}

}  // namespace racer::link
