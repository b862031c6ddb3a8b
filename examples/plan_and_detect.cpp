// Consumer of the installed racer package: plans a small track from C++ and runs the gate
// detector on a 16-bit depth PNG.
//   plan_and_detect DEPTH.png [fx fy cx cy depth_scale]
// Prints two lines, "plan: ..." and "detect: ...", and exits 0 when both worked.
#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>

#include "racer/core/track.h"
#include "racer/datasets/tum.h"
#include "racer/perception/gate_detector.h"
#include "racer/planning/racing_optimizer.h"
#include "racer/planning/track_problem.h"

namespace {

/// Three static ring gates on a gentle S, flown from rest at the origin.
racer::core::Track threeGateTrack() {
  racer::core::Track track;
  track.name = "example";
  const Eigen::Vector3d centers[] = {{6.0, 0.0, 1.5}, {12.0, 3.0, 1.5}, {18.0, 0.0, 2.0}};
  const double yaws_deg[] = {0.0, 30.0, -30.0};
  for (int k = 0; k < 3; ++k) {
    racer::core::Gate gate;
    gate.id = "g" + std::to_string(k);
    gate.center = centers[k];
    gate.yaw_deg = yaws_deg[k];
    gate.motion = std::make_shared<racer::core::StaticMotion>(gate.center);
    track.gates.push_back(gate);
    track.sequence.push_back(k);
  }
  track.start_position = Eigen::Vector3d(0.0, 0.0, 1.0);
  track.finish_position = Eigen::Vector3d(24.0, 0.0, 2.0);
  return track;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2 && argc != 7) {
    std::fprintf(stderr, "usage: %s DEPTH.png [fx fy cx cy depth_scale]\n", argv[0]);
    return 2;
  }
  // Plan through the track (time-uniform MINCO with gates as hard constraints).
  const racer::core::Track track = threeGateTrack();
  racer::planning::BoundaryState start = racer::planning::BoundaryState::Zero();
  start.col(0) = track.start_position;
  const racer::planning::RacingProblem problem =
      racer::planning::trackProblem(track, start, 0.0, 0, 3);
  const racer::planning::RacingOptimizer optimizer(racer::core::QuadrotorParams{},
                                                   racer::planning::RacingOptions{});
  const racer::planning::RacingResult plan = optimizer.solve(problem);
  std::printf("plan: usable %d, lap %.3f s, max speed %.2f m/s, %d iterations\n",
              plan.summary.usable ? 1 : 0, plan.summary.total_time, plan.summary.stats.max_speed,
              plan.summary.iterations);

  // Detect gates and obstacles in one depth frame (camera frame, no pose).
  racer::core::PinholeCamera camera;
  if (argc == 7) {
    camera.fx = std::atof(argv[2]);
    camera.fy = std::atof(argv[3]);
    camera.cx = std::atof(argv[4]);
    camera.cy = std::atof(argv[5]);
    camera.depth_scale = std::atof(argv[6]);
  }
  const cv::Mat units = cv::imread(argv[1], cv::IMREAD_UNCHANGED);
  if (units.empty() || units.type() != CV_16UC1) {
    std::fprintf(stderr, "%s: expected a 16-bit single-channel PNG\n", argv[1]);
    return 2;
  }
  camera.width = units.cols;
  camera.height = units.rows;
  const cv::Mat metres = racer::datasets::unitsToMetres(units, camera.depth_scale);
  racer::perception::GateDetector detector(racer::perception::GateDetectorOptions{});
  const racer::perception::DepthFrame frame{camera.width, camera.height, metres.ptr<float>(0)};
  const racer::perception::FrameDetections det = detector.detect(frame, camera, nullptr);
  std::printf("detect: status %s, %zu gates, %zu obstacles\n",
              racer::perception::toString(det.summary.status), det.gates.size(),
              det.obstacles.size());
  for (const auto& gate : det.gates)
    std::printf("  gate at (%.2f, %.2f, %.2f) m, radius %.2f m\n", gate.center.x(), gate.center.y(),
                gate.center.z(), gate.radius);
  return plan.summary.usable && det.summary.ok() ? 0 : 1;
}
