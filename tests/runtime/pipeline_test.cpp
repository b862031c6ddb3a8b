// runtime::Pipeline: the safe stop's braking plan, the options, and the earliest crossings it
// gives the replanner for moving gates whose motion is not identified yet.
#include "racer/runtime/pipeline.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

namespace racer::runtime {
namespace {

constexpr double kTolerance = 1e-9;

TEST(BrakeToHover, DeceleratesAlongTheVelocityToRestThenHolds) {
  const Eigen::Vector3d p0(1, 2, 3), v0(6, -8, 0);  // 10 m/s
  constexpr double kT0 = 5.0, kDeceleration = 5.0;
  const auto plan = brakeToHover(p0, v0, kT0, kDeceleration);
  const double stop = kT0 + v0.norm() / kDeceleration;  // 2 s of braking
  EXPECT_LT((plan->position(kT0) - p0).norm(), kTolerance);
  EXPECT_LT((plan->velocity(kT0) - v0).norm(), kTolerance);
  EXPECT_LT((plan->acceleration(kT0 + 0.5) + kDeceleration * v0.normalized()).norm(), kTolerance);
  // At rest after v^2 / (2 a) = 10 m, and it stays there.
  const Eigen::Vector3d rest = p0 + 10.0 * v0.normalized();
  for (double t : {stop, stop + 1.0, stop + 100.0}) {
    EXPECT_LT((plan->position(t) - rest).norm(), 1e-6) << t;
    EXPECT_LT(plan->velocity(t).norm(), 1e-6) << t;
  }
  // At rest already: a hold only.
  const auto hold = brakeToHover(p0, Eigen::Vector3d::Zero(), kT0, kDeceleration);
  EXPECT_EQ(hold->numPieces(), 1);
  EXPECT_LT((hold->position(kT0 + 3.0) - p0).norm(), kTolerance);
}

// A two-piece curved plan (quintic pieces, continuous to acceleration at the joint).
core::PiecewisePolynomial curvedPlan() {
  core::PolynomialPiece first, second;
  first.duration = 1.0;
  first.coeffs = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, 6);
  first.coeffs.col(0) = Eigen::Vector3d(0, 0, 2);
  first.coeffs.col(1) = Eigen::Vector3d(8, 0, 0);
  first.coeffs.col(2) = Eigen::Vector3d(0, 2, 0);  // a = (0, 4, 0)
  first.coeffs.col(3) = Eigen::Vector3d(0.5, 0, 0.1);
  second.duration = 2.0;
  second.coeffs = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, 6);
  second.coeffs.col(0) = first.coeffs.rowwise().sum();
  second.coeffs.col(1) = Eigen::Vector3d(8 + 1.5, 4, 0.3);
  second.coeffs.col(2) = Eigen::Vector3d(1.5, 2, 0.3);
  return core::PiecewisePolynomial(10.0, {first, second});
}

TEST(BrakeAlongPlan, FollowsThePlannedPathOnASlowedClockToRest) {
  const core::PiecewisePolynomial plan = curvedPlan();
  const Eigen::Vector3d shift(0.4, -1.0, 0.2);
  constexpr double kT0 = 10.6, kBrake = 1.5;
  const auto stop = brakeAlongPlan(plan, shift, kT0, kBrake);
  // Where it starts: the plan's state, moved.
  EXPECT_LT((stop->position(kT0) - plan.position(kT0) - shift).norm(), kTolerance);
  EXPECT_LT((stop->velocity(kT0) - plan.velocity(kT0)).norm(), kTolerance);
  // Anywhere on the way: the plan at the warped time u(s) = t0 + s - s^2 / (2 T), its speed
  // scaled by du/ds = 1 - s / T (across the plan's piece joint at 11.0: u(0.5) = 11.02).
  for (double s : {0.1, 0.45, 0.5, 0.9, 1.2, 1.49}) {
    const double u = kT0 + s - s * s / (2.0 * kBrake);
    EXPECT_LT((stop->position(kT0 + s) - plan.position(u) - shift).norm(), 1e-9) << s;
    EXPECT_LT((stop->velocity(kT0 + s) - (1.0 - s / kBrake) * plan.velocity(u)).norm(), 1e-9) << s;
  }
  // At rest at plan(t0 + T / 2) + shift from t0 + T on.
  const Eigen::Vector3d rest = plan.position(kT0 + 0.5 * kBrake) + shift;
  for (double t : {kT0 + kBrake, kT0 + kBrake + 5.0}) {
    EXPECT_LT((stop->position(t) - rest).norm(), 1e-9) << t;
    EXPECT_LT(stop->velocity(t).norm(), 1e-9) << t;
  }
}

