#include "racer/apps/replay_pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "racer/planning/track_problem.h"

namespace racer::apps {
namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

bool fail(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return false;
}


}  // namespace

// ---------------------------------------------------------------------------------------------
// Shared with the closed loop

bool DetectionFilterOptions::isValid(std::string* why) const {
  if (!(gate_radius_tolerance > 0.0)) return fail(why, "gate_radius_tolerance: must be > 0");
  if (!(duplicate_distance > 0.0)) return fail(why, "duplicate_distance: must be > 0");
  return true;
}

FilteredGates filterGateDetections(const std::vector<perception::GateDetection>& gates_world,
                                   const core::Track& map, const Eigen::Isometry3d& world_T_body,
                                   const core::PinholeCamera& camera, double t,
                                   const DetectionFilterOptions& options,
                                   const estimation::DetectionNoise& noise) {
  FilteredGates out;
  const Eigen::Isometry3d camera_T_world = (world_T_body * camera.body_T_camera).inverse();
  for (std::size_t i = 0; i < gates_world.size(); ++i) {
    const perception::GateDetection& g = gates_world[i];
    bool plausible = false;  // a gate of the map with this shape and size
    for (const core::Gate& m : map.gates) {
      if (m.shape != g.shape) continue;
      if (m.shape == core::GateShape::kRing)
        plausible |= std::abs(m.radius - g.radius) < options.gate_radius_tolerance;
      else
        plausible |= (m.size - g.size).cwiseAbs().maxCoeff() < options.gate_radius_tolerance;
    }
    if (!plausible) continue;
    bool duplicate = false;  // two fits of one gate in the same frame
    for (const estimation::PositionMeasurement& m : out.measurements)
      duplicate |= (m.position_world - g.center).norm() < options.duplicate_distance;
    if (duplicate) continue;
    out.shapes.push_back(g.shape);
    out.measurements.push_back(estimation::cameraToWorldMeasurement(
        camera_T_world * g.center, t, world_T_body, camera.body_T_camera, noise));
    out.detection_index.push_back(static_cast<int>(i));
  }
  return out;
}

std::vector<int> associateNearestGate(const std::vector<estimation::PositionMeasurement>& gates,
                                      const std::vector<core::GateShape>& shapes,
                                      const std::vector<core::TimeFunctionPtr>& predictions,
                                      const std::vector<core::GateShape>& gate_shapes, double t) {
  std::vector<int> best(predictions.size(), -1);
  std::vector<double> best_distance(predictions.size(), 0.0);
  for (std::size_t d = 0; d < gates.size(); ++d) {
    int nearest = -1;
    double nearest_distance = std::numeric_limits<double>::infinity();
    for (std::size_t g = 0; g < predictions.size(); ++g) {
      if (gate_shapes[g] != shapes[d]) continue;
      const double dist = (predictions[g]->position(t) - gates[d].position_world).norm();
      if (dist < nearest_distance) nearest = static_cast<int>(g), nearest_distance = dist;
    }
    if (nearest < 0) continue;
    if (best[nearest] < 0 || nearest_distance < best_distance[nearest])
      best[nearest] = static_cast<int>(d), best_distance[nearest] = nearest_distance;
  }
  return best;
}

// ---------------------------------------------------------------------------------------------
// Ground truth

std::vector<int> visibleGates(const core::Track& track, double t,
                              const Eigen::Isometry3d& world_T_camera,
                              const core::PinholeCamera& camera, double max_view_angle_deg) {
  const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
  const double cos_max = std::cos(max_view_angle_deg * M_PI / 180.0);
  std::vector<int> visible;
  for (std::size_t i = 0; i < track.gates.size(); ++i) {
    const core::Gate& gate = track.gates[i];
    const Eigen::Vector3d c_world = gate.motion->position(t);
    const Eigen::Vector3d sight = c_world - world_T_camera.translation();
    if (!(std::abs(sight.normalized().dot(gate.normal())) > cos_max)) continue;
    const Eigen::Vector3d c_camera = camera_T_world * c_world;
    const double z = c_camera.z();
    if (!(z >= camera.min_range && z <= camera.max_range)) continue;
    const double u = camera.fx * c_camera.x() / z + camera.cx;
    const double v = camera.fy * c_camera.y() / z + camera.cy;
    if (u >= 0.0 && u <= camera.width - 1.0 && v >= 0.0 && v <= camera.height - 1.0)
      visible.push_back(static_cast<int>(i));
  }
  return visible;
}

