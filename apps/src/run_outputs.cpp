#include "racer/apps/run_outputs.h"

#include <cmath>
#include <filesystem>
#include <iostream>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "racer/viz/figure.h"
#include "racer/apps/simulate_setup.h"
#include "racer/viz/viewer.h"

namespace racer::apps {
namespace {

constexpr double kObstacleSweep = 10.0;  // s of an obstacle's motion drawn in the top view
constexpr int kSweepSamples = 100;

viz::figure::GateMark gateMark(const core::Gate& gate, const Eigen::Vector3d& center) {
  return {gate.id, center, gate.yaw_deg, gate.extent()};
}

std::string title(const harness::RunSummary& s) {
  std::ostringstream t;
  t << std::fixed << std::setprecision(2) << (s.completed ? "completed" : "FAILED: " + s.failure)
    << "  lap " << s.lap_time << " s  gates " << s.gates_passed << "/" << s.gates_total
    << "  max speed " << s.max_speed << " m/s";
  return t.str();
}

}  // namespace

void writeLogCsv(const harness::RunSummary& summary, const std::string& file) {
  std::ofstream out(file);
  if (!out) throw std::runtime_error(file + ": cannot write");
  out << "t,px,py,pz,vx,vy,vz,qw,qx,qy,qz,ref_px,ref_py,ref_pz,cmd_thrust,cmd_wx,cmd_wy,cmd_wz,"
         "next_gate,gate_est_x,gate_est_y,gate_est_z,gate_true_x,gate_true_y,gate_true_z\n";
  out << std::setprecision(6);
  auto xyz = [&out](const Eigen::Vector3d& v) { out << v.x() << ',' << v.y() << ',' << v.z(); };
  for (const harness::LogRow& r : summary.log) {
    const Eigen::Quaterniond& q = r.world_q_body;
    out << r.t << ',';
    xyz(r.p_world), out << ',';
    xyz(r.v_world), out << ',' << q.w() << ',' << q.x() << ',' << q.y() << ',' << q.z() << ',';
    xyz(r.p_ref_world), out << ',' << r.command.thrust << ',';
    xyz(r.command.body_rate), out << ',' << r.next_gate << ',';
    xyz(r.next_gate_estimate), out << ',';
    xyz(r.next_gate_true), out << '\n';
  }
}

bool writePlot(const harness::RunSummary& s, const core::Track& track,
               const core::QuadrotorParams& quadrotor, double speed_limit,
               const std::string& file) {
  viz::figure::RunPlotData d;
  d.title = title(s);
  for (const harness::LogRow& r : s.log) {
    d.flown_position.push_back(r.p_world);
    d.flown_speed.push_back(r.v_world.norm());
    d.planned_path.push_back(r.p_ref_world);
    d.time.push_back(r.t);
    d.speed.push_back(r.v_world.norm());
    d.thrust.push_back(r.command.thrust);
    d.body_rate.push_back(r.command.body_rate.norm());
  }
  if (!s.global_reference.empty()) d.global_reference = s.global_reference.sample(600);
  for (std::size_t i = 0; i < track.gates.size(); ++i) {
    d.true_gates.push_back(gateMark(track.gates[i], track.gates[i].center));
    if (i < s.prior_gate_centers.size())
      d.prior_gates.push_back(gateMark(track.gates[i], s.prior_gate_centers[i]));
  }
  for (const core::Obstacle& ob : track.obstacles) {
    std::vector<Eigen::Vector3d> path;
    for (int k = 0; k <= kSweepSamples; ++k)
      path.push_back(ob.motion->position(kObstacleSweep * k / kSweepSamples));
    d.obstacle_paths.push_back(path);
    d.obstacle_radii.push_back(ob.semi_axes.head<2>().maxCoeff());
  }
  for (const harness::DetectionRecord& det : s.detections) d.detections.push_back(det.center_world);
  if (speed_limit > 0.0) d.speed_limit = speed_limit;
  d.thrust_max = quadrotor.thrust_max;
  d.thrust_min = quadrotor.thrust_min;
  d.body_rate_max = quadrotor.body_rate_max;
  for (const harness::GateCrossing& c : s.crossings) d.gate_crossing_times.push_back(c.t);
  return viz::figure::writeRunPlot(d, file);
}

void addTrackToView(const core::Track& track, double t0, double t_end,
                    viz::viewer::RunViewData* view) {
  viz::viewer::RunViewData& v = *view;
  constexpr double kMotionStep = 0.05;  // s between samples of moving gates and obstacles
  auto sampled = [&](const core::TimeFunctionPtr& motion, bool moving) {
    viz::viewer::TimedPoints points;
    const int n = moving ? static_cast<int>(std::ceil(t_end / kMotionStep)) : 0;
    for (int k = 0; k <= n; ++k) {
      points.t.push_back(k * kMotionStep);
      points.p.push_back(motion->position(t0 + k * kMotionStep));
    }
    return points;
  };
  for (const core::Gate& g : track.gates) {
    viz::viewer::ViewGate vg;
    vg.id = g.id;
    vg.shape = g.shape == core::GateShape::kRing ? "ring" : "rectangle";
    vg.radius = g.radius;
    vg.size = g.size;
    vg.thickness = g.thickness;
    vg.yaw_deg = g.yaw_deg;
    vg.center = sampled(g.motion, g.isMoving());
    v.gates.push_back(vg);
  }
  for (const core::Obstacle& ob : track.obstacles) {
    viz::viewer::ViewObstacle vo;
    vo.id = ob.id;
    vo.semi_axes = ob.semi_axes;
    vo.center = sampled(ob.motion, true);
    v.obstacles.push_back(vo);
  }
}

bool writeViewer(const harness::RunSummary& s, const core::Track& track, const std::string& file,
                 std::string* error) {
  viz::viewer::RunViewData v;
  v.title = title(s);
  for (const harness::LogRow& r : s.log) {
    v.time.push_back(r.t);
    v.position.push_back(r.p_world);
    v.speed.push_back(r.v_world.norm());
  }
  addTrackToView(track, 0.0, v.time.empty() ? 0.0 : v.time.back(), &v);
  for (const harness::PlanRecord& p : s.plans) v.plans.push_back({p.t, p.points});
  for (const harness::DetectionRecord& det : s.detections)
    v.detections.push_back({det.t, det.center_world, det.radius});
  return viz::viewer::writeRunViewer(v, file, error);
}

void writeRunOutputs(const harness::RunSummary& s, const nlohmann::json& j,
                     const core::Track& track, const core::QuadrotorParams& quadrotor,
                     double speed_limit, const std::string& dir) {
  std::filesystem::create_directories(dir);
  writeJsonFile(j, dir + "/summary.json");
  writeLogCsv(s, dir + "/log.csv");
  if (!writePlot(s, track, quadrotor, speed_limit, dir + "/plot.png"))
    std::cerr << "warning: " << dir << "/plot.png could not be written" << std::endl;
  std::string why;
  if (!writeViewer(s, track, dir + "/view.html", &why))
    std::cerr << "warning: " << dir << "/view.html: " << why << std::endl;
}

}  // namespace racer::apps