// Default options with one field changed by `set` are invalid, and the reason names `field`.
template <class Set>
void expectInvalid(Set set, const std::string& field) {
  PipelineOptions o;
  set(o);
  std::string why;
  EXPECT_FALSE(o.isValid(&why)) << field;
  EXPECT_NE(why.find(field), std::string::npos) << why;
}

TEST(PipelineOptions, JumpBoundAndStopDecelerationAreChecked) {
  expectInvalid([](PipelineOptions& o) { o.odometry_jump_bound = -1.0; }, "odometry_jump_bound");
  expectInvalid([](PipelineOptions& o) { o.safe_stop_deceleration = 0.0; },
                "safe_stop_deceleration");
}

// Keeps the candidates the pipeline submits and never returns a plan.
class CapturingExecutor final : public PlanExecutor {
 public:
  explicit CapturingExecutor(std::vector<PlanCandidate>* submitted) : submitted_(submitted) {}
  void setReference(const core::PiecewisePolynomial&, const std::vector<double>&) override {}
  bool idle() const override { return true; }
  void submit(PlanCandidate candidate, double) override {
    submitted_->push_back(std::move(candidate));
  }
  std::optional<SolvedCandidate> poll(double) override { return std::nullopt; }

 private:
  std::vector<PlanCandidate>* submitted_;
};

// A static ring A 10 m ahead, then a ring B 10 m further that the map says moves at up to
// `max_speed` within 1.5 m of its centre (only the bounds are published).
core::Track staticThenMoving(double max_speed) {
  core::Track map;
  for (int i = 0; i < 2; ++i) {
    core::Gate g;
    g.id = i == 0 ? "A" : "B";
    g.center = Eigen::Vector3d(10.0 * (i + 1), 0, 2);
    g.motion = std::make_shared<core::StaticMotion>(g.center);
    g.prior_uncertainty = 1.0;
    map.gates.push_back(g);
    map.sequence.push_back(i);
  }
  map.gates[1].motion_bound = core::MotionBound{max_speed, 1.5};
  return map;
}

// A pipeline whose replans land in *submitted.
std::unique_ptr<Pipeline> capturingPipeline(const core::Track& map, const PipelineOptions& options,
                                            std::vector<PlanCandidate>* submitted) {
  const ExecutorFactory factory = [submitted](const core::QuadrotorParams&,
                                              const planning::ReplannerOptions&) {
    return std::unique_ptr<PlanExecutor>(new CapturingExecutor(submitted));
  };
  core::QuadrotorParams quadrotor;
  quadrotor.mass = 1.0;
  quadrotor.thrust_max = 29.0;
  return std::make_unique<Pipeline>(map, quadrotor, core::PinholeCamera{}, options, factory);
}

core::QuadrotorState hoverAtStart() {
  core::QuadrotorState estimate;
  estimate.p_world = Eigen::Vector3d(0, 0, 2);
  return estimate;
}

std::vector<PlanCandidate> firstReplan(const core::Track& map, const PipelineOptions& options,
                                       double t) {
  std::vector<PlanCandidate> submitted;
  capturingPipeline(map, options, &submitted)->update(t, hoverAtStart());
  return submitted;
}

