// Real-time loop of `racer live`: mailbox semantics, a replayed 30 Hz stream kept in real time,
// 2x overload dropping frames instead of queueing latency, device failures as one-line errors.
// These run on the wall clock, so bounds are generous and justified against a loaded CI machine.
#include "racer/datasets/live.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

namespace racer::datasets {
namespace {

constexpr double kRate = 30.0;  // Hz, the camera rate of the pipeline
constexpr double kPeriodMs = 1000.0 / kRate;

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
  Grab grab(double timeout_s, DepthImage*) override {
    std::this_thread::sleep_for(std::chrono::duration<double>(timeout_s));
    return Grab::kTimeout;
  }
  const core::PinholeCamera& camera() const override { return camera_; }
  std::string name() const override { return "silent"; }

 private:
  core::PinholeCamera camera_;
};

void sleepMs(double ms) {
  std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(ms));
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
  LatestFrameMailbox box;
  std::thread producer([&] {
    sleepMs(50);
    box.put(frame(7));
  });
  LiveFrame got;
  ASSERT_TRUE(box.take(&got));
  EXPECT_EQ(got.sequence, 7);
  producer.join();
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
  // 150 frames = 5 s. Processing sleeps 5 ms, far below the 33 ms period: a frame is dropped
  // only if the processing thread stalls by more than ~28 ms. Allow 2 % (3 frames) for
  // scheduler stalls on a loaded 2-core CI machine; a quiet machine drops none.
  constexpr int kFrames = 150;
  constexpr double kMaxDropShare = 0.02;
  constexpr double kProcessMs = 5.0;
  auto device = openReplay(std::make_unique<SyntheticSource>(kFrames), "replay:synthetic");
  std::vector<double> frame_times;
  const LiveStats stats = runLiveLoop(
      *device,
      [&](const LiveFrame& f, int) {
        frame_times.push_back(f.image.t);
        sleepMs(kProcessMs);
      },
      LiveLoopOptions{});
  EXPECT_EQ(stats.stop_reason, "end of stream");
  EXPECT_EQ(stats.captured, kFrames);
  EXPECT_EQ(stats.captured, stats.processed + stats.dropped);
  EXPECT_LE(stats.dropRate(), kMaxDropShare);
  // Released at the recorded rate: 149 periods = 4.97 s; +0.5 s for start-up and stalls.
  EXPECT_GE(stats.wall_s, (kFrames - 1) / kRate - 0.05);
  EXPECT_LE(stats.wall_s, (kFrames - 1) / kRate + 0.5);
  // Latency = wait + 5 ms processing; the median is unaffected by rare stalls: < 1 period.
  EXPECT_LT(medianP95(stats.latency_ms).first, kPeriodMs);
  // Recorded timestamps pass through unchanged, in order.
  ASSERT_FALSE(frame_times.empty());
  EXPECT_DOUBLE_EQ(frame_times.front(), 100.0);
  EXPECT_TRUE(std::is_sorted(frame_times.begin(), frame_times.end()));
}

TEST(LiveLoop, TwiceOverloadedDropsFramesInsteadOfBuildingLatency) {
  // Each repetition costs one frame period; overload 2 makes processing take 2 periods, so
  // about every other frame must be dropped (0.5). A queue instead would hold 75 frames after
  // 5 s: 2.5 s of latency. Bounds: drop share in [0.35, 0.65]; p95 latency below
  // process (2 periods) + wait (at most 1 period) + 100 ms for stalls = 200 ms.
  constexpr int kFrames = 150;
  auto device = openReplay(std::make_unique<SyntheticSource>(kFrames), "replay:synthetic");
  LiveLoopOptions options;
  options.overload = 2;
  int calls = 0;
  const LiveStats stats = runLiveLoop(
      *device,
      [&](const LiveFrame&, int) {
        ++calls;
        sleepMs(kPeriodMs);
      },
      options);
  EXPECT_EQ(stats.captured, kFrames);
  EXPECT_EQ(stats.captured, stats.processed + stats.dropped);
  EXPECT_EQ(calls, 2 * stats.processed);
  EXPECT_GE(stats.dropRate(), 0.35);
  EXPECT_LE(stats.dropRate(), 0.65);
  const auto [median, p95] = medianP95(stats.latency_ms);
  EXPECT_GE(median, 2 * kPeriodMs);  // processing alone takes 2 periods
  EXPECT_LT(p95, 3 * kPeriodMs + 100.0);
  // No growth: the last frames wait no longer than the first ones (+ 1 period for stalls).
  const std::size_t n = stats.latency_ms.size();
  ASSERT_GE(n, 20u);
  double first = 0, last = 0;
  for (std::size_t i = 0; i < 10; ++i) first += stats.latency_ms[i] / 10;
  for (std::size_t i = n - 10; i < n; ++i) last += stats.latency_ms[i] / 10;
  EXPECT_LT(last, first + kPeriodMs);
}

TEST(LiveLoop, DurationStopsAnEndlessStream) {
  // 1 s of a 10 000-frame stream: ~30 frames captured; +-6 for start-up and stalls.
  auto device = openReplay(std::make_unique<SyntheticSource>(10000), "replay:synthetic");
  LiveLoopOptions options;
  options.duration = 1.0;
  const LiveStats stats = runLiveLoop(
      *device, [](const LiveFrame&, int) {}, options);
  EXPECT_EQ(stats.stop_reason, "duration");
  EXPECT_NEAR(stats.captured, 30, 6);
  EXPECT_EQ(stats.captured, stats.processed + stats.dropped);
  EXPECT_NEAR(stats.wall_s, 1.0, 0.3);
}

TEST(LiveLoop, DeviceWithoutFramesFailsAfterTheGrabTimeout) {
  SilentDevice device;
  LiveLoopOptions options;
  options.grab_timeout = 0.3;
  const auto start = std::chrono::steady_clock::now();
  try {
    runLiveLoop(
        device, [](const LiveFrame&, int) {}, options);
    FAIL() << "expected DeviceError";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("silent: no frame for"), std::string::npos) << e.what();
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_LT(s, 2.0);  // 0.3 s + one 0.1 s grab slice, with room for a slow machine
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
  auto device = openReplay(std::make_unique<GapSource>(), "replay:gap");
  LiveLoopOptions options;
  options.grab_timeout = 0.3;
  const LiveStats stats = runLiveLoop(
      *device, [](const LiveFrame&, int) {}, options);
  EXPECT_EQ(stats.processed, 2);
  EXPECT_NEAR(stats.wall_s, 1.0, 0.3);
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
