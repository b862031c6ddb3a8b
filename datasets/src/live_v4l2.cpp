// V4L2 Z16 depth capture (RealSense D4xx over UVC and other depth nodes) with plain ioctl calls:
// QUERYCAP, S_FMT Z16, S_PARM, REQBUFS/QUERYBUF + mmap, QBUF/DQBUF, STREAMON, select().
#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/select.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "racer/datasets/live.h"

namespace racer::datasets {
namespace {

int xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

std::string fourcc(std::uint32_t f) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>((f >> (8 * i)) & 0xff);
  return s;
}

class V4l2Device : public LiveDevice {
 public:
  V4l2Device(const std::string& path, const core::PinholeCamera& camera, const V4l2Options& opt)
      : path_(path), name_("v4l2:" + path), camera_(camera) {
    fd_ = ::open(path.c_str(), O_RDWR | O_NONBLOCK);
    if (fd_ < 0) fail("cannot open (" + std::string(std::strerror(errno)) + ")");
    v4l2_capability cap{};
    if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) fail("not a V4L2 device (VIDIOC_QUERYCAP failed)");
    const std::uint32_t caps =
        (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING))
      fail("not a streaming video capture node");

    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<std::uint32_t>(camera.width);
    fmt.fmt.pix.height = static_cast<std::uint32_t>(camera.height);
    fmt.fmt.pix.pixelformat = V4L2_PIX_FMT_Z16;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(fd_, VIDIOC_S_FMT, &fmt) < 0)
      fail("VIDIOC_S_FMT Z16 failed (" + std::string(std::strerror(errno)) + ")");
    // Drivers adjust instead of failing: check what was granted.
    if (fmt.fmt.pix.pixelformat != V4L2_PIX_FMT_Z16 ||
        fmt.fmt.pix.width != static_cast<std::uint32_t>(camera.width) ||
        fmt.fmt.pix.height != static_cast<std::uint32_t>(camera.height))
      fail("no Z16 at " + std::to_string(camera.width) + "x" + std::to_string(camera.height) +
           " (driver offers " + fourcc(fmt.fmt.pix.pixelformat) + " " +
           std::to_string(fmt.fmt.pix.width) + "x" + std::to_string(fmt.fmt.pix.height) + ")");
    bytes_per_line_ = std::max<std::uint32_t>(fmt.fmt.pix.bytesperline, 2 * fmt.fmt.pix.width);

    if (opt.frame_rate > 0) {
      v4l2_streamparm parm{};
      parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      parm.parm.capture.timeperframe.numerator = 1000;
      parm.parm.capture.timeperframe.denominator =
          static_cast<std::uint32_t>(std::lround(opt.frame_rate * 1000));
      xioctl(fd_, VIDIOC_S_PARM, &parm);  // optional: some drivers have a fixed rate
    }

    v4l2_requestbuffers req{};
    req.count = static_cast<std::uint32_t>(opt.buffers);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_REQBUFS, &req) < 0 || req.count < 2)
      fail("VIDIOC_REQBUFS mmap failed (" + std::string(std::strerror(errno)) + ")");
    for (std::uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      buf.index = i;
      if (xioctl(fd_, VIDIOC_QUERYBUF, &buf) < 0) fail("VIDIOC_QUERYBUF failed");
      void* p = mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, buf.m.offset);
      if (p == MAP_FAILED) fail("mmap failed (" + std::string(std::strerror(errno)) + ")");
      buffers_.push_back({p, buf.length});
      if (xioctl(fd_, VIDIOC_QBUF, &buf) < 0) fail("VIDIOC_QBUF failed");
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0)
      fail("VIDIOC_STREAMON failed (" + std::string(std::strerror(errno)) + ")");
    streaming_ = true;
  }

  ~V4l2Device() override { release(); }

  Grab grab(double timeout_s, DepthImage* image) override {
    fd_set fds;
    FD_ZERO(&fds);
    FD_SET(fd_, &fds);
    timeval tv{};
    tv.tv_sec = static_cast<long>(timeout_s);
    tv.tv_usec = static_cast<long>((timeout_s - std::floor(timeout_s)) * 1e6);
    const int r = select(fd_ + 1, &fds, nullptr, nullptr, &tv);
    if (r < 0 && errno == EINTR) return Grab::kTimeout;
    if (r < 0) throw DeviceError(name_ + ": select failed (" + std::strerror(errno) + ")");
    if (r == 0) return Grab::kTimeout;
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_DQBUF, &buf) < 0) {
      if (errno == EAGAIN) return Grab::kTimeout;
      throw DeviceError(name_ + ": VIDIOC_DQBUF failed (" + std::strerror(errno) + ")");
    }
    const bool complete =
        buf.index < buffers_.size() && !(buf.flags & V4L2_BUF_FLAG_ERROR) &&
        buf.bytesused >= bytes_per_line_ * (camera_.height - 1) + 2 * camera_.width;
    if (have_sequence_ && buf.sequence > last_sequence_ + 1)
      driver_drops_ += buf.sequence - last_sequence_ - 1;
    have_sequence_ = true;
    last_sequence_ = buf.sequence;
    if (complete) {
      const auto* base = static_cast<const std::uint8_t*>(buffers_[buf.index].start);
      image->depth_m = cv::Mat(camera_.height, camera_.width, CV_32FC1);  // fresh per frame
      const float scale = static_cast<float>(1.0 / camera_.depth_scale);
      for (int row = 0; row < camera_.height; ++row) {
        const std::uint8_t* src = base + static_cast<std::size_t>(row) * bytes_per_line_;
        float* dst = image->depth_m.ptr<float>(row);
        for (int c = 0; c < camera_.width; ++c) {
          std::uint16_t v;
          std::memcpy(&v, src + 2 * c, 2);
          dst[c] = static_cast<float>(v) * scale;
        }
      }
      image->t = static_cast<double>(buf.timestamp.tv_sec) + 1e-6 * buf.timestamp.tv_usec;
      image->origin = name_ + " #" + std::to_string(buf.sequence);
    } else {
      ++driver_drops_;  // a corrupt or short frame is a frame lost by the driver
    }
    if (xioctl(fd_, VIDIOC_QBUF, &buf) < 0)
      throw DeviceError(name_ + ": VIDIOC_QBUF failed (" + std::strerror(errno) + ")");
    return complete ? Grab::kFrame : Grab::kTimeout;
  }

  const core::PinholeCamera& camera() const override { return camera_; }
  std::string name() const override { return name_; }
  std::int64_t driverDrops() const override { return driver_drops_; }

 private:
  struct Buffer {
    void* start;
    std::size_t length;
  };

  [[noreturn]] void fail(const std::string& what) {
    release();
    throw DeviceError(name_ + ": " + what);
  }
  void release() {
    if (fd_ < 0) return;
    if (streaming_) {
      v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      xioctl(fd_, VIDIOC_STREAMOFF, &type);
      streaming_ = false;
    }
    for (const Buffer& b : buffers_) munmap(b.start, b.length);
    buffers_.clear();
    ::close(fd_);
    fd_ = -1;
  }

  std::string path_, name_;
  core::PinholeCamera camera_;
  int fd_ = -1;
  bool streaming_ = false;
  std::uint32_t bytes_per_line_ = 0;
  std::vector<Buffer> buffers_;
  bool have_sequence_ = false;
  std::uint32_t last_sequence_ = 0;
  std::int64_t driver_drops_ = 0;
};

}  // namespace

bool V4l2Options::isValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (buffers < 2 || buffers > 32) return fail("buffers: must be in [2, 32]");
  if (!(frame_rate >= 0.0) || !std::isfinite(frame_rate)) return fail("frame_rate: must be >= 0");
  return true;
}

std::unique_ptr<LiveDevice> openV4l2(const std::string& path, const core::PinholeCamera& camera,
                                     V4l2Options options) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("V4l2Options: " + why);
  return std::make_unique<V4l2Device>(path, camera, options);
}

}  // namespace racer::datasets
