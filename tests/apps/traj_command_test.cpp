// `racer traj` end to end: valid input gives the MINCO JSON; bad input exits 2 with a one-line
// reason naming the file and the field.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "racer_process.h"

namespace {

using racer::testing::runRacer;

constexpr int kBadInputExit = 2;
constexpr double kTolerance = 1e-9;

const char* kHead = "head: [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\n";
const char* kTail = "tail: [[3, 1, 0], [0, 0, 0], [0, 0, 0]]\n";

TEST(TrajCommand, GeneralDurationsGiveCoefficientsEnergyAndGradients) {
  const std::string file = racer::testing::writeTempFile(
      "traj_ok.yaml", std::string(kHead) + kTail + "waypoints: [[1, 0, 0], [2, 1, 0]]\n" +
                          "durations: [1.0, 1.5, 2.0]\n");
  const auto run = runRacer("traj " + file);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto json = nlohmann::json::parse(run.out);
  ASSERT_EQ(json["coeffs"].size(), 3u);
  EXPECT_EQ(json["coeffs"][0].size(), 3u);                              // axes
  EXPECT_EQ(json["coeffs"][0][0].size(), 6u);                           // c0..c5
  EXPECT_NEAR(json["coeffs"][1][0][0].get<double>(), 1.0, kTolerance);  // piece 1 starts at q1
  EXPECT_GT(json["energy"].get<double>(), 0.0);
  EXPECT_EQ(json["grad_waypoints"].size(), 2u);
  EXPECT_EQ(json["grad_durations"].size(), 3u);
}

TEST(TrajCommand, TimeUniformInputReportsTotalTimeGradient) {
  const std::string file = racer::testing::writeTempFile(
      "traj_uniform.yaml", std::string(kHead) + kTail +
                               "waypoints: [[1, 0, 0], [2, 1, 0]]\ntotal_time: 4.5\n"
                               "pieces: 3\n");
  const auto run = runRacer("traj " + file);
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto json = nlohmann::json::parse(run.out);
  EXPECT_NEAR(json["durations"][1].get<double>(), 1.5, kTolerance);
  // More time, less jerk: the energy falls with T.
  EXPECT_LT(json["grad_total_time"].get<double>(), 0.0);
  // T_i = T / M for every piece, so dE/dT is the mean of the per-piece gradients.
  double mean = 0.0;
  for (const auto& g : json["grad_durations"]) mean += g.get<double>() / 3.0;
  EXPECT_NEAR(json["grad_total_time"].get<double>(), mean, 1e-9 * std::abs(mean));
}

struct BadCase {
  std::string name, yaml, field;
};

class TrajBadInputTest : public ::testing::TestWithParam<BadCase> {};

TEST_P(TrajBadInputTest, ExitsTwoNamingFileAndField) {
  const BadCase& c = GetParam();
  const std::string file = racer::testing::writeTempFile("traj_" + c.name + ".yaml", c.yaml);
  const auto run = runRacer("traj " + file);
  EXPECT_EQ(run.exit_code, kBadInputExit) << run.out;
  EXPECT_TRUE(run.out.empty());
  EXPECT_NE(run.err.find(file), std::string::npos) << run.err;
  EXPECT_NE(run.err.find(c.field), std::string::npos) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
}

const std::string kWaypoints = "waypoints: [[1, 0, 0]]\n";
INSTANTIATE_TEST_SUITE_P(
    Cases, TrajBadInputTest,
    ::testing::Values(
        BadCase{"head_rows",
                "head: [[0, 0, 0], [0, 0, 0]]\n" + std::string(kTail) + kWaypoints +
                    "durations: [1, 1]\n",
                "head"},
        BadCase{"row_length",
                std::string(kHead) + kTail + "waypoints: [[1, 0]]\ndurations: [1, 1]\n",
                "waypoints[0]"},
        BadCase{
            "waypoint_count",
            std::string(kHead) + kTail + "waypoints: [[1, 0, 0], [2, 0, 0]]\ndurations: [1, 1]\n",
            "waypoints"},
        BadCase{"nonpositive", std::string(kHead) + kTail + kWaypoints + "durations: [1, -1]\n",
                "durations[1]"},
        BadCase{"nan",
                std::string(kHead) + kTail + "waypoints: [[1, .nan, 0]]\ndurations: [1, 1]\n",
                "waypoints[0][1]"},
        BadCase{"missing_tail", std::string(kHead) + kWaypoints + "durations: [1, 1]\n", "tail"},
        BadCase{"missing_durations", std::string(kHead) + kTail + kWaypoints, "durations"},
        BadCase{"broken_yaml", "head: [[0, 0, 0], [0, 0\n", "invalid YAML"},
        BadCase{"uniform_pieces", std::string(kHead) + kTail + kWaypoints + "total_time: 2\n",
                "pieces"}),
    [](const auto& info) { return info.param.name; });

TEST(TrajCommand, MissingFileExitsTwo) {
  const auto run = runRacer("traj /nonexistent/traj.yaml");
  EXPECT_EQ(run.exit_code, kBadInputExit);
  EXPECT_NE(run.err.find("/nonexistent/traj.yaml"), std::string::npos);
}

}  // namespace