TEST(PipelineEarliestCrossing, UnseenFastMovingGateWaitsItsTravelTimeAndTheReaction) {
  constexpr double kT = 0.4;  // s
  const PipelineOptions options;
  const std::vector<PlanCandidate> submitted = firstReplan(staticThenMoving(2.0), options, kT);
  ASSERT_EQ(submitted.size(), 1u);
  const std::vector<planning::GateTarget>& gates = submitted.front().input.gates;
  ASSERT_GE(gates.size(), 2u);
  EXPECT_EQ(gates[0].earliest_crossing, -std::numeric_limits<double>::infinity());  // static
  // Not detected yet: from now, 2 x 1.5 m / 2 m/s + the reaction.
  EXPECT_NEAR(gates[1].earliest_crossing, kT + 1.5 + options.identification_reaction, 1e-12);
}

// Gate B detected at 30 Hz from 0 to 0.5 s while it slides across at 2 m/s (no turning point
// seen), then out of view: in view, the wait counts from the first detection of the run; out of
// view for longer than observation_gap, from now, as if it had never been seen (its stale
// constant-velocity track runs on where the gate may have reversed).
TEST(PipelineEarliestCrossing, AGateOutOfViewWaitsFromNowAgain) {
  constexpr double kFrameDt = 1.0 / 30.0, kSeenUntil = 0.5, kOutOfView = 1.0;  // s
  const PipelineOptions options;
  const core::Track map = staticThenMoving(2.0);
  std::vector<PlanCandidate> submitted;
  const std::unique_ptr<Pipeline> pipeline = capturingPipeline(map, options, &submitted);
  for (int k = 0; k * kFrameDt <= kSeenUntil + 1e-9; ++k) {
    MeasurementBatch batch;
    batch.t = k * kFrameDt;
    estimation::GateMeasurement m;
    m.position.t = batch.t;
    m.position.position_world = map.gates[1].center + Eigen::Vector3d(0, 2.0 * batch.t, 0);
    m.position.covariance_world = Eigen::Matrix3d::Identity() * 0.05 * 0.05;
    batch.gates = {m};
    ASSERT_EQ(pipeline->integrate(batch), std::vector<int>{1});
  }
  const double wait = 1.5 + options.identification_reaction;  // 2 x 1.5 m / 2 m/s + reaction
  ASSERT_FALSE(pipeline->tracks()->gateMotionStatus(1).identified);
  pipeline->update(kSeenUntil, hoverAtStart());
  ASSERT_EQ(submitted.size(), 1u);
  EXPECT_NEAR(submitted.back().input.gates.at(1).earliest_crossing, 0.0 + wait, 1e-12);
  ASSERT_GT(kOutOfView - kSeenUntil, pipeline->tracks()->options().observation_gap);
  pipeline->update(kOutOfView, hoverAtStart());
  ASSERT_EQ(submitted.size(), 2u);
  EXPECT_NEAR(submitted.back().input.gates.at(1).earliest_crossing, kOutOfView + wait, 1e-12);
}

TEST(PipelineEarliestCrossing, SlowGatesAndTheSwitchedOffRuleDoNotWait) {
  PipelineOptions options;
  ASSERT_LT(1.0, options.identification_min_speed);
  for (const auto& [max_speed, wait] : {std::pair{1.0, true}, std::pair{2.0, false}}) {
    options.wait_for_identification = wait;
    const std::vector<PlanCandidate> submitted =
        firstReplan(staticThenMoving(max_speed), options, 0.4);
    ASSERT_EQ(submitted.size(), 1u);
    for (const planning::GateTarget& g : submitted.front().input.gates)
      EXPECT_EQ(g.earliest_crossing, -std::numeric_limits<double>::infinity()) << max_speed;
  }
}