FrameMatch matchDetections(const std::vector<perception::GateDetection>& gates_world,
                           const core::Track& truth, double t,
                           const Eigen::Isometry3d& world_T_camera,
                           const core::PinholeCamera& camera, double match_distance,
                           double max_view_angle_deg) {
  FrameMatch m;
  m.visible = visibleGates(truth, t, world_T_camera, camera, max_view_angle_deg);
  m.detection_gate.assign(gates_world.size(), -1);
  m.detection_error.assign(gates_world.size(), 0.0);
  struct Pair {
    double distance;
    int detection, gate;
  };
  std::vector<Pair> pairs;
  for (std::size_t d = 0; d < gates_world.size(); ++d)
    for (std::size_t g = 0; g < truth.gates.size(); ++g) {
      if (truth.gates[g].shape != gates_world[d].shape) continue;
      const double dist = (truth.gates[g].motion->position(t) - gates_world[d].center).norm();
      if (dist < match_distance) pairs.push_back({dist, int(d), int(g)});
    }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
    return a.distance < b.distance || (a.distance == b.distance && a.detection < b.detection);
  });
  std::vector<bool> gate_taken(truth.gates.size(), false);
  for (const Pair& p : pairs) {
    if (m.detection_gate[p.detection] >= 0 || gate_taken[p.gate]) continue;
    m.detection_gate[p.detection] = p.gate;
    m.detection_error[p.detection] = p.distance;
    gate_taken[p.gate] = true;
  }
  return m;
}

DetectionMetrics::DetectionMetrics(int num_gates) : gates_(num_gates) {}

void DetectionMetrics::add(const FrameMatch& match) {
  std::vector<bool> matched(gates_.size(), false);
  for (std::size_t d = 0; d < match.detection_gate.size(); ++d) {
    ++detections_;
    const int g = match.detection_gate[d];
    if (g < 0 || g >= static_cast<int>(gates_.size())) continue;
    ++true_positives_;
    ++gates_[g].true_positives;
    gates_[g].center_errors.push_back(match.detection_error[d]);
    matched[g] = true;
  }
  for (int g : match.visible) {
    if (g < 0 || g >= static_cast<int>(gates_.size())) continue;
    ++gates_[g].visible;
    if (matched[g]) ++gates_[g].visible_detected;
  }
}

int DetectionMetrics::visible() const {
  int n = 0;
  for (const Gate& g : gates_) n += g.visible;
  return n;
}

int DetectionMetrics::visibleDetected() const {
  int n = 0;
  for (const Gate& g : gates_) n += g.visible_detected;
  return n;
}

double DetectionMetrics::recall() const {
  const int v = visible();
  return v ? double(visibleDetected()) / v : std::numeric_limits<double>::quiet_NaN();
}

double DetectionMetrics::precision() const {
  return detections_ ? double(true_positives_) / detections_
                     : std::numeric_limits<double>::quiet_NaN();
}

std::vector<double> DetectionMetrics::centerErrors() const {
  std::vector<double> all;
  for (const Gate& g : gates_)
    all.insert(all.end(), g.center_errors.begin(), g.center_errors.end());
  return all;
}

// ---------------------------------------------------------------------------------------------
// The stage

ReplayOptions::ReplayOptions() {
  replanner.horizon = 2;  // the paper's N = 2, as the closed loop
}

bool ReplayOptions::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  std::string inner;
  if (!detector.isValid(&inner)) return fail(why, "detector." + inner);
  if (!filter.isValid(&inner)) return fail(why, "filter." + inner);
  if (!detection_noise.isValid(&inner)) return fail(why, "detection_noise." + inner);
  if (!tracker.isValid(&inner)) return fail(why, "tracker." + inner);
  if (!replanner.isValid(&inner)) return fail(why, "replanner." + inner);
  if (!(std::isfinite(replan_rate) && replan_rate >= 0.0))
    return fail(why, "replan_rate: must be >= 0");
  if (!positive(max_velocity_dt)) return fail(why, "max_velocity_dt: must be > 0");
  if (!positive(crossing_zone)) return fail(why, "crossing_zone: must be > 0");
  if (!positive(match_distance)) return fail(why, "match_distance: must be > 0");
  if (!(max_view_angle_deg > 0.0 && max_view_angle_deg <= 90.0))
    return fail(why, "max_view_angle_deg: must be in (0, 90]");
  if (!positive(prediction_horizon)) return fail(why, "prediction_horizon: must be > 0");
  return true;
}

