// Real-time loop of `racer live`: mailbox semantics, a replayed 30 Hz stream kept in real time,
// overload dropping frames instead of queueing latency, device failures as one-line errors.
// The loop runs on a SimulatedLiveTime (processing "takes" simulated time), so every count and
// latency is exact and no test sleeps; the wall clock is exercised end to end by `racer live`
// (tests/apps/live_command_test.cpp).
#include "racer/datasets/live.h"

#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <thread>

namespace racer::datasets {
namespace {

constexpr double kRate = 30.0;  // Hz, the camera rate of the pipeline
constexpr double kPeriodMs = 1000.0 / kRate;
// Simulated times are whole nanoseconds: a duration of d seconds is d truncated to 1 ns, and a
// sum of up to a few hundred such sleeps stays within 1 us of the exact value.
constexpr double kTimeToleranceMs = 1e-3;

/// n frames of a small constant image at kRate on a clock starting at t0.
class SyntheticSource : public DepthSource {
 public:
  SyntheticSource(int n, double t0 = 100.0) : n_(n), t0_(t0) {
    camera_.width = 32;
    camera_.height = 24;
    camera_.fx = camera_.fy = 20.0;
    camera_.cx = 15.5;
    camera_.cy = 11.5;
  }
  bool next(DepthImage* image) override {
    if (k_ >= n_) return false;
    image->t = t0_ + k_ / kRate;
    image->depth_m = cv::Mat(camera_.height, camera_.width, CV_32FC1, cv::Scalar(2.0f));
    image->origin = "synthetic #" + std::to_string(k_);
    ++k_;
    return true;
  }
  const SkipLog& skipped() const override { return skipped_; }
  const core::PinholeCamera& camera() const override { return camera_; }

 private:
  int n_, k_ = 0;
  double t0_;
  SkipLog skipped_;
  core::PinholeCamera camera_;
};

/// A device that never delivers a frame.
class SilentDevice : public LiveDevice {
 public:
  explicit SilentDevice(LiveTime& time) : time_(time) {}
  Grab grab(double timeout_s, DepthImage*) override {
    time_.sleepFor(timeout_s);
    return Grab::kTimeout;
  }
  const core::PinholeCamera& camera() const override { return camera_; }
  std::string name() const override { return "silent"; }

 private:
  LiveTime& time_;
  core::PinholeCamera camera_;
};

double msSinceEpoch(const LiveTime& time) {
  return std::chrono::duration<double, std::milli>(time.now().time_since_epoch()).count();
}

LiveFrame frame(std::int64_t sequence) {
  LiveFrame f;
  f.sequence = sequence;
  return f;
}

TEST(LatestFrameMailbox, KeepsOnlyTheNewestFrame) {
  LatestFrameMailbox box;
  EXPECT_FALSE(box.put(frame(0)));
  EXPECT_TRUE(box.put(frame(1)));  // replaced frame 0: the caller counts a drop
  EXPECT_TRUE(box.put(frame(2)));
  LiveFrame got;
  ASSERT_TRUE(box.take(&got));
  EXPECT_EQ(got.sequence, 2);
  EXPECT_FALSE(box.put(frame(3)));  // slot was empty again
  box.close();
  ASSERT_TRUE(box.take(&got));  // frames inside are still handed out after close
  EXPECT_EQ(got.sequence, 3);
  EXPECT_FALSE(box.take(&got));
  EXPECT_FALSE(box.discard());
}

TEST(LatestFrameMailbox, TakeWaitsForAFrame) {
  SimulatedLiveTime time;
  LatestFrameMailbox box(time);
  time.enter();
  std::thread producer([&] {
    time.sleepFor(0.050);
    box.put(frame(7));
    time.leave();
  });
  LiveFrame got;
  ASSERT_TRUE(box.take(&got));  // idle: time moves to the producer's wake-up
  EXPECT_EQ(got.sequence, 7);
  EXPECT_NEAR(msSinceEpoch(time), 50.0, kTimeToleranceMs);
  producer.join();
}

TEST(SimulatedLiveTime, StandsStillWhileAThreadRunsAndJumpsWhenAllSleep) {
  SimulatedLiveTime time;
  std::mutex mutex;
  std::vector<std::pair<char, double>> events;
  auto record = [&](char who) {
    std::lock_guard<std::mutex> lock(mutex);
    events.emplace_back(who, msSinceEpoch(time));
  };
  time.enter();
  std::thread b([&] {
    time.sleepFor(0.015);
    record('B');
    time.leave();
  });
  // However long this thread takes on the wall clock between its sleeps, B cannot be woken at
  // 15 ms before this thread sleeps past it.
  time.sleepFor(0.010);
  record('A');
  time.sleepFor(0.010);
  record('A');
  b.join();
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].first, 'A');
  EXPECT_NEAR(events[0].second, 10.0, kTimeToleranceMs);
  EXPECT_EQ(events[1].first, 'B');
  EXPECT_NEAR(events[1].second, 15.0, kTimeToleranceMs);
  EXPECT_EQ(events[2].first, 'A');
  EXPECT_NEAR(events[2].second, 20.0, kTimeToleranceMs);
}

