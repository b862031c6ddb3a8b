// `racer sitl`: the simulator as a MAVLink vehicle over loopback UDP with `racer fly`'s flight
// side against it, on the wall clock. The sample track (3 gates, a ~4.2 s lap in `racer
// simulate --motion prior --seed 1`) must complete with the link statistics reported.
// Wall-clock test on a shared 2-core machine: bounds are generous and explained; the process
// runs under `timeout` so that it cannot hang the suite.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "racer_process.h"

namespace racer {
namespace {

using racer::testing::CommandRun;
using racer::testing::runRacer;

constexpr int kHangGuardS = 90;  // s: the run ends by itself well before (race timeout 20 s)

TEST(SitlCommand, SampleTrackCompletesOverTheMavlinkLinkWithLinkStatistics) {
  const std::string out_dir = ::testing::TempDir() + "/racer_sitl_out_" + std::to_string(getpid());
  // --motion prior: the moving gate S2 from its prior pattern. This test is about the link and
  // the flight path; learning S2's motion in the 2 s before it is reached is marginal on this
  // track in `racer simulate` too (seed-dependent misses).
  const CommandRun r =
      runRacer("sitl " + std::string(RACER_CONFIG_DIR) +
                   "/tracks/sample.yaml --seed 1 --motion prior --timeout 20 --out " + out_dir,
               kHangGuardS);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["completed"].get<bool>()) << j.value("failure", "");
  EXPECT_EQ(j["gates_passed"].get<int>(), j["gates_total"].get<int>());
  EXPECT_TRUE(j["mode"]["sitl"].get<bool>());
  EXPECT_EQ(j["mode"]["odometry"], "drifting");
  // `racer simulate --motion prior --seed 1` laps the sample track in 4.19 s. On the wall clock
  // real latencies and jitter change which replans win, so laps spread (3.7-5.1 s measured); a
  // lap that hovers, stalls or detours takes far longer or never ends.
  constexpr double kSimulateLap = 4.19;
  EXPECT_GT(j["lap_time"].get<double>(), 0.5 * kSimulateLap);
  EXPECT_LT(j["lap_time"].get<double>(), 2.0 * kSimulateLap);
  const nlohmann::json& link = j["link"];
  // SET_ATTITUDE_TARGET at the 100 Hz control rate; at least the 50 Hz the issue asks, even on
  // a loaded machine.
  EXPECT_GE(link["setpoint_rate_hz"].get<double>(), 50.0);
  EXPECT_LE(link["setpoint_rate_hz"].get<double>(), 101.0);
  EXPECT_EQ(link["crc_errors"].get<int>(), 0);  // loopback UDP does not corrupt
  EXPECT_EQ(link["vehicle_crc_errors"].get<int>(), 0);
  // Odometry at 200 Hz: the age at a control tick stays far below the 100 ms failsafe.
  EXPECT_LT(link["odometry_age_ms"]["p95"].get<double>(), 100.0);
  EXPECT_GT(j["depth_frames"]["perceived"].get<int>(), 0);
  EXPECT_EQ(j["flight"]["phase"], "finished");
  for (const char* file : {"summary.json", "log.csv", "plot.png", "view.html"})
    EXPECT_TRUE(std::filesystem::exists(out_dir + "/" + file)) << file;
  std::filesystem::remove_all(out_dir);
}

}  // namespace
}  // namespace racer