// One WorldTracker per gate of the prior map (association by associateNearestGate) and one for
// the obstacles, as the closed loop's GateTrackers without its track resets and prior-motion
// offsets.
struct ReplayPipeline::Tracking {
  core::Track prior;
  std::vector<std::unique_ptr<estimation::WorldTracker>> gates;
  std::vector<core::GateShape> shapes;
  std::unique_ptr<estimation::WorldTracker> obstacles;

  Tracking(const core::Track& prior_map, const estimation::WorldTrackerOptions& options)
      : prior(prior_map) {
    for (const core::Gate& gate : prior.gates) {
      core::Track one = prior;
      one.gates = {gate};
      one.sequence = {0};
      one.obstacles.clear();
      gates.push_back(std::make_unique<estimation::WorldTracker>(one, options, 0.0));
      shapes.push_back(gate.shape);
    }
    if (!prior.obstacles.empty()) {
      core::Track only = prior;
      only.gates = {prior.gates.front()};  // unused
      only.sequence = {0};
      obstacles = std::make_unique<estimation::WorldTracker>(only, options, 0.0);
    }
  }
  std::vector<core::TimeFunctionPtr> predictions() const {
    std::vector<core::TimeFunctionPtr> out;
    for (const auto& g : gates) out.push_back(g->gatePrediction(0));
    return out;
  }
  core::Track predictedTrack() const {
    core::Track track = prior;
    for (std::size_t i = 0; i < track.gates.size(); ++i)
      track.gates[i].motion = gates[i]->gatePrediction(0);
    if (obstacles) track.obstacles = obstacles->predictedTrack().obstacles;
    return track;
  }
};

ReplayPipeline::ReplayPipeline(core::PinholeCamera camera, std::optional<core::Track> truth,
                               std::optional<core::Track> prior,
                               std::optional<core::QuadrotorParams> quadrotor,
                               ReplayOptions options)
    : camera_(std::move(camera)),
      truth_(std::move(truth)),
      quadrotor_(std::move(quadrotor)),
      options_(std::move(options)),
      detector_(options_.detector) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("replay options: " + why);
  if (!camera_.isValid(&why)) throw std::invalid_argument("camera: " + why);
  if (!prior && truth_) prior = truth_;
  if (prior && truth_ && prior->gates.size() != truth_->gates.size())
    throw std::invalid_argument("prior map and ground truth must list the same gates");
  if (prior && !prior->gates.empty()) {
    tracking_ = std::make_unique<Tracking>(*prior, options_.tracker);
    if (quadrotor_ && options_.replan_rate > 0.0 && !prior->sequence.empty()) {
      if (!quadrotor_->isValid(&why)) throw std::invalid_argument("quadrotor: " + why);
      planning::ReplannerOptions replanner = options_.replanner;
      if (prior->obstacles.empty()) replanner.topologies = false;
      replanner_ = std::make_unique<planning::Replanner>(*quadrotor_, replanner);
    }
  }
  summary_.has_ground_truth = truth_.has_value();
  summary_.metrics = DetectionMetrics(truth_ ? static_cast<int>(truth_->gates.size()) : 0);
}

ReplayPipeline::~ReplayPipeline() = default;

core::TimeFunctionPtr ReplayPipeline::gatePrediction(int i) const {
  if (!tracking_ || i < 0 || i >= static_cast<int>(tracking_->gates.size())) return nullptr;
  return tracking_->gates[i]->gatePrediction(0);
}

FrameResult ReplayPipeline::process(const datasets::DepthImage& image,
                                    const Eigen::Isometry3d& world_T_body) {
  if (image.depth_m.type() != CV_32FC1 || !image.depth_m.isContinuous()) {
    FrameResult r;
    r.t = image.t;
    r.ok = false;
    r.message = "depth image is not a continuous CV_32FC1 matrix";
    ++summary_.frames;
    ++summary_.frames_failed;
    return r;
  }
  return process(image.t, image.depth_m.cols, image.depth_m.rows, image.depth_m.ptr<float>(0),
                 world_T_body);
}

