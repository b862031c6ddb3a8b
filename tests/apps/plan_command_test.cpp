// `racer plan` end to end on the bundled problems and on malformed files.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "racer_process.h"

namespace {

using racer::testing::runRacer;

constexpr int kNoPlanExit = 1;
constexpr int kBadInputExit = 2;
constexpr double kGateTolerance = 1e-6;  // m

std::string writeProblem(const std::string& name, const std::string& body) {
  const std::string path = ::testing::TempDir() + "/" + std::to_string(getpid()) + "_" + name;
  std::ofstream(path) << "track: " << RACER_CONFIG_DIR << "/tracks/split_s.yaml\n"
                      << "quadrotor: " << RACER_CONFIG_DIR << "/quadrotors/split_s_quadrotor.yaml\n"
                      << body;
  return path;
}

TEST(PlanCommand, LocalReplanThroughTwoGatesMeetsThemExactly) {
  const auto run =
      runRacer("plan " + std::string(RACER_CONFIG_DIR) + "/problems/split_s_replan.yaml");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto json = nlohmann::json::parse(run.out);
  EXPECT_EQ(json["status"], "ok") << json["message"];
  ASSERT_EQ(json["gate_errors"].size(), 2u);
  for (const auto& e : json["gate_errors"]) EXPECT_LE(e.get<double>(), kGateTolerance);
  // gate_times are absolute on the start clock (start.time = 2 s).
  EXPECT_GT(json["gate_times"][0].get<double>(), 2.0);
  EXPECT_DOUBLE_EQ(json["trajectory"]["start_time"].get<double>(), 2.0);
  EXPECT_FALSE(json["topologies"].empty());
  // Usable means within the quadrotor's limits (config/quadrotors/split_s_quadrotor.yaml).
  constexpr double kThrustMax = 27.516, kBodyRateMax = 15.0;  // N, rad/s
  EXPECT_LE(json["max_thrust"].get<double>(), kThrustMax);
  EXPECT_GE(json["min_thrust"].get<double>(), 0.0);
  EXPECT_LE(json["max_body_rate"].get<double>(), kBodyRateMax);
  EXPECT_FALSE(json["trajectory"]["pieces"].empty());
}

struct BadCase {
  std::string name, body, field;
};
class PlanBadInputTest : public ::testing::TestWithParam<BadCase> {};

TEST_P(PlanBadInputTest, ExitsTwoNamingFileAndField) {
  const BadCase& c = GetParam();
  const std::string file = writeProblem("plan_" + c.name + ".yaml", c.body);
  const auto run = runRacer("plan " + file);
  EXPECT_EQ(run.exit_code, kBadInputExit) << run.out;
  EXPECT_NE(run.err.find(c.field), std::string::npos) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, PlanBadInputTest,
    ::testing::Values(
        BadCase{"missing_start", "planner: {horizon: 2}\n", "start"},
        BadCase{"bad_horizon", "planner: {horizon: 0}\nstart: {time: 0}\n", "horizon"},
        BadCase{"unknown_option", "planner: {warp_speed: 9}\nstart: {time: 0}\n", "warp_speed"},
        BadCase{"bad_mode", "planner: {gate_constraint: maybe}\nstart: {time: 0}\n",
                "gate_constraint"},
        BadCase{"next_gate", "start: {time: 0, next_gate: 99}\n", "next_gate"},
        BadCase{"nan_position", "start: {position: [0, .nan, 1]}\n", "start.position[1]"}),
    [](const auto& info) { return info.param.name; });

TEST(PlanCommand, MissingTrackFileIsNamed) {
  const std::string path =
      ::testing::TempDir() + "/" + std::to_string(getpid()) + "_plan_no_track.yaml";
  std::ofstream(path) << "track: missing_track.yaml\nquadrotor: q.yaml\nstart: {time: 0}\n";
  const auto run = runRacer("plan " + path);
  EXPECT_EQ(run.exit_code, kBadInputExit);
  EXPECT_NE(run.err.find("missing_track.yaml"), std::string::npos) << run.err;
}

TEST(PlanCommand, QuadrotorThatCannotHoverIsBadInputNamingFileAndField) {
  const std::string quad =
      ::testing::TempDir() + "/" + std::to_string(getpid()) + "_weak_quad.yaml";
  std::ofstream(quad) << "mass: 1.0\nthrust_min: 0\nthrust_max: 5.0\nbody_rate_max: 10\n";
  const std::string path =
      ::testing::TempDir() + "/" + std::to_string(getpid()) + "_plan_weak.yaml";
  std::ofstream(path) << "track: " << RACER_CONFIG_DIR
                      << "/tracks/split_s.yaml\nquadrotor: " << quad
                      << "\nplanner: {horizon: 2}\nstart: {time: 0}\n";
  // The planners report such a quadrotor as infeasible (racing_optimizer_test); as a file it is
  // bad input naming the file and the field.
  const auto run = runRacer("plan " + path);
  EXPECT_EQ(run.exit_code, kBadInputExit) << run.out;
  EXPECT_NE(run.err.find(quad), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("thrust_max"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("hover"), std::string::npos) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
}

// Non-positive limits and a quadrotor exactly at the hover boundary are bad input: exit 2, one
// "error: " line naming the quadrotor file and the field.
struct QuadrotorCase {
  std::string name, quadrotor, field;
};
void PrintTo(const QuadrotorCase& c, std::ostream* os) { *os << c.name; }
class PlanBadQuadrotorTest : public ::testing::TestWithParam<QuadrotorCase> {};

TEST_P(PlanBadQuadrotorTest, ExitsTwoNamingFileAndField) {
  const QuadrotorCase& c = GetParam();
  const std::string prefix = ::testing::TempDir() + "/" + std::to_string(getpid()) + "_";
  const std::string quad = prefix + "quad_" + c.name + ".yaml";
  std::ofstream(quad) << c.quadrotor;
  const std::string path = prefix + "plan_quad_" + c.name + ".yaml";
  std::ofstream(path) << "track: " << RACER_CONFIG_DIR
                      << "/tracks/split_s.yaml\nquadrotor: " << quad
                      << "\nplanner: {horizon: 2}\nstart: {time: 0}\n";
  const auto run = runRacer("plan " + path);
  EXPECT_EQ(run.exit_code, kBadInputExit) << run.out;
  EXPECT_EQ(run.err.rfind("error: ", 0), 0u) << run.err;
  EXPECT_NE(run.err.find(quad), std::string::npos) << run.err;
  EXPECT_NE(run.err.find(c.field), std::string::npos) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, PlanBadQuadrotorTest,
    ::testing::Values(
        QuadrotorCase{"zero_rate", "mass: 1\nthrust_min: 0\nthrust_max: 30\nbody_rate_max: 0\n",
                      "body_rate_max"},
        QuadrotorCase{"negative_rate",
                      "mass: 1\nthrust_min: 0\nthrust_max: 30\nbody_rate_max: -3\n",
                      "body_rate_max"},
        QuadrotorCase{"zero_mass", "mass: 0\nthrust_min: 0\nthrust_max: 30\nbody_rate_max: 10\n",
                      "mass"},
        QuadrotorCase{"negative_mass",
                      "mass: -1\nthrust_min: 0\nthrust_max: 30\nbody_rate_max: 10\n", "mass"},
        QuadrotorCase{"zero_thrust", "mass: 1\nthrust_min: 0\nthrust_max: 0\nbody_rate_max: 10\n",
                      "thrust_max"},
        QuadrotorCase{"negative_thrust",
                      "mass: 1\nthrust_min: 0\nthrust_max: -5\nbody_rate_max: 10\n", "thrust_max"},
        QuadrotorCase{"negative_thrust_min",
                      "mass: 1\nthrust_min: -1\nthrust_max: 30\nbody_rate_max: 10\n", "thrust_min"},
        QuadrotorCase{"zero_gravity",
                      "mass: 1\nthrust_min: 0\ngravity: 0\nthrust_max: 30\nbody_rate_max: 10\n",
                      "gravity"},
        // thrust_max = m g exactly: hovering needs all of it, nothing is left to manoeuvre.
        QuadrotorCase{
            "hover_boundary",
            "mass: 1\nthrust_min: 0\ngravity: 9.81\nthrust_max: 9.81\nbody_rate_max: 10\n",
            "cannot hover"},
        QuadrotorCase{
            "negative_drag",
            "mass: 1\nthrust_min: 0\nthrust_max: 30\nbody_rate_max: 10\ndrag: {dh: -0.1}\n",
            "drag.dh"}),
    [](const auto& info) { return info.param.name; });

TEST(PlanCommand, ValidInputWithoutAUsablePlanExitsOneAndSaysWhy) {
  // Hard gates are met to ~1e-13 m in floating point, never to 1e-30 m: no plan is usable.
  const std::string file = writeProblem(
      "plan_no_plan.yaml",
      "planner: {horizon: 2, gate_tolerance: 1.0e-30}\n"
      "start: {position: [-1.1, -1.6, 3.6], velocity: [8, 0, 0], time: 2.0, next_gate: 1}\n");
  const auto run = runRacer("plan " + file);
  EXPECT_EQ(run.exit_code, kNoPlanExit) << run.err;
  const auto json = nlohmann::json::parse(run.out);
  EXPECT_NE(json["status"], "ok");
  EXPECT_NE(json["message"].get<std::string>().find("gate missed"), std::string::npos)
      << json["message"];
}

TEST(PlanCommand, OpeningModeCrossesInsideTheOpeningMinusTheMargin) {
  constexpr double kMargin = 0.4;    // m
  constexpr double kHalfSide = 1.2;  // m, Split-S gates are 2.4 m squares
  const std::string file = writeProblem(
      "plan_opening.yaml",
      "planner: {horizon: 2, gate_constraint: opening, gate_margin: 0.4}\n"
      "start: {position: [-1.1, -1.6, 3.6], velocity: [8, 0, 0], time: 2.0, next_gate: 1}\n");
  const auto run = runRacer("plan " + file);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto json = nlohmann::json::parse(run.out);
  EXPECT_EQ(json["status"], "ok") << json["message"];
  EXPECT_EQ(json["gate_constraint"], "opening");
  ASSERT_EQ(json["gate_offsets"].size(), 2u);
  for (const auto& e : json["gate_errors"]) EXPECT_LE(e.get<double>(), kGateTolerance);
  // Inside the usable square: |offset| <= sqrt(2) (half side - margin).
  for (const auto& d : json["gate_offsets"])
    EXPECT_LE(d.get<double>(), std::sqrt(2.0) * (kHalfSide - kMargin) + kGateTolerance);
}

}  // namespace
