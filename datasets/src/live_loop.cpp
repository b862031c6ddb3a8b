// Real-time loop of `racer live`: grabber thread -> single-slot mailbox -> processing thread
// (see live.h), its time bases (wall clock, simulated), device specs and the replay device.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <thread>

#include "racer/datasets/live.h"

namespace racer::datasets {
namespace {

double msBetween(LiveClock::time_point a, LiveClock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

LiveClock::duration toDuration(double seconds) {
  return std::chrono::duration_cast<LiveClock::duration>(std::chrono::duration<double>(seconds));
}

class WallLiveTime : public LiveTime {
 public:
  LiveClock::time_point now() const override { return LiveClock::now(); }
  void sleepUntil(LiveClock::time_point t) override { std::this_thread::sleep_until(t); }
};

/// A recorded DepthSource released on a time base at its recorded rate.
class ReplayDevice : public LiveDevice {
 public:
  ReplayDevice(std::unique_ptr<DepthSource> source, std::string name, ReplayDeviceOptions options,
               LiveTime& time)
      : source_(std::move(source)), name_(std::move(name)), options_(options), time_(time) {}

  Grab grab(double timeout_s, DepthImage* image) override {
    if (!have_pending_) {
      if (!source_->next(&pending_)) return Grab::kEnd;
      have_pending_ = true;
      if (!started_) {
        started_ = true;
        t0_ = pending_.t;
        start_ = time_.now();
      }
    }
    const auto release = start_ + toDuration(std::max(0.0, (pending_.t - t0_) / options_.speed));
    const auto give_up = time_.now() + toDuration(timeout_s);
    if (release > give_up) {
      time_.sleepUntil(give_up);
      return Grab::kTimeout;
    }
    time_.sleepUntil(release);
    *image = std::move(pending_);
    have_pending_ = false;
    return Grab::kFrame;
  }
  const core::PinholeCamera& camera() const override { return source_->camera(); }
  std::string name() const override { return name_; }
  bool scheduled() const override { return true; }  // a recorded gap is not a failure

 private:
  std::unique_ptr<DepthSource> source_;
  std::string name_;
  ReplayDeviceOptions options_;
  LiveTime& time_;
  DepthImage pending_;
  bool have_pending_ = false;
  bool started_ = false;
  double t0_ = 0.0;
  LiveClock::time_point start_;
};

}  // namespace

void LiveTime::sleepFor(double seconds) { sleepUntil(now() + toDuration(seconds)); }

LiveTime& wallLiveTime() {
  static WallLiveTime time;
  return time;
}

LiveClock::time_point SimulatedLiveTime::now() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return now_;
}

void SimulatedLiveTime::sleepUntil(LiveClock::time_point t) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (t <= now_) return;
  Sleeper self{t};
  sleepers_.push_back(&self);
  ++blocked_;
  advanceIfAllBlocked();
  woken_.wait(lock, [&] { return self.woken; });
  sleepers_.erase(std::find(sleepers_.begin(), sleepers_.end(), &self));
}

void SimulatedLiveTime::enter() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++participants_;
}

void SimulatedLiveTime::leave() {
  std::lock_guard<std::mutex> lock(mutex_);
  --participants_;
  advanceIfAllBlocked();
}

void SimulatedLiveTime::blockIdle() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++blocked_;
  advanceIfAllBlocked();
}

void SimulatedLiveTime::unblockIdle() {
  std::lock_guard<std::mutex> lock(mutex_);
  --blocked_;
}

void SimulatedLiveTime::advanceIfAllBlocked() {
  if (blocked_ < participants_) return;
  const Sleeper* earliest = nullptr;
  for (const Sleeper* s : sleepers_)
    if (!s->woken && (!earliest || s->wake < earliest->wake)) earliest = s;
  if (!earliest) return;  // every participant idle: nothing can move time
  now_ = std::max(now_, earliest->wake);
  // The woken count as running from here, before they are scheduled, so that no other thread
  // blocking meanwhile moves time past them.
  for (Sleeper* s : sleepers_) {
    if (!s->woken && s->wake <= now_) {
      s->woken = true;
      --blocked_;
    }
  }
  woken_.notify_all();
}

DeviceSpec parseDeviceSpec(const std::string& text) {
  const std::size_t colon = text.find(':');
  const std::string kind = text.substr(0, colon);
  const std::string address = colon == std::string::npos ? "" : text.substr(colon + 1);
  DeviceSpec spec;
  spec.address = address;
  if (kind == "openni2") {
    spec.kind = DeviceSpec::Kind::kOpenNI2;
  } else if (kind == "v4l2") {
    spec.kind = DeviceSpec::Kind::kV4l2;
    if (address.empty())
      throw std::invalid_argument("--device v4l2: needs a device node, e.g. v4l2:/dev/video0");
  } else if (kind == "replay") {
    spec.kind = DeviceSpec::Kind::kReplay;
    if (address.empty())
      throw std::invalid_argument("--device replay: needs a dataset directory, replay:DIR");
  } else {
    throw std::invalid_argument("--device '" + text +
                                "': expected openni2[:URI], v4l2:/dev/videoN or replay:DATASET");
  }
  return spec;
}

bool ReplayDeviceOptions::isValid(std::string* why) const {
  if (!(speed > 0.0) || !std::isfinite(speed)) {
    if (why) *why = "speed: must be positive";
    return false;
  }
  return true;
}