TEST(DeviceSpec, ParsesTheThreeKinds) {
  EXPECT_EQ(parseDeviceSpec("openni2").kind, DeviceSpec::Kind::kOpenNI2);
  EXPECT_EQ(parseDeviceSpec("openni2").address, "");
  EXPECT_EQ(parseDeviceSpec("openni2:1d27/0601@2/5").address, "1d27/0601@2/5");
  const DeviceSpec v = parseDeviceSpec("v4l2:/dev/video4");
  EXPECT_EQ(v.kind, DeviceSpec::Kind::kV4l2);
  EXPECT_EQ(v.address, "/dev/video4");
  const DeviceSpec r = parseDeviceSpec("replay:/data/run 1");
  EXPECT_EQ(r.kind, DeviceSpec::Kind::kReplay);
  EXPECT_EQ(r.address, "/data/run 1");
  EXPECT_THROW(parseDeviceSpec("v4l2"), std::invalid_argument);
  EXPECT_THROW(parseDeviceSpec("replay:"), std::invalid_argument);
  EXPECT_THROW(parseDeviceSpec("kinect:0"), std::invalid_argument);
}

TEST(LiveLoop, ReplayKeepsRealTimeAt30Hz) {
  // 150 frames = 4.97 s at 30 Hz. Processing takes 5 ms, far below the 33 ms period: no frame
  // waits, none is dropped, each is done 5 ms after its release.
  constexpr int kFrames = 150;
  constexpr double kProcessS = 0.005;
  SimulatedLiveTime time;
  auto device =
      openReplay(std::make_unique<SyntheticSource>(kFrames), "replay:synthetic", {}, time);
  std::vector<double> frame_times;
  const LiveStats stats = runLiveLoop(
      *device,
      [&](const LiveFrame& f, int) {
        frame_times.push_back(f.image.t);
        time.sleepFor(kProcessS);
      },
      LiveLoopOptions{}, time);
  EXPECT_EQ(stats.stop_reason, "end of stream");
  EXPECT_EQ(stats.captured, kFrames);
  EXPECT_EQ(stats.processed, kFrames);
  EXPECT_EQ(stats.dropped, 0);
  // Released at the recorded rate: the last frame at 149 periods, done 5 ms later.
  EXPECT_NEAR(stats.wall_s * 1e3, (kFrames - 1) * kPeriodMs + kProcessS * 1e3, kTimeToleranceMs);
  const auto [median, p95] = medianP95(stats.latency_ms);
  EXPECT_NEAR(median, kProcessS * 1e3, kTimeToleranceMs);
  EXPECT_NEAR(p95, kProcessS * 1e3, kTimeToleranceMs);
  EXPECT_NEAR(medianP95(stats.wait_ms).second, 0.0, kTimeToleranceMs);
  // Recorded timestamps pass through unchanged, in order.
  ASSERT_EQ(frame_times.size(), std::size_t(kFrames));
  EXPECT_DOUBLE_EQ(frame_times.front(), 100.0);
  EXPECT_TRUE(std::is_sorted(frame_times.begin(), frame_times.end()));
}