// The wait rule alone: a 2 m/s gate moving within +-1.5 m (travel 1.5 s), first seen at 1.0 s.
estimation::GateMotionStatus unidentifiedFastGate() {
  estimation::GateMotionStatus status;
  status.moving = true;
  status.first_detection = status.observed_since = 1.0;
  status.last_detection = 1.4;
  status.travel_time = 1.5;
  status.max_speed = 2.0;
  return status;
}

TEST(IdentificationBound, InViewOutOfViewSkippedAndIdentified) {
  constexpr double kGap = 0.3, kNoPlan = std::numeric_limits<double>::quiet_NaN();
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  PipelineOptions options;
  const double wait = 1.5 + options.identification_reaction;
  estimation::GateMotionStatus status = unidentifiedFastGate();
  // In view (last detection 0.1 s ago): from the run's start.
  EXPECT_DOUBLE_EQ(identificationBound(status, 1.5, kGap, kNoPlan, options), 1.0 + wait);
  // The plan in flight crosses at 2.0 s: by default the wait holds however hard it brakes.
  EXPECT_DOUBLE_EQ(identificationBound(status, 1.5, kGap, 2.0, options), 1.0 + wait);
  // With max_wait_ratio 0.5, a delay of 1.0 s > 0.5 x 0.5 s is skipped.
  options.max_wait_ratio = 0.5;
  EXPECT_EQ(identificationBound(status, 1.5, kGap, 2.0, options), kNone);
  // Lost from view (0.4 s without a detection): from now, and not skipped.
  EXPECT_DOUBLE_EQ(identificationBound(status, 1.8, kGap, kNoPlan, options), 1.8 + wait);
  EXPECT_DOUBLE_EQ(identificationBound(status, 1.8, kGap, 2.0, options), 1.8 + wait);
  // Never detected: from now, skipped like a gate in view.
  estimation::GateMotionStatus unseen = status;
  unseen.first_detection = unseen.observed_since = unseen.last_detection =
      std::numeric_limits<double>::quiet_NaN();
  EXPECT_DOUBLE_EQ(identificationBound(unseen, 1.8, kGap, kNoPlan, options), 1.8 + wait);
  EXPECT_EQ(identificationBound(unseen, 1.8, kGap, 2.0, options), kNone);
  // Identified, static, or too slow to wait for: none.
  status.identified = true;
  EXPECT_EQ(identificationBound(status, 1.8, kGap, kNoPlan, options), kNone);
  status = unidentifiedFastGate();
  status.max_speed = 0.5 * options.identification_min_speed;
  EXPECT_EQ(identificationBound(status, 1.8, kGap, kNoPlan, options), kNone);
  status = unidentifiedFastGate();
  status.moving = false;
  EXPECT_EQ(identificationBound(status, 1.8, kGap, kNoPlan, options), kNone);
}

TEST(PipelineOptions, IdentificationWaitOptionsAreChecked) {
  expectInvalid([](PipelineOptions& o) { o.identification_reaction = -0.1; },
                "identification_reaction");
  expectInvalid(
      [](PipelineOptions& o) {
        o.identification_min_speed = std::numeric_limits<double>::quiet_NaN();
      },
      "identification_min_speed");
  expectInvalid([](PipelineOptions& o) { o.max_wait_ratio = 0.0; }, "max_wait_ratio");
  expectInvalid(
      [](PipelineOptions& o) { o.max_wait_ratio = std::numeric_limits<double>::quiet_NaN(); },
      "max_wait_ratio");
}