std::unique_ptr<LiveDevice> openReplay(std::unique_ptr<DepthSource> source, const std::string& name,
                                       ReplayDeviceOptions options, LiveTime& time) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("ReplayDeviceOptions: " + why);
  if (!source) throw std::invalid_argument("openReplay: no source");
  return std::make_unique<ReplayDevice>(std::move(source), name, options, time);
}

void LatestFrameMailbox::wakeIdleTaker() {
  if (!taker_idle_) return;
  taker_idle_ = false;
  time_.unblockIdle();
}

bool LatestFrameMailbox::put(LiveFrame frame) {
  bool replaced = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    replaced = slot_.has_value();
    slot_ = std::move(frame);
    wakeIdleTaker();
  }
  ready_.notify_one();
  return replaced;
}

bool LatestFrameMailbox::take(LiveFrame* frame) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (!slot_ && !closed_) {
    taker_idle_ = true;
    time_.blockIdle();
  }
  ready_.wait(lock, [&] { return slot_.has_value() || closed_; });
  if (!slot_) return false;
  *frame = std::move(*slot_);
  slot_.reset();
  return true;
}

void LatestFrameMailbox::close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
    wakeIdleTaker();
  }
  ready_.notify_all();
}

bool LatestFrameMailbox::discard() {
  std::lock_guard<std::mutex> lock(mutex_);
  const bool had = slot_.has_value();
  slot_.reset();
  return had;
}

bool LiveLoopOptions::isValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!(duration >= 0.0) || !std::isfinite(duration)) return fail("duration: must be >= 0 s");
  if (overload < 1) return fail("overload: must be >= 1");
  if (!(grab_timeout > 0.0) || !std::isfinite(grab_timeout))
    return fail("grab_timeout: must be positive");
  return true;
}

LiveStats runLiveLoop(LiveDevice& device, const LiveProcess& process,
                      const LiveLoopOptions& options, LiveTime& time) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("LiveLoopOptions: " + why);
  LatestFrameMailbox mailbox(time);
  std::atomic<bool> stop{false};
  std::atomic<std::int64_t> captured{0}, replaced{0};
  std::exception_ptr grab_error;
  bool stream_ended = false;

  const LiveClock::time_point start = time.now();
  const LiveClock::time_point deadline =
      options.duration > 0.0 ? start + toDuration(options.duration) : LiveClock::time_point::max();
  // Short grab slices keep the grabber responsive to stop; grab_timeout is their sum.
  const double slice = std::min(0.1, options.grab_timeout);

  time.enter();  // the grabber takes part in the time base from before it starts
  std::thread grabber([&] {
    try {
      std::int64_t sequence = 0;
      double waited = 0.0;
      while (!stop.load()) {
        LiveFrame frame;
        const LiveDevice::Grab got = device.grab(slice, &frame.image);
        if (got == LiveDevice::Grab::kEnd) {
          stream_ended = true;
          break;
        }
        if (got == LiveDevice::Grab::kTimeout) {
          waited += slice;
          if (!device.scheduled() && waited >= options.grab_timeout - 1e-9)
            throw DeviceError(device.name() + ": no frame for " +
                              std::to_string(options.grab_timeout) + " s");
          continue;
        }
        waited = 0.0;
        frame.captured = time.now();
        if (frame.captured >= deadline) break;  // not counted: after the run
        frame.sequence = sequence++;
        captured.fetch_add(1);
        if (mailbox.put(std::move(frame))) replaced.fetch_add(1);
      }
    } catch (...) {
      grab_error = std::current_exception();
    }
    mailbox.close();
    time.leave();
  });

  LiveStats stats;
  std::int64_t left_at_stop = 0;
  std::exception_ptr process_error;
  try {
    LiveFrame frame;
    while (mailbox.take(&frame)) {
      const LiveClock::time_point begin = time.now();
      if (begin >= deadline) {
        ++left_at_stop;
        break;
      }
      for (int k = 0; k < options.overload; ++k) process(frame, k);
      const LiveClock::time_point end = time.now();
      ++stats.processed;
      stats.latency_ms.push_back(msBetween(frame.captured, end));
      stats.wait_ms.push_back(msBetween(frame.captured, begin));
      stats.process_ms.push_back(msBetween(begin, end));
      if (end >= deadline) break;
    }
  } catch (...) {
    process_error = std::current_exception();
  }
  stop.store(true);
  mailbox.close();
  time.blockIdle();  // the grabber may still sleep on the time base until its grab slice ends
  grabber.join();
  time.unblockIdle();
  if (mailbox.discard()) ++left_at_stop;
  if (process_error) std::rethrow_exception(process_error);
  if (grab_error) std::rethrow_exception(grab_error);

  stats.captured = captured.load();
  stats.dropped = replaced.load() + left_at_stop;
  stats.driver_drops = device.driverDrops();
  stats.wall_s = std::chrono::duration<double>(time.now() - start).count();
  stats.stop_reason = stream_ended ? "end of stream" : "duration";
  return stats;
}

std::pair<double, double> medianP95(std::vector<double> values) {
  if (values.empty()) return {0.0, 0.0};
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  const double median = n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
  const std::size_t rank = static_cast<std::size_t>(std::ceil(0.95 * double(n)));
  return {median, values[std::max<std::size_t>(rank, 1) - 1]};
}

}  // namespace racer::datasets
