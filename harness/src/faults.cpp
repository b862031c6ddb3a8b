#include "racer/harness/faults.h"

#include <cmath>
#include <stdexcept>

#include "racer/core/random.h"
#include "racer/core/status.h"
#include "racer/runtime/perception_stage.h"

namespace racer::harness {

bool FaultMixBounds::isValid(std::string* why) const {
  auto fraction = [](double v, double hi) { return std::isfinite(v) && v >= 0.0 && v <= hi; };
  if (!fraction(max_drop_frames, 0.95))
    return core::fail(why, "max_drop_frames: must be in [0, 0.95]");
  if (!fraction(max_extra_latency, 5.0))
    return core::fail(why, "max_extra_latency: must be in [0, 5] s");
  if (!fraction(max_false_gate_rate, 1.0))
    return core::fail(why, "max_false_gate_rate: must be in [0, 1]");
  if (!fraction(max_planner_failure_rate, 1.0))
    return core::fail(why, "max_planner_failure_rate: must be in [0, 1]");
  if (!fraction(odometry_jump_probability, 1.0))
    return core::fail(why, "odometry_jump_probability: must be in [0, 1]");
  if (!(fraction(min_jump, 100.0) && fraction(max_jump, 100.0) && min_jump <= max_jump))
    return core::fail(why, "min_jump, max_jump: must satisfy 0 <= min <= max <= 100 m");
  if (!(fraction(min_jump_time, 1e4) && fraction(max_jump_time, 1e4) &&
        min_jump_time <= max_jump_time))
    return core::fail(why, "min_jump_time, max_jump_time: must satisfy 0 <= min <= max");
  return true;
}

bool FaultProfile::any() const {
  return drop_frames > 0.0 || extra_detection_latency > 0.0 || false_gate_rate > 0.0 ||
         planner_failure_rate > 0.0 || jump_time >= 0.0;
}

FaultProfile drawFaultMix(std::uint32_t seed, const FaultMixBounds& bounds) {
  std::string why;
  if (!bounds.isValid(&why)) throw std::invalid_argument("FaultMixBounds." + why);
  // Its own stream: the run's other streams (prior map, noise, wind) stay what they are.
  std::mt19937_64 rng(0xFA017ull * (static_cast<std::uint64_t>(seed) + 1ull) ^ 0x5DEECE66Dull);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  FaultProfile f;
  f.drop_frames = bounds.max_drop_frames * unit(rng);
  f.extra_detection_latency = bounds.max_extra_latency * unit(rng);
  f.false_gate_rate = bounds.max_false_gate_rate * unit(rng);
  f.planner_failure_rate = bounds.max_planner_failure_rate * unit(rng);
  if (unit(rng) < bounds.odometry_jump_probability) {
    f.jump_time = bounds.min_jump_time + (bounds.max_jump_time - bounds.min_jump_time) * unit(rng);
    Eigen::Vector3d direction = core::drawVector3(normal, rng);
    direction.z() *= 0.3;  // mostly horizontal
    if (direction.norm() < 1e-9) direction = Eigen::Vector3d::UnitX();
    f.jump_offset = (bounds.min_jump + (bounds.max_jump - bounds.min_jump) * unit(rng)) *
                    direction.normalized();
  }
  f.stream_seed = rng();
  return f;
}

namespace {

class FailingExecutor final : public runtime::PlanExecutor {
 public:
  FailingExecutor(std::unique_ptr<runtime::PlanExecutor> inner, double rate, std::uint64_t seed)
      : inner_(std::move(inner)), rate_(rate), rng_(seed) {}
  void setReference(const core::PiecewisePolynomial& reference,
                    const std::vector<double>& gate_times) override {
    inner_->setReference(reference, gate_times);
  }
  bool idle() const override { return inner_->idle(); }
  void submit(runtime::PlanCandidate candidate, double now) override {
    inner_->submit(std::move(candidate), now);
  }
  std::optional<runtime::SolvedCandidate> poll(double now) override {
    std::optional<runtime::SolvedCandidate> solved = inner_->poll(now);
    if (solved && unit_(rng_) < rate_) {
      solved->candidate.outcome.accepted = false;
      solved->candidate.outcome.reason = "injected planner failure";
      solved->candidate.outcome.rescue.reset();
      solved->candidate.trajectory.reset();
    }
    return solved;
  }

 private:
  std::unique_ptr<runtime::PlanExecutor> inner_;
  double rate_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
};

}  // namespace

runtime::ExecutorFactory withPlannerFailures(runtime::ExecutorFactory inner, double rate,
                                             std::uint64_t seed) {
  if (!(std::isfinite(rate) && rate >= 0.0 && rate <= 1.0))
    throw std::invalid_argument("planner failure rate: must be in [0, 1]");
  if (rate == 0.0) return inner;
  return [inner = std::move(inner), rate, seed](const core::QuadrotorParams& quadrotor,
                                                const planning::ReplannerOptions& options) {
    return std::unique_ptr<runtime::PlanExecutor>(
        new FailingExecutor(inner(quadrotor, options), rate, seed));
  };
}

estimation::GateMeasurement falseGateDetection(std::mt19937_64& rng, double t,
                                               const Eigen::Isometry3d& world_T_body,
                                               const core::PinholeCamera& camera,
                                               const estimation::DetectionNoise& noise) {
  constexpr double kNearest = 3.0, kFarthest = 8.0;  // m, where a detector sees rings
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double z = kNearest + (kFarthest - kNearest) * unit(rng);
  const double u = camera.width * unit(rng), v = camera.height * unit(rng);
  const Eigen::Vector3d p_camera((u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z,
                                 z);
  estimation::GateMeasurement m;
  m.position = runtime::worldMeasurement(p_camera, t, world_T_body, camera, noise);
  m.shape = core::GateShape::kRing;
  return m;
}

}  // namespace racer::harness