TEST(LiveLoop, OverloadDropsFramesInsteadOfBuildingLatency) {
  // Each of the 2 repetitions costs 41.1 ms: 82.2 ms = 2.466 periods per processed frame. A
  // processing run that starts at 82.2 k ms takes the newest frame released by then (one
  // released before is dropped); no end falls on a release (nearest 67 us apart), so the order
  // is never the scheduler's. Runs start at 0, 82.2, ..., 4932 ms (k = 0..60; frame 147), then
  // 5014.2 ms takes frame 149 (148 replaced): 62 processed, 88 dropped. A queue instead would
  // process all 150, the last done at 12.33 s: 7.4 s after its release.
  constexpr int kFrames = 150;
  constexpr double kRepetitionS = 0.0411;
  constexpr int kProcessed = 62;
  SimulatedLiveTime time;
  auto device =
      openReplay(std::make_unique<SyntheticSource>(kFrames), "replay:synthetic", {}, time);
  LiveLoopOptions options;
  options.overload = 2;
  int calls = 0;
  std::vector<std::int64_t> sequences;
  const LiveStats stats = runLiveLoop(
      *device,
      [&](const LiveFrame& f, int repetition) {
        ++calls;
        if (repetition == 0) sequences.push_back(f.sequence);
        time.sleepFor(kRepetitionS);
      },
      options, time);
  EXPECT_EQ(stats.captured, kFrames);
  EXPECT_EQ(stats.processed, kProcessed);
  EXPECT_EQ(stats.dropped, kFrames - kProcessed);
  EXPECT_EQ(calls, 2 * stats.processed);
  ASSERT_EQ(sequences.size(), std::size_t(kProcessed));
  EXPECT_EQ(sequences[1], 2);  // 82.2 ms: frames 1 (33.3 ms) and 2 (66.7 ms) arrived, 1 dropped
  EXPECT_EQ(sequences[kProcessed - 2], 147);
  EXPECT_EQ(sequences.back(), 149);
  // Latency = processing (82.2 ms) + the wait since the frame's release (< 1 period, as a newer
  // frame would have replaced it), for the later frames as for the first: no growth. The last
  // frame has no successor: released at 4966.7 ms, taken at 5014.2, done at 5096.4 ms.
  ASSERT_EQ(stats.latency_ms.size(), std::size_t(kProcessed));
  for (int i = 0; i + 1 < kProcessed; ++i) {
    EXPECT_GE(stats.latency_ms[i], 2e3 * kRepetitionS - kTimeToleranceMs) << i;
    EXPECT_LT(stats.latency_ms[i], 2e3 * kRepetitionS + kPeriodMs) << i;
  }
  EXPECT_NEAR(stats.latency_ms.back(), 5096.4 - 149 * kPeriodMs, kTimeToleranceMs);
  EXPECT_NEAR(stats.wall_s * 1e3, 5096.4, kTimeToleranceMs);
}

TEST(LiveLoop, DurationStopsAnEndlessStream) {
  // 1 s of a 10 000-frame stream with instant processing: frames 0..29 (frame 30 is released
  // at the deadline, after the run), none dropped.
  SimulatedLiveTime time;
  auto device = openReplay(std::make_unique<SyntheticSource>(10000), "replay:synthetic", {}, time);
  LiveLoopOptions options;
  options.duration = 1.0;
  const LiveStats stats = runLiveLoop(
      *device, [](const LiveFrame&, int) {}, options, time);
  EXPECT_EQ(stats.stop_reason, "duration");
  EXPECT_EQ(stats.captured, 30);
  EXPECT_EQ(stats.processed, 30);
  EXPECT_EQ(stats.dropped, 0);
  EXPECT_NEAR(stats.wall_s * 1e3, 1000.0, kTimeToleranceMs);
}

