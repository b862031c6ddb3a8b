#pragma once
// Live depth cameras and the real-time loop (docs/ARCHITECTURE.md "racer live"): a device (OpenNI2,
// V4L2 Z16 such as a RealSense D4xx over UVC, or a recorded dataset replayed at its recorded rate
// on the wall clock), an odometry source, and a loop that drops frames instead of queueing latency:
// a grabber thread keeps only the newest frame (single-slot mailbox) and the processing thread
// always takes the newest; every frame replaced before it was processed is counted as dropped.

#include <Eigen/Geometry>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "racer/datasets/dataset.h"

namespace racer::datasets {

/// A device that cannot be opened or stopped delivering frames; one line naming the device
/// ("v4l2:/dev/video3: cannot open (No such file or directory)").
class DeviceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A depth stream. grab() blocks until the next frame, the timeout or the end of the stream.
class LiveDevice {
 public:
  enum class Grab { kFrame, kTimeout, kEnd };
  virtual ~LiveDevice() = default;
  /// Waits up to timeout_s (s) for the next frame (CV_32FC1 metres, camera size). Throws
  /// DeviceError when the device fails.
  virtual Grab grab(double timeout_s, DepthImage* image) = 0;
  /// Intrinsics, range and extrinsics the frames are taken with.
  virtual const core::PinholeCamera& camera() const = 0;
  /// "openni2:...", "v4l2:/dev/video0", "replay:DIR".
  virtual std::string name() const = 0;
  /// Frames the driver reported lost before they reached us (V4L2 sequence gaps; 0 if unknown).
  virtual std::int64_t driverDrops() const { return 0; }
  /// True when timeouts are waits for a known release time (replay), never a device failure.
  virtual bool scheduled() const { return false; }
};

/// `--device` values: openni2[:URI] (no URI: the first device), v4l2:/dev/videoN, replay:DIR.
struct DeviceSpec {
  enum class Kind { kOpenNI2, kV4l2, kReplay };
  Kind kind = Kind::kOpenNI2;
  std::string address;  ///< URI, device path or dataset directory ("" for any OpenNI2 device)
};
/// Throws std::invalid_argument (one line) for an unknown kind or a missing address.
DeviceSpec parseDeviceSpec(const std::string& text);

/// OpenNI2 depth (PIXEL_FORMAT_DEPTH_1_MM or _100_UM) in the camera file's width x height
/// (the device must offer that mode); intrinsics, range and extrinsics come from the camera
/// file. Throws DeviceError when OpenNI2 finds no device, the URI cannot be opened or the mode
/// is not offered.
std::unique_ptr<LiveDevice> openOpenNI2(const std::string& uri, const core::PinholeCamera& camera);

struct V4l2Options {
  int buffers = 4;         ///< mmap buffers requested (the driver may grant more or fewer)
  double frame_rate = 30;  ///< Hz asked with VIDIOC_S_PARM (0: leave the driver's default)
  bool isValid(std::string* why) const;
};
/// V4L2 capture with pixel format Z16 (16-bit depth in camera.depth_scale units per metre,
/// 1000 = mm for RealSense) at the camera file's size, mmap streaming. Throws DeviceError when
/// the node cannot be opened, is not a streaming capture device or refuses Z16 at that size.
std::unique_ptr<LiveDevice> openV4l2(const std::string& path, const core::PinholeCamera& camera,
                                     V4l2Options options = {});

using LiveClock = std::chrono::steady_clock;

/// Time base of the live loop and of the replay device: the wall clock in flight
/// (wallLiveTime()); tests pass a SimulatedLiveTime, so that the loop's dropping and latency
/// logic runs deterministically, without sleeps.
class LiveTime {
 public:
  virtual ~LiveTime() = default;
  virtual LiveClock::time_point now() const = 0;
  /// Blocks the calling thread until now() >= t.
  virtual void sleepUntil(LiveClock::time_point t) = 0;
  void sleepFor(double seconds);
  /// For a simulated time base (no-ops on the wall clock): a thread joins (enter) or leaves the
  /// threads whose progress time waits for, or is about to block (blockIdle) on something other
  /// than time (a frame, a thread's end) until unblockIdle. The waker calls unblockIdle on the
  /// waiter's behalf, before it can block itself (LatestFrameMailbox::put).
  virtual void enter() {}
  virtual void leave() {}
  virtual void blockIdle() {}
  virtual void unblockIdle() {}
};
/// The process's steady clock and std::this_thread::sleep_until.
LiveTime& wallLiveTime();

/// Discrete-event time shared by the threads of one live loop: time stands still while any
/// participating thread runs, and jumps to the earliest wake-up once every participant is
/// blocked (asleep in sleepUntil, or idle: waiting for a frame or a thread's end). Starts with
/// one participant (the thread that runs the loop; runLiveLoop enters its grabber thread) at
/// LiveClock's epoch. "Work" on a participant is a sleepFor of its duration. A wait that
/// nothing can end (every participant idle) blocks for ever, as it would on the wall clock.
class SimulatedLiveTime : public LiveTime {
 public:
  LiveClock::time_point now() const override;
  void sleepUntil(LiveClock::time_point t) override;
  void enter() override;
  void leave() override;
  void blockIdle() override;
  void unblockIdle() override;

 private:
  struct Sleeper {
    LiveClock::time_point wake;
    bool woken = false;
  };
  void advanceIfAllBlocked();  // with mutex_ held

