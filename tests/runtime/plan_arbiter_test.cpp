// PlanArbiter: each rule on its own, with straight-line plans whose timing is known exactly.
#include "racer/runtime/plan_arbiter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace racer::runtime {
namespace {

constexpr double kTimeTolerance = 1e-12;  // s, exact arithmetic on straight lines

// p(t) = p0 + v (t - t0) for t in [t0, t0 + duration].
// p(tau) = p0 + v tau for tau in [0, duration].
core::PolynomialPiece linearPiece(const Eigen::Vector3d& p0, const Eigen::Vector3d& v,
                                  double duration) {
  core::PolynomialPiece piece;
  piece.duration = duration;
  piece.coeffs = Eigen::Matrix<double, 3, 2>();
  piece.coeffs.col(0) = p0;
  piece.coeffs.col(1) = v;
  return piece;
}

std::shared_ptr<core::PiecewisePolynomial> line(double t0, const Eigen::Vector3d& p0,
                                                const Eigen::Vector3d& v, double duration) {
  return std::make_shared<core::PiecewisePolynomial>(
      t0, std::vector<core::PolynomialPiece>{linearPiece(p0, v, duration)});
}

// A map of two static gates at x = 10 and x = 20, and optionally an obstacle.
core::Track twoGates() {
  core::Track track;
  for (int i = 0; i < 2; ++i) {
    core::Gate g;
    g.id = "G" + std::to_string(i);
    g.center = Eigen::Vector3d(10.0 * (i + 1), 0, 2);
    g.motion = std::make_shared<core::StaticMotion>(g.center);
    track.gates.push_back(g);
    track.sequence.push_back(i);
  }
  return track;
}

// A candidate from t = 0 at (0, 0, 2) flying along x at `speed`, arriving at the gates at
// 10 / speed and 20 / speed.
PlanCandidate candidate(double speed, bool triggered, const core::Track& map) {
  PlanCandidate c;
  c.triggered = triggered;
  c.estimate = map;
  c.input.time = 0.0;
  c.input.state.col(0) = Eigen::Vector3d(0, 0, 2);
  c.input.state.col(1) = Eigen::Vector3d(speed, 0, 0);
  for (const core::Gate& g : map.gates)
    c.input.gates.push_back({g.motion, Eigen::Vector3d::UnitX(), {}, {}});
  c.input.next_sequence_index = 0;
  c.outcome.accepted = true;
  c.outcome.best.summary.gate_times = {10.0 / speed, 20.0 / speed};
  c.trajectory = line(0.0, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(speed, 0, 0), 20.0 / speed);
  return c;
}

// A triggered candidate at 5 m/s that claims to reach the gates at 6.5 s and 9 s: a detour
// (straight-line time to the first gate 2 s).
PlanCandidate detourCandidate(const core::Track& map) {
  PlanCandidate c = candidate(5.0, true, map);
  c.outcome.best.summary.gate_times = {6.5, 9.0};
  return c;
}

TEST(PlanArbiter, FirstUsablePlanFliesAndIsRecorded) {
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const core::Track map = twoGates();
  EXPECT_EQ(arbiter.decide(candidate(5.0, false, map), nullptr).verdict, Verdict::kFly);
  EXPECT_NEAR(arbiter.plannedTime(0), 2.0, kTimeTolerance);
  EXPECT_NEAR(arbiter.plannedTime(1), 4.0, kTimeTolerance);
  ASSERT_EQ(arbiter.plannedGates().size(), 2u);
  EXPECT_TRUE(arbiter.plannedGates()[1].position.isApprox(Eigen::Vector3d(20, 0, 2)));
}

TEST(PlanArbiter, RejectedReplanKeepsThePlanAndSaysWhy) {
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  PlanCandidate c = candidate(5.0, false, twoGates());
  c.outcome.accepted = false;
  c.outcome.reason = "body rate 14 > 10 rad/s";
  const Decision d = arbiter.decide(c, nullptr);
  EXPECT_EQ(d.verdict, Verdict::kRejected);
  EXPECT_EQ(d.reason, "body rate 14 > 10 rad/s");
  EXPECT_TRUE(std::isnan(arbiter.plannedTime(0)));
}

TEST(PlanArbiter, SlowerPeriodicReplanIsNotFlownButTriggeredOneIs) {
  const core::Track map = twoGates();
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const PlanCandidate fast = candidate(5.0, false, map);
  ASSERT_EQ(arbiter.decide(fast, nullptr).verdict, Verdict::kFly);
  // 4.0 s -> 4.44 s at the farthest shared gate: more than keep_better_plan later.
  EXPECT_EQ(arbiter.decide(candidate(4.5, false, map), fast.trajectory.get()).verdict,
            Verdict::kKeptSlower);
  EXPECT_NEAR(arbiter.plannedTime(1), 4.0, kTimeTolerance);  // record unchanged
  EXPECT_EQ(arbiter.decide(candidate(4.5, true, map), fast.trajectory.get()).verdict,
            Verdict::kFly);
  EXPECT_NEAR(arbiter.plannedTime(1), 20.0 / 4.5, kTimeTolerance);
}

TEST(PlanArbiter, SlowerPlanFliesWhenThePlanInFlightCrossesBeforeTheEarliestCrossing) {
  // The plan in flight reaches the second gate at 4.0 s. A periodic candidate at 4.5 m/s
  // (4.44 s) is kept out while nothing bounds the crossing; once the second gate may not be
  // crossed before 4.3 s (more than keep_early_crossing after 4.0 s), the plan in flight is
  // no longer good and the slower candidate flies. Within the tolerance (4.05 s) it still is.
  const core::Track map = twoGates();
  const PlanArbiterOptions options;
  for (const double earliest : {4.05, 4.3}) {
    PlanArbiter arbiter(2, options);
    const PlanCandidate fast = candidate(5.0, false, map);
    ASSERT_EQ(arbiter.decide(fast, nullptr).verdict, Verdict::kFly);
    PlanCandidate slower = candidate(4.5, false, map);
    slower.input.gates[1].earliest_crossing = earliest;
    const bool too_early = 4.0 < earliest - options.keep_early_crossing;
    EXPECT_EQ(arbiter.decide(slower, fast.trajectory.get()).verdict,
              too_early ? Verdict::kFly : Verdict::kKeptSlower)
        << earliest;
  }
}

TEST(PlanArbiter, SlowerPlanFliesWhenThePlanInFlightsCrossingIsPast) {
  // The plan in flight reaches the second gate at 4.0 s. At 4.5 s that gate is still ahead
  // (not crossed): a periodic candidate crossing it at 6.0 s is later, but flies.
  const core::Track map = twoGates();
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const PlanCandidate fast = candidate(5.0, false, map);
  ASSERT_EQ(arbiter.decide(fast, nullptr).verdict, Verdict::kFly);
  PlanCandidate late = candidate(2.0, false, map);
  late.input.time = 4.5;
  late.input.next_sequence_index = 1;
  late.input.state.col(0) = Eigen::Vector3d(17, 0, 2);
  late.input.gates = {late.input.gates[1]};
  late.outcome.best.summary.gate_times = {6.0};
  late.trajectory = line(4.5, Eigen::Vector3d(17, 0, 2), Eigen::Vector3d(2, 0, 0), 1.5);
  EXPECT_EQ(arbiter.decide(late, fast.trajectory.get()).verdict, Verdict::kFly);
  EXPECT_NEAR(arbiter.plannedTime(1), 6.0, kTimeTolerance);
}

TEST(PlanArbiter, SlowerPlanFliesWhenThePlanInFlightHitsAnObstacle) {
  core::Track map = twoGates();
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const PlanCandidate fast = candidate(5.0, false, map);
  ASSERT_EQ(arbiter.decide(fast, nullptr).verdict, Verdict::kFly);
  core::Obstacle ob;  // now predicted on the line of the plan in flight
  ob.center = Eigen::Vector3d(15, 0, 2);
  ob.motion = std::make_shared<core::StaticMotion>(ob.center);
  map.obstacles.push_back(ob);
  EXPECT_EQ(arbiter.decide(candidate(4.5, false, map), fast.trajectory.get()).verdict,
            Verdict::kFly);
}

// A candidate the replanner rejected, with a rescue at 4.5 m/s (gates at 10 / 4.5 and
// 20 / 4.5 s); the rejected result claims other times, which must not be recorded.
PlanCandidate rescuedCandidate(const core::Track& map) {
  PlanCandidate c = candidate(4.5, false, map);
  c.outcome.accepted = false;
  c.outcome.reason = "rejected: body rate 10.6 > 10 rad/s";
  c.outcome.best.summary.gate_times = {1.0, 2.0};
  planning::RacingResult rescue;
  rescue.summary.usable = true;
  rescue.summary.gate_times = {10.0 / 4.5, 20.0 / 4.5};
  rescue.summary.message = "rescue of direct: penalty weights x10";
  c.outcome.rescue = rescue;
  return c;
}

TEST(PlanArbiter, RescueFliesOnlyInPlaceOfAPlanInFlightThatIsNoLongerGood) {
  core::Track map = twoGates();
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const PlanCandidate fast = candidate(5.0, false, map);
  ASSERT_EQ(arbiter.decide(fast, nullptr).verdict, Verdict::kFly);
  // The plan in flight is still good: the rescue is not flown, the record is unchanged.
  const Decision kept = arbiter.decide(rescuedCandidate(map), fast.trajectory.get());
  EXPECT_EQ(kept.verdict, Verdict::kRejected);
  EXPECT_EQ(kept.reason, "rejected: body rate 10.6 > 10 rad/s");
  EXPECT_NEAR(arbiter.plannedTime(1), 4.0, kTimeTolerance);
  // An obstacle is now predicted on its line: the rescue flies, with its own gate times.
  core::Obstacle ob;
  ob.center = Eigen::Vector3d(15, 0, 2);
  ob.motion = std::make_shared<core::StaticMotion>(ob.center);
  map.obstacles.push_back(ob);
  const Decision flown = arbiter.decide(rescuedCandidate(map), fast.trajectory.get());
  EXPECT_EQ(flown.verdict, Verdict::kRescue);
  EXPECT_NE(flown.reason.find("rescue of direct"), std::string::npos) << flown.reason;
  EXPECT_NEAR(arbiter.plannedTime(0), 10.0 / 4.5, kTimeTolerance);
  EXPECT_NEAR(arbiter.plannedTime(1), 20.0 / 4.5, kTimeTolerance);
}

TEST(PlanArbiter, RescueWithoutAPlanInFlightPassesTheCandidateChecks) {
  const core::Track map = twoGates();
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  EXPECT_EQ(arbiter.decide(rescuedCandidate(map), nullptr).verdict, Verdict::kRescue);
  // A rescue that goes below min_height is refused like any candidate.
  PlanArbiter fresh(2, PlanArbiterOptions{});
  PlanCandidate low = rescuedCandidate(map);
  low.trajectory = line(0.0, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(4.5, 0, -1.0), 20.0 / 4.5);
  const Decision d = fresh.decide(low, nullptr);
  EXPECT_EQ(d.verdict, Verdict::kRejected);
  EXPECT_NE(d.reason.find("goes down"), std::string::npos) << d.reason;
  // Without a rescue (or its trajectory) a rejected candidate is rejected.
  PlanCandidate none = rescuedCandidate(map);
  none.outcome.rescue.reset();
  EXPECT_EQ(fresh.decide(none, nullptr).verdict, Verdict::kRejected);
  EXPECT_TRUE(std::isnan(fresh.plannedTime(0)));
}

TEST(PlanArbiter, DetourIsNotFlownWhileThePlanInFlightIsGood) {
  const core::Track map = twoGates();
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const PlanCandidate fast = candidate(5.0, false, map);
  ASSERT_EQ(arbiter.decide(fast, nullptr).verdict, Verdict::kFly);
  // Straight-line time to the first gate at 5 m/s: 2 s; a plan arriving after 6 s is a detour
  // (> max(2 x 2 s, 2 s + 1 s)), even when triggered.
  const PlanCandidate detour = detourCandidate(map);
  const Decision d = arbiter.decide(detour, fast.trajectory.get());
  EXPECT_EQ(d.verdict, Verdict::kKeptDetour);
  EXPECT_NE(d.reason.find("detour"), std::string::npos);
  // Without a plan in flight there is nothing better to keep.
  PlanArbiter fresh(2, PlanArbiterOptions{});
  EXPECT_EQ(fresh.decide(detour, nullptr).verdict, Verdict::kFly);
}

TEST(PlanArbiter, DetourFliesWhenThePlanInFlightIsSlowerStill) {
  const core::Track map = twoGates();
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  // The plan in flight is itself slow: G0 at 8 s (1.25 m/s).
  const PlanCandidate slow = candidate(1.25, false, map);
  ASSERT_EQ(arbiter.decide(slow, nullptr).verdict, Verdict::kFly);
  // A detour, but sooner than 8 s.
  EXPECT_EQ(arbiter.decide(detourCandidate(map), slow.trajectory.get()).verdict, Verdict::kFly);
  EXPECT_NEAR(arbiter.plannedTime(0), 6.5, kTimeTolerance);
}

// A straight line along x at 5 m/s, `dz` above the gates' centres: it reaches G0's plane at
// t = 2 s exactly.
PlanCandidate offsetLine(double dz, const core::Track& map) {
  PlanCandidate c = candidate(5.0, false, map);
  c.input.state.col(0) = Eigen::Vector3d(0, 0, 2 + dz);
  c.trajectory = line(0.0, c.input.state.col(0), Eigen::Vector3d(5, 0, 0), 4.0);
  return c;
}

TEST(CrossingOutsideOpening, FindsThePassageBesideTheGateOnly) {
  const core::Track map = twoGates();
  const core::Gate& g0 = map.gates[0];
  constexpr double kZone = 3.0;  // gate extents, the pipeline's default
  // Through the centre: a passage, not a miss.
  EXPECT_TRUE(
      std::isnan(crossingOutsideOpening(*offsetLine(0.0, map).trajectory, g0, 0, 4, kZone)));
  // 1.5 m above the centre of a 1 m ring: inside the passage zone, outside the opening.
  EXPECT_NEAR(crossingOutsideOpening(*offsetLine(1.5, map).trajectory, g0, 0, 4, kZone), 2.0, 1e-9);
  // 4 m above: beyond the zone (3 x 1 m), not counted as reaching this gate at all.
  EXPECT_TRUE(
      std::isnan(crossingOutsideOpening(*offsetLine(4.0, map).trajectory, g0, 0, 4, kZone)));
  // A window that ends before the plane is reached.
  EXPECT_TRUE(
      std::isnan(crossingOutsideOpening(*offsetLine(1.5, map).trajectory, g0, 0, 1.9, kZone)));
}

TEST(PlanArbiter, CandidatePassingBesideItsGateBeforeThePlannedCrossingIsRejected) {
  const core::Track map = twoGates();
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  // It passes 1.5 m above G0 at 2 s while it claims to cross G0 at 3 s (coming back later).
  PlanCandidate early = offsetLine(1.5, map);
  early.outcome.best.summary.gate_times = {3.0, 4.0};
  const Decision d = arbiter.decide(early, nullptr);
  EXPECT_EQ(d.verdict, Verdict::kRejected);
  EXPECT_NE(d.reason.find("outside its opening at t=2"), std::string::npos) << d.reason;
  EXPECT_TRUE(std::isnan(arbiter.plannedTime(0)));
  // The same line planned through the centre flies.
  EXPECT_EQ(arbiter.decide(offsetLine(0.0, map), nullptr).verdict, Verdict::kFly);
}

TEST(PlanArbiter, PlanInFlightPassingBesideTheGateIsNotKept) {
  // A plan in flight that passes 1.5 m above G0 at 2 s, turns back and crosses its centre at
  // 4.2 s: at its planned crossing it meets the gate, so only the plane check finds the miss.
  auto loop = std::make_shared<core::PiecewisePolynomial>(
      0.0, std::vector<core::PolynomialPiece>{linearPiece({0, 0, 3.5}, {5, 0, 0}, 2.2),
                                              linearPiece({11, 0, 3.5}, {-6, 0, -1.5}, 1.0),
                                              linearPiece({5, 0, 2}, {5, 0, 0}, 1.0),
                                              linearPiece({10, 0, 2}, {5, 0, 0}, 2.0)});
  // Flown while G0 was thought to be a 2 m ring (its opening held the pass above).
  core::Track wide = twoGates();
  wide.gates[0].radius = 2.0;
  PlanCandidate flown = candidate(5.0, false, wide);
  flown.trajectory = loop;
  flown.outcome.best.summary.gate_times = {4.2, 6.2};
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  ASSERT_EQ(arbiter.decide(flown, nullptr).verdict, Verdict::kFly);
  // Now G0 is a 1 m ring: a detour candidate (G0 at 6.5 s, later than 4.2 s) flies, because
  // the plan in flight would be scored as missing G0 at 2 s.
  EXPECT_EQ(arbiter.decide(detourCandidate(twoGates()), loop.get()).verdict, Verdict::kFly);
  // While G0 is still the 2 m ring, the same detour is kept out.
  PlanArbiter keeps(2, PlanArbiterOptions{});
  ASSERT_EQ(keeps.decide(flown, nullptr).verdict, Verdict::kFly);
  EXPECT_EQ(keeps.decide(detourCandidate(wide), loop.get()).verdict, Verdict::kKeptDetour);
}

TEST(MinFrameDistance, MeasuresTheClosestApproachToTheRing) {
  const core::Track map = twoGates();
  const core::Gate& g0 = map.gates[0];  // 1 m ring, 0.05 m tube, at x = 10 (t = 2 s at 5 m/s)
  constexpr double kSampling = 1e-9;    // the closest approach falls on a sample (t = 2 s)
  double at = 0.0;
  EXPECT_NEAR(minFrameDistance(*offsetLine(0.0, map).trajectory, g0, 0, 4, &at),
              g0.radius - 0.5 * g0.thickness, kSampling);
  EXPECT_NEAR(at, 2.0, kSampling);
  EXPECT_NEAR(minFrameDistance(*offsetLine(0.9, map).trajectory, g0, 0, 4),
              g0.radius - 0.9 - 0.5 * g0.thickness, kSampling);
  // Through the tube: 0.
  EXPECT_EQ(minFrameDistance(*offsetLine(1.0, map).trajectory, g0, 0, 4), 0.0);
  // An empty window.
  EXPECT_TRUE(std::isinf(minFrameDistance(*offsetLine(0.9, map).trajectory, g0, 3, 2)));
}

TEST(PlanArbiter, CandidateGrazingAGateFrameIsRejected) {
  const core::Track map = twoGates();
  // 0.9 m above the centre of the 1 m ring: inside the opening, 0.075 m from the tube.
  PlanCandidate grazing = offsetLine(0.9, map);
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const Decision d = arbiter.decide(grazing, nullptr);
  EXPECT_EQ(d.verdict, Verdict::kRejected);
  EXPECT_NE(d.reason.find("from the frame of gate G0 at t=2"), std::string::npos) << d.reason;
  // 0.5 m above: 0.475 m from the tube, flies.
  EXPECT_EQ(arbiter.decide(offsetLine(0.5, map), nullptr).verdict, Verdict::kFly);
  PlanArbiterOptions off;
  off.frame_clearance = 0.0;
  PlanArbiter unchecked(2, off);
  EXPECT_EQ(unchecked.decide(grazing, nullptr).verdict, Verdict::kFly);
}

// twoGates() moved to height z, with G0 of radius r0.
core::Track gatesAt(double z, double r0) {
  core::Track track = twoGates();
  for (core::Gate& g : track.gates) {
    g.center.z() = z;
    g.motion = std::make_shared<core::StaticMotion>(g.center);
  }
  track.gates[0].radius = r0;
  return track;
}

// A candidate flying along x at z through both gates of `map` at `speed` from t = 0.
PlanCandidate lineAt(double z, double speed, const core::Track& map) {
  PlanCandidate c = candidate(speed, false, map);
  c.input.state.col(0) = Eigen::Vector3d(0, 0, z);
  c.trajectory = line(0.0, c.input.state.col(0), Eigen::Vector3d(speed, 0, 0), 20.0 / speed);
  return c;
}

TEST(PlanArbiter, PlanInFlightGrazingTheNextGateFrameIsNotKept) {
  // Flown through the centres at z = 1.1. The estimate then puts G0 0.2 m higher, as a 0.4 m
  // ring: the flown plan still meets it within keep_gate_error and inside its opening, but
  // 0.175 m from its tube. A slower periodic replan through the new centres is then flown.
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const PlanCandidate flown = lineAt(1.1, 5.0, gatesAt(1.1, 1.0));
  ASSERT_EQ(arbiter.decide(flown, nullptr).verdict, Verdict::kFly);
  const PlanCandidate slower = lineAt(1.3, 4.0, gatesAt(1.3, 0.4));
  EXPECT_EQ(arbiter.decide(slower, flown.trajectory.get()).verdict, Verdict::kFly);
  // Without the rule the plan in flight is still good and the slower replan is kept out.
  PlanArbiterOptions no_frame_check;
  no_frame_check.frame_clearance = 0.0;
  PlanArbiter keeps(2, no_frame_check);
  ASSERT_EQ(keeps.decide(flown, nullptr).verdict, Verdict::kFly);
  EXPECT_EQ(keeps.decide(slower, flown.trajectory.get()).verdict, Verdict::kKeptSlower);
}

TEST(PlanArbiter, FreezesShortlyBeforeThePlannedGate) {
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  ASSERT_EQ(arbiter.decide(candidate(5.0, false, twoGates()), nullptr).verdict, Verdict::kFly);
  const double freeze = arbiter.options().freeze_before_gate;
  EXPECT_TRUE(arbiter.frozen(2.0 - 0.5 * freeze, true, 0));
  EXPECT_FALSE(arbiter.frozen(2.0 - 2.0 * freeze, true, 0));
  EXPECT_FALSE(arbiter.frozen(2.0 - 0.5 * freeze, false, 0));  // nothing in flight
  EXPECT_FALSE(arbiter.frozen(2.5, true, 0));                  // planned time passed
}

TEST(PlanArbiter, DetectsAPlannedGateThatMoved) {
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  ASSERT_EQ(arbiter.decide(candidate(5.0, false, twoGates()), nullptr).verdict, Verdict::kFly);
  const Eigen::Vector3d shift(0, 0.3, 0);
  auto moved = [&](int seq, double) -> Eigen::Vector3d {
    const Eigen::Vector3d planned(10.0 * (seq + 1), 0, 2);
    return seq == 1 ? Eigen::Vector3d(planned + shift) : planned;
  };
  EXPECT_TRUE(arbiter.plannedGateMoved(moved, 0, 0.2));
  EXPECT_FALSE(arbiter.plannedGateMoved(moved, 0, 0.4));
  EXPECT_FALSE(arbiter.plannedGateMoved(moved, 2, 0.2));  // both gates behind
}

TEST(LowestHeight, FindsTheLowestPointAfterT0) {
  // Descends from z = 2 at 1 m/s for 3 s: lowest at the end, z = -1.
  const auto dive = line(0.0, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(5, 0, -1), 3.0);
  double at = 0.0;
  EXPECT_NEAR(lowestHeight(*dive, 0.0, &at), -1.0, kTimeTolerance);
  EXPECT_NEAR(at, 3.0, kTimeTolerance);
  EXPECT_EQ(lowestHeight(*dive, 4.0), std::numeric_limits<double>::infinity());
}

// A gate estimate underground (a false detection) makes the planner aim below the ground: such
// a candidate is rejected, and a plan in flight that dives there is no longer kept.
TEST(PlanArbiter, CandidateGoingBelowMinHeightIsRejected) {
  core::Track map = twoGates();
  map.gates[1].center.z() = -2.0;
  map.gates[1].motion = std::make_shared<core::StaticMotion>(map.gates[1].center);
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  PlanCandidate c = candidate(5.0, true, map);
  // Level to the first gate at 2 s, then down to the second: z = 2 - 2 (t - 2).
  c.trajectory = std::make_shared<core::PiecewisePolynomial>(
      0.0, std::vector<core::PolynomialPiece>{
               linearPiece(Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(5, 0, 0), 2.0),
               linearPiece(Eigen::Vector3d(10, 0, 2), Eigen::Vector3d(5, 0, -2), 2.0)});
  const Decision d = arbiter.decide(c, nullptr);
  EXPECT_EQ(d.verdict, Verdict::kRejected);
  EXPECT_NE(d.reason.find("min_height"), std::string::npos) << d.reason;
  // Off: flown.
  PlanArbiterOptions off;
  off.min_height = -std::numeric_limits<double>::infinity();
  PlanArbiter lenient(2, off);
  EXPECT_EQ(lenient.decide(c, nullptr).verdict, Verdict::kFly);
  // The diving plan in flight is not kept against a slower periodic candidate on the sane map.
  const PlanCandidate slower = candidate(4.5, false, twoGates());
  EXPECT_EQ(lenient.decide(slower, c.trajectory.get()).verdict, Verdict::kKeptSlower);
  PlanArbiter strict(2, PlanArbiterOptions{});
  ASSERT_EQ(strict.decide(candidate(5.0, false, twoGates()), nullptr).verdict, Verdict::kFly);
  EXPECT_EQ(strict.decide(slower, c.trajectory.get()).verdict, Verdict::kFly);
}

// A candidate that turns back through the gate just passed (G0 at x = 10, now behind it) grazes
// that frame within frame_check_horizon: rejected, although the next gate is G1.
TEST(PlanArbiter, CandidateTurningBackIntoAPassedGateFrameIsRejected) {
  const core::Track map = twoGates();
  PlanCandidate c = candidate(5.0, true, map);
  c.input.next_sequence_index = 1;
  c.input.gates = {c.input.gates[1]};
  c.input.time = 3.0;
  c.input.state.col(0) = Eigen::Vector3d(12, 0, 1.0);
  // Back from x = 12 at z = 1.0 (the bottom of G0's unit ring centred at z = 2) at 5 m/s.
  c.trajectory = line(3.0, Eigen::Vector3d(12, 0, 1.0), Eigen::Vector3d(-5, 0, 0), 1.0);
  c.outcome.best.summary.gate_times = {5.0};
  PlanArbiter arbiter(2, PlanArbiterOptions{});
  const Decision d = arbiter.decide(c, nullptr);
  EXPECT_EQ(d.verdict, Verdict::kRejected);
  EXPECT_NE(d.reason.find("frame of gate G0"), std::string::npos) << d.reason;
  PlanArbiterOptions off;
  off.frame_check_horizon = 0.0;
  PlanArbiter lenient(2, off);
  EXPECT_EQ(lenient.decide(c, nullptr).reason.find("frame of gate G0"), std::string::npos);
}

TEST(PlanArbiter, InvalidOptionsAreRejected) {
  PlanArbiterOptions o;
  o.detour_min_speed = 0.0;
  std::string why;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("detour_min_speed"), std::string::npos);
  EXPECT_THROW(PlanArbiter(2, o), std::invalid_argument);
  EXPECT_THROW(PlanArbiter(2, PlanArbiterOptions{}, 0.0), std::invalid_argument);
  PlanArbiterOptions early;
  early.keep_early_crossing = -0.1;
  EXPECT_FALSE(early.isValid(&why));
  EXPECT_NE(why.find("keep_early_crossing"), std::string::npos);
  PlanArbiterOptions frame;
  frame.frame_clearance = -0.1;
  EXPECT_FALSE(frame.isValid(&why));
  EXPECT_NE(why.find("frame_clearance"), std::string::npos);
  PlanArbiterOptions height;
  height.min_height = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(height.isValid(&why));
  EXPECT_NE(why.find("min_height"), std::string::npos);
}

}  // namespace
}  // namespace racer::runtime