TEST(LiveLoop, DeviceWithoutFramesFailsAfterTheGrabTimeout) {
  SimulatedLiveTime time;
  SilentDevice device(time);
  LiveLoopOptions options;
  options.grab_timeout = 0.3;
  try {
    runLiveLoop(
        device, [](const LiveFrame&, int) {}, options, time);
    FAIL() << "expected DeviceError";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("silent: no frame for"), std::string::npos) << e.what();
  }
  // Three 0.1 s grab slices.
  EXPECT_NEAR(msSinceEpoch(time), 300.0, kTimeToleranceMs);
}

TEST(LiveLoop, ARecordedGapLongerThanTheGrabTimeoutIsNoFailure) {
  // Two frames 1 s apart replayed with grab_timeout 0.3 s: the replay waits for the second.
  class GapSource : public SyntheticSource {
   public:
    GapSource() : SyntheticSource(2) {}
    bool next(DepthImage* image) override {
      if (!SyntheticSource::next(image)) return false;
      image->t = 100.0 + (calls_++ == 0 ? 0.0 : 1.0);
      return true;
    }

   private:
    int calls_ = 0;
  };
  SimulatedLiveTime time;
  auto device = openReplay(std::make_unique<GapSource>(), "replay:gap", {}, time);
  LiveLoopOptions options;
  options.grab_timeout = 0.3;
  const LiveStats stats = runLiveLoop(
      *device, [](const LiveFrame&, int) {}, options, time);
  EXPECT_EQ(stats.processed, 2);
  EXPECT_NEAR(stats.wall_s * 1e3, 1000.0, kTimeToleranceMs);
}

TEST(LiveLoop, ProcessingErrorsPropagateAndStopTheGrabber) {
  auto device = openReplay(std::make_unique<SyntheticSource>(10000), "replay:synthetic");
  EXPECT_THROW(runLiveLoop(
                   *device, [](const LiveFrame&, int) { throw std::runtime_error("boom"); },
                   LiveLoopOptions{}),
               std::runtime_error);
}

TEST(LiveLoop, RejectsInvalidOptions) {
  auto device = openReplay(std::make_unique<SyntheticSource>(1), "replay:synthetic");
  LiveLoopOptions options;
  options.overload = 0;
  std::string why;
  EXPECT_FALSE(options.isValid(&why));
  EXPECT_NE(why.find("overload"), std::string::npos);
  EXPECT_THROW(runLiveLoop(
                   *device, [](const LiveFrame&, int) {}, options),
               std::invalid_argument);
  ReplayDeviceOptions replay;
  replay.speed = 0.0;
  EXPECT_FALSE(replay.isValid(&why));
  EXPECT_THROW(openReplay(std::make_unique<SyntheticSource>(1), "x", replay),
               std::invalid_argument);
}

TEST(LiveDevices, MissingV4l2NodeIsAOneLineError) {
  core::PinholeCamera camera;
  try {
    openV4l2("/dev/racer-no-such-video", camera);
    FAIL() << "expected DeviceError";
  } catch (const DeviceError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("v4l2:/dev/racer-no-such-video: cannot open"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos);
  }
}

TEST(LiveDevices, NonVideoNodeIsRejected) {
  core::PinholeCamera camera;
  try {
    openV4l2("/dev/null", camera);
    FAIL() << "expected DeviceError";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("not a V4L2 device"), std::string::npos) << e.what();
  }
}

TEST(LiveDevices, MissingOpenNI2DeviceIsAOneLineError) {
  core::PinholeCamera camera;
  try {
    openOpenNI2("racer-no-such-device", camera);
    FAIL() << "expected DeviceError";
  } catch (const DeviceError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("openni2:racer-no-such-device: ", 0), 0u) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos);
  }
}

TEST(LiveStatsHelpers, MedianAndP95) {
  EXPECT_EQ(medianP95({}).first, 0.0);
  const auto [m, p] =
      medianP95({5, 1, 3, 2, 4, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20});
  EXPECT_DOUBLE_EQ(m, 10.5);
  EXPECT_DOUBLE_EQ(p, 19.0);  // nearest rank ceil(0.95 * 20) = 19
}

}  // namespace
}  // namespace racer::datasets
