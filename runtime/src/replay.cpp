#include "racer/runtime/replay.h"

#include <cmath>
#include <stdexcept>

namespace racer::runtime {

bool ReplayOptions::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  std::string inner;
  if (!pipeline.isValid(&inner)) return core::fail(why, "pipeline." + inner);
  if (!positive(max_velocity_dt)) return core::fail(why, "max_velocity_dt: must be > 0");
  if (!positive(match_distance)) return core::fail(why, "match_distance: must be > 0");
  if (!(max_view_angle_deg > 0.0 && max_view_angle_deg <= 90.0))
    return core::fail(why, "max_view_angle_deg: must be in (0, 90]");
  if (!positive(prediction_horizon)) return core::fail(why, "prediction_horizon: must be > 0");
  return true;
}

ReplaySession::ReplaySession(core::PinholeCamera camera, std::optional<core::Track> truth,
                             std::optional<core::Track> prior,
                             std::optional<core::QuadrotorParams> quadrotor, ReplayOptions options,
                             const ExecutorFactory& make_executor)
    : camera_(std::move(camera)), truth_(std::move(truth)), options_(std::move(options)) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("replay options: " + why);
  if (!camera_.isValid(&why)) throw std::invalid_argument("camera: " + why);
  if (!prior && truth_) prior = truth_;
  if (prior && truth_ && prior->gates.size() != truth_->gates.size())
    throw std::invalid_argument("prior map and ground truth must list the same gates");
  const bool have_map = prior && !prior->gates.empty() && !prior->sequence.empty();
  if (have_map) {
    replan_ = options_.replan && quadrotor.has_value();
    PipelineOptions pipeline = options_.pipeline;
    pipeline.global_reference &= replan_;
    pipeline_ = std::make_unique<Pipeline>(*prior, quadrotor.value_or(core::QuadrotorParams{}),
                                           camera_, pipeline, make_executor);
  } else {
    perception_ =
        std::make_unique<PerceptionStage>(camera_, core::Track{}, options_.pipeline.perception);
  }
  spare_ = std::make_unique<PerceptionStage>(camera_, prior.value_or(core::Track{}),
                                             options_.pipeline.perception);
  summary_.has_ground_truth = truth_.has_value();
  summary_.metrics = DetectionMetrics(truth_ ? static_cast<int>(truth_->gates.size()) : 0);
}

ReplaySession::~ReplaySession() = default;

void ReplaySession::detectOnly(const core::DepthImageView& frame,
                               const Eigen::Isometry3d& world_T_body) {
  spare_->process(frame, world_T_body);
}

void ReplaySession::start(const Eigen::Isometry3d& world_T_body, double t) {
  if (started_) return;
  started_ = true;
  if (!pipeline_ || !replan_) return;
  planning::BoundaryState start = planning::BoundaryState::Zero();  // at rest
  start.col(0) = world_T_body.translation();
  pipeline_->planGlobal(start, t);
}

ReplayFrame ReplaySession::process(const core::DepthImageView& frame,
                                   const Eigen::Isometry3d& world_T_body) {
  ReplayFrame r;
  const double t = frame.t;
  ++summary_.frames;
  core::QuadrotorState estimate;
  estimate.p_world = world_T_body.translation();
  estimate.world_q_body = Eigen::Quaterniond(world_T_body.linear());
  if (previous_position_ && t > previous_position_->first &&
      t - previous_position_->first <= options_.max_velocity_dt)
    estimate.v_world =
        (estimate.p_world - previous_position_->second) / (t - previous_position_->first);
  previous_position_ = std::make_pair(t, estimate.p_world);

  start(world_T_body, t);
  r.batch = pipeline_ ? pipeline_->perceive(frame, world_T_body)
                      : perception_->process(frame, world_T_body);
  detect_ms_.push_back(r.batch.detect_ms);
  if (!r.batch.ok) ++summary_.frames_failed;
  const Eigen::Isometry3d world_T_camera = world_T_body * camera_.body_T_camera;
  if (truth_) {
    r.match = matchDetections(r.batch.gates_world, *truth_, t, world_T_camera, camera_,
                              options_.match_distance, options_.max_view_angle_deg);
    summary_.metrics.add(r.match);
  }
  if (pipeline_) {
    const std::vector<int> assignment = pipeline_->integrate(r.batch);
    if (truth_) {
      const double ta = t + options_.prediction_horizon;
      for (int g : assignment)
        if (g >= 0)
          summary_.prediction_errors.push_back(
              (pipeline_->gatePrediction(g)->position(ta) - truth_->gates[g].motion->position(ta))
                  .norm());
    }
    if (replan_) r.plan_changed = pipeline_->update(t, estimate);
    r.next_gate = pipeline_->nextGate();
    summary_.final_estimate_time = t;
  }
  return r;
}

ReplaySummary ReplaySession::summary() const {
  ReplaySummary s = summary_;
  s.detect_ms = core::TimingStats::of(detect_ms_);
  if (!pipeline_) return s;
  const PipelineStats& ps = pipeline_->stats();
  s.replan_ms = core::TimingStats::of(ps.replan_ms);
  s.replans = ps.replans;
  s.replans_accepted = ps.replans - ps.replans_rejected;
  s.replans_kept_previous = ps.replans_kept_previous;
  s.gates_crossed = static_cast<int>(ps.crossings.size());
  s.track_resets = pipeline_->tracks() ? pipeline_->tracks()->resets() : 0;
  s.global_usable = ps.global_usable;
  s.global_lap = ps.global_lap;
  const int num_gates = static_cast<int>(pipeline_->estimatedTrack(0.0).gates.size());
  for (int g = 0; g < num_gates; ++g)
    s.final_gate_estimates.push_back(pipeline_->gatePrediction(g)->position(s.final_estimate_time));
  return s;
}

}  // namespace racer::runtime
