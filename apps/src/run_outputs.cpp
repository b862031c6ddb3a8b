#include "racer/apps/run_outputs.h"

#include <algorithm>
#include <fstream>
#include <iomanip>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "racer/apps/plot.h"

namespace racer::apps {

void writeLogCsv(const harness::RunSummary& summary, const std::string& file) {
  std::ofstream out(file);
  if (!out) throw std::runtime_error(file + ": cannot write");
  out << "t,px,py,pz,vx,vy,vz,qw,qx,qy,qz,ref_px,ref_py,ref_pz,cmd_thrust,cmd_wx,cmd_wy,cmd_wz,"
         "next_gate,gate_est_x,gate_est_y,gate_est_z,gate_true_x,gate_true_y,gate_true_z\n";
  out << std::setprecision(6);
  for (const harness::LogRow& r : summary.log) {
    out << r.t << ',' << r.p_world.x() << ',' << r.p_world.y() << ',' << r.p_world.z() << ','
        << r.v_world.x() << ',' << r.v_world.y() << ',' << r.v_world.z() << ','
        << r.world_q_body.w() << ',' << r.world_q_body.x() << ',' << r.world_q_body.y() << ','
        << r.world_q_body.z() << ',' << r.p_ref_world.x() << ',' << r.p_ref_world.y() << ','
        << r.p_ref_world.z() << ',' << r.command.thrust << ',' << r.command.body_rate.x() << ','
        << r.command.body_rate.y() << ',' << r.command.body_rate.z() << ',' << r.next_gate << ','
        << r.next_gate_estimate.x() << ',' << r.next_gate_estimate.y() << ','
        << r.next_gate_estimate.z() << ',' << r.next_gate_true.x() << ',' << r.next_gate_true.y()
        << ',' << r.next_gate_true.z() << '\n';
  }
}

namespace {
// Jet colour map for s in [0, 1] (blue -> cyan -> yellow -> red), BGR.
cv::Scalar jet(double s) {
  s = std::clamp(s, 0.0, 1.0);
  const double r = std::clamp(1.5 - std::abs(4.0 * s - 3.0), 0.0, 1.0);
  const double g = std::clamp(1.5 - std::abs(4.0 * s - 2.0), 0.0, 1.0);
  const double b = std::clamp(1.5 - std::abs(4.0 * s - 1.0), 0.0, 1.0);
  return cv::Scalar(255 * b, 255 * g, 255 * r);
}
}  // namespace

bool writePlot(const harness::RunSummary& summary, const core::Track& track,
               const std::string& file) {
  const int width = 1000, top_height = 900, speed_height = 260;
  cv::Mat image(top_height + speed_height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  // Bounds of everything drawn in the top view.
  Eigen::AlignedBox2d box;
  box.extend(track.start_position.head<2>());
  if (track.finish_position) box.extend(track.finish_position->head<2>());
  for (const core::Gate& g : track.gates) box.extend(g.center.head<2>());
  for (const core::Obstacle& ob : track.obstacles) box.extend(ob.center.head<2>());
  for (const harness::LogRow& r : summary.log) box.extend(r.p_world.head<2>());
  const double margin = 3.0;
  const Eigen::Vector2d lo = box.min() - Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d span = box.sizes() + Eigen::Vector2d::Constant(2 * margin);
  const double scale = std::min((width - 20) / span.x(), (top_height - 40) / span.y());
  auto px = [&](const Eigen::Vector3d& p) {
    return cv::Point(static_cast<int>(10 + (p.x() - lo.x()) * scale),
                     static_cast<int>(top_height - 10 - (p.y() - lo.y()) * scale));
  };
  // Obstacles: their paths over 10 s and the ellipse at rest.
  for (const core::Obstacle& ob : track.obstacles) {
    std::vector<cv::Point> path;
    for (int k = 0; k <= 200; ++k) path.push_back(px(ob.motion->position(0.05 * k)));
    cv::polylines(image, path, false, cv::Scalar(180, 180, 250), 1, cv::LINE_AA);
    cv::ellipse(image, px(ob.center),
                cv::Size(static_cast<int>(ob.semi_axes.x() * scale),
                         static_cast<int>(ob.semi_axes.y() * scale)),
                -ob.rpy_deg.z(), 0, 360, cv::Scalar(60, 60, 220), cv::FILLED, cv::LINE_AA);
  }
  // Global reference (grey) and the flown reference (green).
  if (!summary.global_reference.empty()) {
    std::vector<cv::Point> path;
    for (const Eigen::Vector3d& p : summary.global_reference.sample(600)) path.push_back(px(p));
    cv::polylines(image, path, false, cv::Scalar(170, 170, 170), 1, cv::LINE_AA);
  }
  {
    std::vector<cv::Point> path;
    for (const harness::LogRow& r : summary.log) path.push_back(px(r.p_ref_world));
    if (path.size() > 1) cv::polylines(image, path, false, cv::Scalar(0, 160, 0), 1, cv::LINE_AA);
  }
  // Gates: true (black bar across the opening, motion path) and prior (orange cross).
  for (std::size_t i = 0; i < track.gates.size(); ++i) {
    const core::Gate& g = track.gates[i];
    drawGateTopView(&image, g, px);
    if (i < summary.prior_gate_centers.size())
      cv::drawMarker(image, px(summary.prior_gate_centers[i]), cv::Scalar(0, 140, 255),
                     cv::MARKER_TILTED_CROSS, 10, 2);
  }
  // Flown path coloured by speed.
  const double vmax = std::max(1.0, summary.max_speed);
  for (std::size_t k = 1; k < summary.log.size(); ++k)
    cv::line(image, px(summary.log[k - 1].p_world), px(summary.log[k].p_world),
             jet(summary.log[k].v_world.norm() / vmax), 2, cv::LINE_AA);
  cv::circle(image, px(track.start_position), 5, cv::Scalar(0, 150, 0), cv::FILLED);
  if (track.finish_position)
    cv::circle(image, px(*track.finish_position), 5, cv::Scalar(0, 0, 200), cv::FILLED);
  std::ostringstream title;
  title << std::fixed << std::setprecision(2) << (summary.completed ? "completed" : "FAILED")
        << "  lap " << summary.lap_time << " s  gates " << summary.gates_passed << "/"
        << summary.gates_total << "  max speed " << summary.max_speed << " m/s  (colour: speed 0.."
        << vmax << ")";
  cv::putText(image, title.str(), cv::Point(10, 22), cv::FONT_HERSHEY_SIMPLEX, 0.55,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  // Speed over time.
  const int y0 = top_height + 10, y1 = top_height + speed_height - 25;
  const double tmax = summary.log.empty() ? 1.0 : std::max(1.0, summary.log.back().t);
  cv::rectangle(image, cv::Point(50, y0), cv::Point(width - 10, y1), cv::Scalar(0, 0, 0), 1);
  auto sp = [&](double t, double v) {
    return cv::Point(static_cast<int>(50 + t / tmax * (width - 60)),
                     static_cast<int>(y1 - v / vmax * (y1 - y0)));
  };
  for (std::size_t k = 1; k < summary.log.size(); ++k)
    cv::line(image, sp(summary.log[k - 1].t, summary.log[k - 1].v_world.norm()),
             sp(summary.log[k].t, summary.log[k].v_world.norm()), cv::Scalar(200, 60, 0), 1,
             cv::LINE_AA);
  for (const harness::GateCrossing& c : summary.crossings)
    cv::line(image, sp(c.t, 0), sp(c.t, vmax), cv::Scalar(200, 200, 200), 1);
  std::ostringstream axes;
  axes << std::fixed << std::setprecision(1) << "speed (0.." << vmax << " m/s) over t (0.." << tmax
       << " s); grey lines: gate crossings";
  cv::putText(image, axes.str(), cv::Point(50, top_height + speed_height - 6),
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  try {
    return cv::imwrite(file, image);
  } catch (const cv::Exception&) {
    return false;
  }
}

}  // namespace racer::apps