  mutable std::mutex mutex_;
  std::condition_variable woken_;
  LiveClock::time_point now_{};
  int participants_ = 1;
  int blocked_ = 0;
  std::vector<Sleeper*> sleepers_;
};

struct ReplayDeviceOptions {
  /// Playback speed: 1 = the recorded rate; frame k is released at
  /// start + (t_k - t_0) / speed on the wall clock.
  double speed = 1.0;
  bool isValid(std::string* why) const;
};
/// A recorded source released at its recorded rate on `time` (the wall clock unless given).
/// Frames are decoded before their release time (as a driver delivers finished frames). Frames
/// keep their recorded timestamps, so odometry from the recording lines up.
std::unique_ptr<LiveDevice> openReplay(std::unique_ptr<DepthSource> source, const std::string& name,
                                       ReplayDeviceOptions options = {},
                                       LiveTime& time = wallLiveTime());

/// Pose of the body in the world for a frame time. Replay: the dataset's poses; devices: a
/// constant pose (no odometry on this machine; plug a VIO / mocap source in here).
class OdometrySource {
 public:
  virtual ~OdometrySource() = default;
  /// nullopt when no pose is known at t (the frame is then not processed).
  virtual std::optional<Eigen::Isometry3d> poseAt(double t) const = 0;
  /// The pose at the start of the run, when known before the first frame (the global
  /// reference is then planned before the stream starts, not on its first frame).
  virtual std::optional<StampedPose> start() const { return std::nullopt; }
};

class ConstantOdometry : public OdometrySource {
 public:
  explicit ConstantOdometry(const Eigen::Isometry3d& world_T_body = Eigen::Isometry3d::Identity())
      : pose_(world_T_body) {}
  std::optional<Eigen::Isometry3d> poseAt(double) const override { return pose_; }

 private:
  Eigen::Isometry3d pose_;
};

class PoseHistoryOdometry : public OdometrySource {
 public:
  /// max_gap (s): poses farther apart around t are not interpolated (PoseHistory::at).
  PoseHistoryOdometry(PoseHistory poses, double max_gap)
      : poses_(std::move(poses)), gap_(max_gap) {}
  std::optional<Eigen::Isometry3d> poseAt(double t) const override { return poses_.at(t, gap_); }
  std::optional<StampedPose> start() const override {
    if (poses_.empty()) return std::nullopt;
    return poses_.poses().front();
  }

 private:
  PoseHistory poses_;
  double gap_;
};

/// One captured frame with the time (of the loop's time base) it arrived from the device.
struct LiveFrame {
  DepthImage image;
  LiveClock::time_point captured{};
  std::int64_t sequence = 0;  ///< 0, 1, ... in capture order
};

/// Single-slot mailbox between the grabber and the processing thread: put() replaces a frame
/// that was not taken yet (the caller counts it as dropped), take() waits for a frame (idle on
/// `time` while it waits).
class LatestFrameMailbox {
 public:
  explicit LatestFrameMailbox(LiveTime& time = wallLiveTime()) : time_(time) {}
  /// Stores the frame; returns true when it replaced one that was never taken.
  bool put(LiveFrame frame);
  /// Waits for a frame or close(); false when closed and empty.
  bool take(LiveFrame* frame);
  /// Wakes take(); frames still inside are returned first.
  void close();
  /// Discards a frame not yet taken; true when there was one.
  bool discard();

 private:
  void wakeIdleTaker();  // with mutex_ held

  LiveTime& time_;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::optional<LiveFrame> slot_;
  bool closed_ = false;
  bool taker_idle_ = false;  // a take() is waiting and counted idle on time_
};

struct LiveLoopOptions {
  double duration = 0.0;      ///< s of the loop's time; 0 = until the device ends (replay)
  int overload = 1;           ///< testing aid: each frame's processing runs this many times
  double grab_timeout = 2.0;  ///< s without a frame = device failure (not for scheduled())
  bool isValid(std::string* why) const;
};

struct LiveStats {
  std::int64_t captured = 0;   ///< frames the grabber received
  std::int64_t processed = 0;  ///< frames processed (captured = processed + dropped)
  std::int64_t dropped = 0;    ///< replaced in the mailbox, or left there at the stop
  std::int64_t driver_drops = 0;
  std::vector<double> latency_ms;  ///< capture -> processing done, per processed frame
  std::vector<double> wait_ms;     ///< capture -> processing start, per processed frame
  std::vector<double> process_ms;  ///< processing (all overload repetitions), per frame
  double wall_s = 0.0;             ///< loop run time
  std::string stop_reason;         ///< "end of stream", "duration"
  double dropRate() const { return captured > 0 ? double(dropped) / double(captured) : 0.0; }
};

/// Processes `frame` for repetition 0..overload-1 (repetitions > 0 only add cost).
using LiveProcess = std::function<void(const LiveFrame& frame, int repetition)>;

/// Runs the grabber thread and processes on the calling thread until the device ends or
/// options.duration passed on `time` (the wall clock unless given; a replay device must run on
/// the same time base). Throws DeviceError from the device (after stopping the grabber),
/// std::invalid_argument for invalid options; exceptions from `process` propagate likewise.
LiveStats runLiveLoop(LiveDevice& device, const LiveProcess& process,
                      const LiveLoopOptions& options, LiveTime& time = wallLiveTime());

/// Median and 95th percentile (nearest rank) of values; {0, 0} when empty.
std::pair<double, double> medianP95(std::vector<double> values);

}  // namespace racer::datasets