// Opening mode: an undetected gate keeps opening_sigmas x its prior_uncertainty (1 m) from the
// frame on top of gate_margin; a gate seen 15 times with 5 cm noise keeps only a few cm more.
// Centre mode leaves the openings alone.
TEST(PipelineOpeningMargin, ExtraMarginIsSigmasTimesTheGatesPositionStd) {
  constexpr double kFrameDt = 1.0 / 30.0, kNoise = 0.05;  // s, m
  const core::Track map = staticThenMoving(2.0);
  PipelineOptions options;
  options.replanner.racing.gate_constraint = planning::GateConstraintMode::kOpening;
  options.opening_sigmas = 3.0;
  std::vector<PlanCandidate> submitted;
  const std::unique_ptr<Pipeline> pipeline = capturingPipeline(map, options, &submitted);
  constexpr int kDetections = 15;
  for (int k = 0; k < kDetections; ++k) {
    MeasurementBatch batch;
    batch.t = k * kFrameDt;
    estimation::GateMeasurement m;
    m.position.t = batch.t;
    m.position.position_world = map.gates[0].center;
    m.position.covariance_world = Eigen::Matrix3d::Identity() * kNoise * kNoise;
    batch.gates = {m};
    pipeline->integrate(batch);
  }
  pipeline->update(kDetections * kFrameDt, hoverAtStart());
  ASSERT_EQ(submitted.size(), 1u);
  const std::vector<planning::GateTarget>& gates = submitted.front().input.gates;
  ASSERT_GE(gates.size(), 2u);
  EXPECT_GT(gates[0].opening.extra_margin, 0.0);
  EXPECT_LT(gates[0].opening.extra_margin, options.opening_sigmas * kNoise);
  EXPECT_NEAR(gates[1].opening.extra_margin,
              options.opening_sigmas * map.gates[1].prior_uncertainty, 1e-12);
  options.replanner.racing.gate_constraint = planning::GateConstraintMode::kHard;
  const std::vector<PlanCandidate> centres = firstReplan(map, options, 0.4);
  ASSERT_EQ(centres.size(), 1u);
  for (const planning::GateTarget& g : centres.front().input.gates)
    EXPECT_EQ(g.opening.extra_margin, 0.0);
}

// A gate of the prior map lower than plans may fly (here 0.12 m) is aimed at floor_lowest, a
// higher one at its own estimate; with floor_lowest off nothing is lifted.
TEST(PipelineLowTargets, GatesBelowFloorLowestAreAimedAtIt) {
  constexpr double kT = 0.4;  // s
  core::Track map = staticThenMoving(2.0);
  map.gates[0].center.z() = 0.12;
  map.gates[0].motion = std::make_shared<core::StaticMotion>(map.gates[0].center);
  PipelineOptions options;
  options.replanner.racing.floor_lowest = 0.35;
  const std::vector<PlanCandidate> lifted = firstReplan(map, options, kT);
  ASSERT_EQ(lifted.size(), 1u);
  const std::vector<planning::GateTarget>& gates = lifted.front().input.gates;
  ASSERT_GE(gates.size(), 2u);
  const Eigen::Vector3d low = gates[0].center->position(kT);
  EXPECT_DOUBLE_EQ(low.z(), 0.35);
  EXPECT_DOUBLE_EQ(low.x(), map.gates[0].center.x());
  EXPECT_EQ(gates[0].center->velocity(kT).z(), 0.0);
  EXPECT_DOUBLE_EQ(gates[1].center->position(kT).z(), map.gates[1].center.z());
  options.replanner.racing.floor_lowest = -std::numeric_limits<double>::infinity();
  const std::vector<PlanCandidate> as_published = firstReplan(map, options, kT);
  ASSERT_EQ(as_published.size(), 1u);
  EXPECT_DOUBLE_EQ(as_published.front().input.gates[0].center->position(kT).z(), 0.12);
}

TEST(PipelineOptions, OpeningSigmasAreChecked) {
  expectInvalid([](PipelineOptions& o) { o.opening_sigmas = -1.0; }, "opening_sigmas");
  expectInvalid(
      [](PipelineOptions& o) { o.opening_sigmas = std::numeric_limits<double>::infinity(); },
      "opening_sigmas");
}

}  // namespace
}  // namespace racer::runtime
