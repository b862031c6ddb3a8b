// `racer live --device replay:DATASET`: a 30 Hz recording of the sample track streamed at its
// recorded rate through the live path (grabber thread, single-slot mailbox, ReplayPipeline)
// keeps real time with at most 1 % dropped; under 2x overload it drops frames and latency stays
// bounded instead of growing; devices that are not there exit 2 with one line.
// Wall-clock tests on a shared 2-core CI machine: bounds are generous and explained.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "racer_process.h"

namespace racer {
namespace {
namespace fs = std::filesystem;
using testing::runRacer;

constexpr double kPeriodMs = 1000.0 / 30.0;  // the recording's camera rate

bool oneLine(const std::string& s) {
  const std::string t = s.substr(0, s.find_last_not_of('\n') + 1);
  return !t.empty() && t.find('\n') == std::string::npos;
}

class LiveCommand : public ::testing::Test {
 protected:
  // One 30 Hz recording for the suite (about 135 frames over the 4.5 s lap, ~10 s to write).
  static void SetUpTestSuite() {
    dataset_ =
        new fs::path(fs::path(::testing::TempDir()) / ("racer_live_" + std::to_string(::getpid())));
    fs::remove_all(*dataset_);
    record_ = new testing::CommandRun(runRacer("record " + std::string(RACER_CONFIG_DIR) +
                                               "/tracks/sample.yaml --seed 1 --out " +
                                               dataset_->string()));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dataset_);
    delete dataset_;
    delete record_;
  }
  void SetUp() override { ASSERT_EQ(record_->exit_code, 0) << record_->err; }

  static nlohmann::json live(const std::string& extra, std::string* err = nullptr) {
    const testing::CommandRun r =
        runRacer("live --device replay:" + dataset_->string() + " " + extra);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    if (err) *err = r.err;
    return r.exit_code == 0 ? nlohmann::json::parse(r.out) : nlohmann::json::object();
  }

