// OpenNI2 depth (PrimeSense / Orbbec / Kinect-class devices) through Debian's libopenni2.
#include "racer/datasets/live.h"

#ifdef RACER_HAVE_OPENNI2
#include <OpenNI.h>

#include <cmath>
#include <cstring>
#include <mutex>

namespace racer::datasets {
namespace {

// OpenNI::initialize is process-wide. It is done once and never undone: OpenNI::shutdown()
// unloads the driver plugins, which leak their state (LeakSanitizer then reports it against
// unloaded modules that no suppression can name); the OS releases it at exit instead.
std::mutex g_openni_mutex;
bool g_openni_ready = false;

class OpenNI2Device : public LiveDevice {
 public:
  OpenNI2Device(const std::string& uri, const core::PinholeCamera& camera)
      : name_("openni2:" + uri), camera_(camera) {
    {
      std::lock_guard<std::mutex> lock(g_openni_mutex);
      if (!g_openni_ready && openni::OpenNI::initialize() != openni::STATUS_OK)
        throw DeviceError(name_ + ": OpenNI2 initialisation failed (" + lastError() + ")");
      g_openni_ready = true;
    }
    if (device_.open(uri.empty() ? openni::ANY_DEVICE : uri.c_str()) != openni::STATUS_OK)
      fail(uri.empty() ? "no device found (" + lastError() + ")"
                       : "cannot open device (" + lastError() + ")");
    if (stream_.create(device_, openni::SENSOR_DEPTH) != openni::STATUS_OK)
      fail("device has no depth sensor (" + lastError() + ")");
    // A mode at the camera file's size with a metric pixel format; prefer 30 fps.
    const openni::SensorInfo& info = stream_.getSensorInfo();
    const openni::Array<openni::VideoMode>& modes = info.getSupportedVideoModes();
    int best = -1;
    for (int i = 0; i < modes.getSize(); ++i) {
      const openni::VideoMode& m = modes[i];
      const bool metric = m.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_1_MM ||
                          m.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_100_UM;
      if (!metric || m.getResolutionX() != camera.width || m.getResolutionY() != camera.height)
        continue;
      if (best < 0 || std::abs(m.getFps() - 30) < std::abs(modes[best].getFps() - 30)) best = i;
    }
    if (best < 0)
      fail("no depth mode " + std::to_string(camera.width) + "x" + std::to_string(camera.height) +
           " in 1 mm or 100 um units");
    if (stream_.setVideoMode(modes[best]) != openni::STATUS_OK)
      fail("cannot set depth mode (" + lastError() + ")");
    units_per_metre_ =
        modes[best].getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_1_MM ? 1000.0 : 10000.0;
    stream_.setMirroringEnabled(false);  // the pinhole model expects the unmirrored image
    if (stream_.start() != openni::STATUS_OK) fail("cannot start depth (" + lastError() + ")");
    started_ = true;
  }

  ~OpenNI2Device() override { release(); }

  Grab grab(double timeout_s, DepthImage* image) override {
    openni::VideoStream* streams[] = {&stream_};
    int ready = -1;
    const int timeout_ms = std::max(1, static_cast<int>(std::lround(timeout_s * 1000)));
    if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, timeout_ms) != openni::STATUS_OK)
      return Grab::kTimeout;
    openni::VideoFrameRef frame;
    if (stream_.readFrame(&frame) != openni::STATUS_OK)
      throw DeviceError(name_ + ": readFrame failed (" + lastError() + ")");
    if (frame.getWidth() != camera_.width || frame.getHeight() != camera_.height ||
        frame.getData() == nullptr)
      return Grab::kTimeout;  // a frame of another size: not usable, wait for the next
    if (have_index_ && frame.getFrameIndex() > last_index_ + 1)
      driver_drops_ += frame.getFrameIndex() - last_index_ - 1;
    have_index_ = true;
    last_index_ = frame.getFrameIndex();
    image->depth_m = cv::Mat(camera_.height, camera_.width, CV_32FC1);  // fresh per frame
    const auto* base = static_cast<const std::uint8_t*>(frame.getData());
    const float scale = static_cast<float>(1.0 / units_per_metre_);
    for (int r = 0; r < camera_.height; ++r) {
      const std::uint8_t* src = base + static_cast<std::size_t>(r) * frame.getStrideInBytes();
      float* dst = image->depth_m.ptr<float>(r);
      for (int c = 0; c < camera_.width; ++c) {
        std::uint16_t v;
        std::memcpy(&v, src + 2 * c, 2);
        dst[c] = static_cast<float>(v) * scale;
      }
    }
    image->t = 1e-6 * static_cast<double>(frame.getTimestamp());  // device clock, us
    image->origin = name_ + " #" + std::to_string(frame.getFrameIndex());
    return Grab::kFrame;
  }

  const core::PinholeCamera& camera() const override { return camera_; }
  std::string name() const override { return name_; }
  std::int64_t driverDrops() const override { return driver_drops_; }

 private:
  static std::string lastError() {
    std::string e = openni::OpenNI::getExtendedError();
    for (char& c : e)
      if (c == '\n' || c == '\r') c = ' ';  // one-line errors
    while (!e.empty() && e.back() == ' ') e.pop_back();
    return e.empty() ? "no details" : e.substr(0, 160);
  }
  [[noreturn]] void fail(const std::string& what) {
    const std::string message = name_ + ": " + what;
    release();
    throw DeviceError(message);
  }
  void release() {
    if (started_) stream_.stop();
    started_ = false;
    if (stream_.isValid()) stream_.destroy();
    if (device_.isValid()) device_.close();
  }

  std::string name_;
  core::PinholeCamera camera_;
  openni::Device device_;
  openni::VideoStream stream_;
  bool started_ = false;
  double units_per_metre_ = 1000.0;
  bool have_index_ = false;
  int last_index_ = 0;
  std::int64_t driver_drops_ = 0;
};

}  // namespace

std::unique_ptr<LiveDevice> openOpenNI2(const std::string& uri, const core::PinholeCamera& camera) {
  return std::make_unique<OpenNI2Device>(uri, camera);
}

}  // namespace racer::datasets

#else  // built without libopenni2-dev

namespace racer::datasets {
std::unique_ptr<LiveDevice> openOpenNI2(const std::string& uri, const core::PinholeCamera&) {
  throw DeviceError("openni2:" + uri + ": this racer was built without OpenNI2 " +
                    "(install libopenni2-dev, see scripts/install_deps.sh)");
}
}  // namespace racer::datasets

#endif
