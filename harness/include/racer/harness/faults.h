#pragma once
// Fault injection for soak runs: each seed draws a fault profile (dropped frames, detection
// latency, false gate detections, an odometry jump, planner failures) from its own random
// stream, so `racer simulate --seed K --faults mix` repeats seed K of a `--seeds` soak.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <string>

#include "racer/core/camera.h"
#include "racer/estimation/gate_tracks.h"
#include "racer/estimation/measurement_model.h"
#include "racer/runtime/plan_executor.h"

namespace racer::harness {

/// Upper ends of the uniform draws of drawFaultMix (documented defaults, the soak).
struct FaultMixBounds {
  double max_drop_frames = 0.4;                      ///< fraction of depth frames lost
  double max_extra_latency = 0.15;                   ///< s, added to every detection
  double max_false_gate_rate = 0.1;                  ///< false gate detections per frame
  double max_planner_failure_rate = 0.2;             ///< fraction of replans that fail
  double odometry_jump_probability = 0.25;           ///< runs with one odometry jump
  double min_jump = 0.3, max_jump = 2.0;             ///< m, jump size
  double min_jump_time = 2.0, max_jump_time = 15.0;  ///< s
  bool isValid(std::string* why) const;
};

/// What one run suffers.
struct FaultProfile {
  double drop_frames = 0.0;
  double extra_detection_latency = 0.0;                   ///< s
  double false_gate_rate = 0.0;                           ///< per frame, Bernoulli
  double planner_failure_rate = 0.0;                      ///< per replan, Bernoulli
  double jump_time = -1.0;                                ///< s; < 0: no jump
  Eigen::Vector3d jump_offset = Eigen::Vector3d::Zero();  ///< m, odometry frame
  /// Seed of the false detections' and planner failures' random streams.
  std::uint64_t stream_seed = 0;
  bool any() const;
};

/// The profile of `seed` (deterministic, independent of the run's other random streams).
FaultProfile drawFaultMix(std::uint32_t seed, const FaultMixBounds& bounds = {});

/// An executor whose solved candidates are turned into failures (rejected, reason "injected
/// planner failure") with probability `rate`, from a seeded stream; otherwise `inner`'s.
runtime::ExecutorFactory withPlannerFailures(runtime::ExecutorFactory inner, double rate,
                                             std::uint64_t seed);

/// A false gate detection (clutter that looks like a ring): a point 3-8 m in front of the
/// camera inside its field of view, as a world measurement with the detector's noise model.
estimation::GateMeasurement falseGateDetection(std::mt19937_64& rng, double t,
                                               const Eigen::Isometry3d& world_T_body,
                                               const core::PinholeCamera& camera,
                                               const estimation::DetectionNoise& noise);

}  // namespace racer::harness
