// `racer fly`: bad link URLs and devices are bad input (exit 2, one line naming the option); an
// autopilot that never answers ends the session after --start-timeout with exit 1 and the
// reason in the JSON (the flight path itself is exercised by racer sitl and the link tests).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "racer_process.h"

namespace racer {
namespace {
using testing::runRacer;

bool oneLine(const std::string& s) {
  const std::string t = s.substr(0, s.find_last_not_of('\n') + 1);
  return !t.empty() && t.find('\n') == std::string::npos;
}

TEST(FlyCommand, MalformedMavlinkUrlIsBadInputNamingTheOption) {
  const testing::CommandRun r =
      runRacer("fly --device replay:" + std::string(RACER_SAMPLE_DATASET_DIR) +
               " --mavlink tcp://1.2.3.4:5");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(oneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("--mavlink"), std::string::npos) << r.err;
}

TEST(FlyCommand, ControlRateBelowFiftyHertzIsBadInput) {
  const testing::CommandRun r =
      runRacer("fly --device replay:" + std::string(RACER_SAMPLE_DATASET_DIR) +
               " --mavlink udpout://127.0.0.1:9 --control-rate 20");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--control-rate"), std::string::npos) << r.err;
}

TEST(FlyCommand, SilentAutopilotEndsAfterTheStartTimeoutWithExitOne) {
  // UDP port 9 (discard): our heartbeats leave, nothing answers.
  const testing::CommandRun r =
      runRacer("fly --device replay:" + std::string(RACER_SAMPLE_DATASET_DIR) +
               " --mavlink udpout://127.0.0.1:9 --start-timeout 0.5");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["phase"], "failsafe");
  EXPECT_NE(j["reason"].get<std::string>().find("not connected within 0.5 s"), std::string::npos)
      << j["reason"];
  EXPECT_EQ(j["link"]["setpoints_sent"].get<int>(), 0);  // nothing to command without autopilot
  EXPECT_GE(j["link"]["heartbeats_sent"].get<int>(), 1);
  EXPECT_FALSE(j["land_sent"].get<bool>());
}

}  // namespace
}  // namespace racer