FrameResult ReplayPipeline::process(double t, int width, int height, const float* depth_m,
                                    const Eigen::Isometry3d& world_T_body) {
  FrameResult r;
  r.t = t;
  ++summary_.frames;
  const Eigen::Isometry3d world_T_camera = world_T_body * camera_.body_T_camera;
  const perception::DepthFrame frame{width, height, depth_m};
  const auto d0 = Clock::now();
  const perception::FrameDetections det = detector_.detect(frame, camera_, &world_T_camera);
  r.detect_ms = msSince(d0);
  detect_ms_.push_back(r.detect_ms);
  r.ok = det.summary.ok();
  r.message = det.summary.message;
  if (!r.ok) ++summary_.frames_failed;
  r.gates = det.gates;
  r.obstacles = det.obstacles;
  r.gate_used.assign(r.gates.size(), false);

  if (truth_) {
    r.match = matchDetections(r.gates, *truth_, t, world_T_camera, camera_, options_.match_distance,
                              options_.max_view_angle_deg);
    summary_.metrics.add(r.match);
  }

  if (tracking_) {
    const FilteredGates filtered =
        filterGateDetections(r.gates, tracking_->prior, world_T_body, camera_, t, options_.filter,
                             options_.detection_noise);
    for (int i : filtered.detection_index) r.gate_used[i] = true;
    const std::vector<int> per_gate = associateNearestGate(
        filtered.measurements, filtered.shapes, tracking_->predictions(), tracking_->shapes, t);
    for (std::size_t g = 0; g < per_gate.size(); ++g) {
      if (per_gate[g] < 0) continue;
      tracking_->gates[g]->updateGates({filtered.measurements[per_gate[g]]});
      if (truth_) {
        const double ta = t + options_.prediction_horizon;
        summary_.prediction_errors.push_back((tracking_->gates[g]->gatePrediction(0)->position(ta) -
                                              truth_->gates[g].motion->position(ta))
                                                 .norm());
      }
    }
    if (tracking_->obstacles && !r.obstacles.empty()) {
      const Eigen::Isometry3d camera_T_world = world_T_camera.inverse();
      std::vector<estimation::ObstacleMeasurement> obstacles;
      for (const perception::ObstacleDetection& ob : r.obstacles) {
        estimation::ObstacleMeasurement m;
        m.center =
            estimation::cameraToWorldMeasurement(camera_T_world * ob.center, t, world_T_body,
                                                 camera_.body_T_camera, options_.detection_noise);
        m.semi_axes = ob.extent.cwiseMax(0.05);
        obstacles.push_back(m);
      }
      tracking_->obstacles->updateObstacles(obstacles);
    }

    // Next gate: the recorded path crossing the plane of the next sequence gate (its tracked
    // prediction) near the gate.
    const core::Track& prior = tracking_->prior;
    const int num_sequence = static_cast<int>(prior.sequence.size());
    const Eigen::Vector3d p = world_T_body.translation();
    if (next_gate_ < num_sequence) {
      const int gi = prior.sequence[next_gate_];
      const core::Gate& gate = prior.gates[gi];
      const Eigen::Vector3d c = tracking_->gates[gi]->gatePrediction(0)->position(t);
      const double side = gate.normal().dot(p - c);
      if (have_side_ && previous_side_ < 0.0 && side >= 0.0 &&
          (p - c).norm() < options_.crossing_zone * gate.extent()) {
        ++next_gate_;
        ++summary_.gates_crossed;
        have_side_ = false;
      } else {
        previous_side_ = side;
        have_side_ = true;
      }
    }

    if (replanner_ && t >= next_replan_ && (next_gate_ < num_sequence || prior.finish_position)) {
      next_replan_ = t + 1.0 / options_.replan_rate;
      planning::BoundaryState x0 = planning::BoundaryState::Zero();
      x0.col(0) = p;
      if (previous_pose_ && t > previous_pose_->t &&
          t - previous_pose_->t <= options_.max_velocity_dt)
        x0.col(1) = (p - previous_pose_->world_T_body.translation()) / (t - previous_pose_->t);
      const planning::RacingProblem problem = planning::trackProblem(
          tracking_->predictedTrack(), x0, t, next_gate_, options_.replanner.horizon, true);
      if (!problem.gates.empty()) {
        planning::ReplanInput input;
        input.state = x0;
        input.time = t;
        input.gates = problem.gates;
        input.obstacles = problem.obstacles;
        input.next_sequence_index = next_gate_;
        const auto p0 = Clock::now();
        const planning::ReplanOutcome outcome = replanner_->replan(input);
        r.replan_ms = outcome.compute_ms > 0.0 ? outcome.compute_ms : msSince(p0);
        r.replanned = true;
        r.replan_accepted = outcome.accepted;
        replan_ms_.push_back(r.replan_ms);
        ++summary_.replans;
        if (outcome.accepted) ++summary_.replans_accepted;
      }
    }
  }
  r.next_gate = next_gate_;
  previous_pose_ = datasets::StampedPose{t, world_T_body};
  return r;
}

ReplaySummary ReplayPipeline::summary() const {
  ReplaySummary s = summary_;
  s.detect_ms = TimingStats::of(detect_ms_);
  s.replan_ms = TimingStats::of(replan_ms_);
  return s;
}

}  // namespace racer::apps