  static fs::path* dataset_;
  static testing::CommandRun* record_;
};
fs::path* LiveCommand::dataset_ = nullptr;
testing::CommandRun* LiveCommand::record_ = nullptr;

TEST_F(LiveCommand, ReplayKeepsRealTimeAt30HzWithAtMostOnePercentDropped) {
  const nlohmann::json rec = nlohmann::json::parse(std::ifstream(*dataset_ / "record.json"));
  const int frames = rec["frames_written"].get<int>();
  ASSERT_GE(frames, 100) << "need >= 100 frames for a 1 % bound";
  // Replanning off: its occasional 40-80 ms solves on this machine would cost a frame each
  // (README_bag_live.md reports the numbers with replanning on). Detection takes ~2-9 ms of the
  // 33 ms period, so a drop needs a > 60 ms stall.
  const fs::path out =
      fs::path(::testing::TempDir()) / ("racer_live_out_" + std::to_string(getpid()));
  const nlohmann::json j = live("--no-replan --out " + out.string());
  ASSERT_FALSE(j.empty());
  EXPECT_EQ(j["stop_reason"], "end of stream");
  EXPECT_EQ(j["frames_captured"].get<int>(), frames);
  EXPECT_EQ(j["frames_processed"].get<int>() + j["frames_dropped"].get<int>(), frames);
  EXPECT_LE(j["frames_dropped"].get<int>(), static_cast<int>(std::floor(0.01 * frames)));
  EXPECT_EQ(j["frames_without_pose"].get<int>(), 0);
  // Real time: the recording spans (frames - 1) periods; +1 s for start-up (config, first PNG).
  const double span = (frames - 1) * kPeriodMs / 1000.0;
  EXPECT_GE(j["wall_s"].get<double>(), span - 0.05);
  EXPECT_LE(j["wall_s"].get<double>(), span + 1.0);
  EXPECT_NEAR(j["capture_rate_hz"].get<double>(), 30.0, 3.0);
  // Latency = wait + processing; the median well inside one period.
  EXPECT_LT(j["latency_ms"]["median"].get<double>(), kPeriodMs);
  EXPECT_GT(j["detection"]["detections"].get<int>(), 0);
  const nlohmann::json summary = nlohmann::json::parse(std::ifstream(out / "summary.json"));
  EXPECT_EQ(summary["frames_captured"], j["frames_captured"]);
  int lines = 0;
  std::ifstream jsonl(out / "detections.jsonl");
  for (std::string line; std::getline(jsonl, line);) lines += !line.empty();
  EXPECT_EQ(lines, j["frames_processed"].get<int>());
  fs::remove_all(out);
}

TEST_F(LiveCommand, TwiceOverloadedDropsFramesInsteadOfBuildingLatency) {
  // Calibrate over the whole recording (frame costs change along the flight): the cost of one
  // repetition (the same frame's detection again, cache-warm, so cheaper than a first one) at
  // overload 8 (load ~0.7, nothing dropped), then K for 2.5 frame periods per frame.
  constexpr int kCalibration = 8;
  const nlohmann::json base = live("--no-replan --overload " + std::to_string(kCalibration));
  ASSERT_FALSE(base.empty());
  const double repetition_ms =
      std::max(0.2, base["process_ms"]["median"].get<double>() / kCalibration);
  const int k = std::max(2, static_cast<int>(std::ceil(2.5 * kPeriodMs / repetition_ms)));
  const nlohmann::json j = live("--no-replan --overload " + std::to_string(k));
  ASSERT_FALSE(j.empty());
  const double load = j["load"].get<double>();
  const double drop = j["drop_rate"].get<double>();
  const double process_median = j["process_ms"]["median"].get<double>();
  // The calibration aims at load 2.5; repetition costs vary with the load of the shared machine
  // (measured load 1.25-2.0 for the same K), so only require a clear overload and check the
  // behaviour against the load actually reached.
  ASSERT_GE(load, 1.2) << "overload " << k << " did not overload (process " << process_median
                       << " ms)";
  // At load L the loop can take 1/L of the frames: expect 1 - 1/L dropped, give 0.15 slack.
  EXPECT_GE(drop, 1.0 - 1.0 / load - 0.15) << "load " << load;
  EXPECT_EQ(j["frames_processed"].get<int>() + j["frames_dropped"].get<int>(),
            j["frames_captured"].get<int>());
  // Bounded latency: a frame waits at most one processing time, then is processed, so
  // latency <= ~2 x processing; 4 x + 100 ms leaves room for stalls. A queue instead would
  // reach (load - 1) x the 4.5 s recording = seconds by the end.
  EXPECT_LT(j["latency_ms"]["p95"].get<double>(), 4.0 * process_median + 100.0);
  EXPECT_LT(j["latency_ms"]["max"].get<double>(), 1000.0);
}

// Replanning runs on its own thread: a planner made slow on purpose (every solve repeated until
// it takes >= 80 ms, several frame periods) costs no more frames than no planning at all.
constexpr double kSlowPlanMs = 80.0;

TEST_F(LiveCommand, SlowPlannerDropsNoMoreFramesThanNoPlanning) {
  // Every solve is padded to kSlowPlanMs of wall clock (a repeat count would depend on how
  // fast warm-started solves are on this machine).
  const nlohmann::json slow = live("--plan-min-ms " + std::to_string(kSlowPlanMs));
  const nlohmann::json none = live("--no-replan");
  ASSERT_FALSE(slow.empty());
  ASSERT_FALSE(none.empty());
  ASSERT_GT(slow["replans"].get<int>(), 0);
  EXPECT_GE(slow["replan_ms"]["median"].get<double>(), kSlowPlanMs);
  const int frames = slow["frames_captured"].get<int>();
  // Two frames: repeated --no-replan runs on the shared 2-core machine differ by 1-2 drops.
  const int slack = std::max(2, static_cast<int>(std::floor(0.01 * frames)));
  EXPECT_LE(slow["frames_dropped"].get<int>(), none["frames_dropped"].get<int>() + slack);
  EXPECT_LT(slow["latency_ms"]["median"].get<double>(), kPeriodMs);
}

TEST_F(LiveCommand, DurationAndSpeedOptions) {
  const nlohmann::json j = live("--no-replan --duration 1.0 --speed 2");
  ASSERT_FALSE(j.empty());
  EXPECT_EQ(j["stop_reason"], "duration");
  EXPECT_NEAR(j["wall_s"].get<double>(), 1.0, 0.5);
  EXPECT_NEAR(j["capture_rate_hz"].get<double>(), 60.0, 12.0);  // 2 x the recorded 30 Hz
}

TEST(LiveCommandErrors, DevicesThatAreNotThereExitTwoWithOneLine) {
  const std::string camera = std::string(RACER_CONFIG_DIR) + "/cameras/d435_640x480.yaml";
  struct Case {
    std::string args, expect;
  };
  for (const Case& c :
       {Case{"--device v4l2:/dev/racer-no-video --camera " + camera,
             "v4l2:/dev/racer-no-video: cannot open"},
        Case{"--device v4l2:/dev/null --camera " + camera, "not a V4L2 device"},
        Case{"--device openni2:racer-no-device --camera " + camera, "openni2:racer-no-device: "},
        Case{"--device v4l2:/dev/video0", "--camera: required"},
        Case{"--device kinect:0 --camera " + camera, "expected openni2[:URI]"},
        Case{"--device replay:/no/such/dataset", "/no/such/dataset"},
        Case{"--device replay:/tmp --overload 0", "overload"}}) {
    const testing::CommandRun r = runRacer("live " + c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << ": " << r.err;
    EXPECT_TRUE(oneLine(r.err)) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.args << ": " << r.err;
  }
}

}  // namespace
}  // namespace racer
