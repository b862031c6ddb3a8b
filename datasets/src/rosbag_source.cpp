// ROS1 bag depth source on Debian's rosbag_storage (see rosbag_source.h).
#include "racer/datasets/rosbag_source.h"

#include <console_bridge/console.h>
#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <vector>

namespace racer::datasets {
namespace {

constexpr const char* kImageType = "sensor_msgs/Image";
constexpr const char* kCameraInfoType = "sensor_msgs/CameraInfo";
constexpr const char* kPoseStampedType = "geometry_msgs/PoseStamped";
constexpr const char* kOdometryType = "nav_msgs/Odometry";

/// First line of an exception message, short (rosbag messages can carry long paths).
std::string oneLine(const std::string& what) {
  std::string s = what.substr(0, what.find('\n'));
  return s.size() > 160 ? s.substr(0, 160) + "..." : s;
}

/// Walks the top-level records of a bag (ROS bag format 2.0: each record is header_len,
/// a header of fields "field_len name=value", data_len, data) and throws when a length points
/// beyond its record or the file. rosbag_storage trusts these lengths: a field length past its
/// header overflowed a heap buffer inside ros::Header::parse (found by bag_reader_fuzz).
/// Records inside chunks are parsed by rosbag itself after decompression and are not checked.
void checkTopLevelRecords(const std::string& file) {
  // rosbag finds its version anywhere in the first line ("#ROSB\xb7G#ROSBAG V2.0" is read as
  // 2.0) and reads records after its newline: so does this check, whatever the line holds (a
  // file that is no bag fails here or in rosbag alike; format 1.2 records have the same
  // length-prefixed layout).
  constexpr std::size_t kMaxVersionLine = 4096;                 // bytes
  constexpr std::uint32_t kMaxHeader = std::uint32_t{1} << 24;  // bytes: more than any header
  std::ifstream in(file, std::ios::binary);
  std::error_code ec;
  const std::uint64_t size = std::filesystem::file_size(file, ec);
  std::string line;
  if (!in || ec) return;  // rosbag reports it
  for (char c; line.size() < kMaxVersionLine && in.get(c) && c != '\n';) line.push_back(c);
  if (!in || line.size() >= kMaxVersionLine)
    throw DatasetError(file + ": not a readable ROS1 bag (no version line)");
  const auto fail = [&](std::uint64_t at, const std::string& why) {
    throw DatasetError(file + ": not a readable ROS1 bag (record at byte " + std::to_string(at) +
                       ": " + why + ")");
  };
  const auto le32 = [](const unsigned char* b) {
    return static_cast<std::uint32_t>(b[0]) | (static_cast<std::uint32_t>(b[1]) << 8) |
           (static_cast<std::uint32_t>(b[2]) << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
  };
  const auto readLength = [&](std::uint64_t at) {
    unsigned char b[4];
    if (!in.read(reinterpret_cast<char*>(b), 4)) fail(at, "truncated length");
    return le32(b);
  };
  std::uint64_t pos = line.size() + 1;
  std::vector<unsigned char> header;
  while (pos < size) {
    const std::uint64_t record = pos;
    const std::uint32_t header_length = readLength(record);
    pos += 4;
    if (header_length > kMaxHeader || header_length > size - pos)
      fail(record, "header length " + std::to_string(header_length) + " beyond the file");
    header.resize(header_length);
    if (!in.read(reinterpret_cast<char*>(header.data()), header_length))
      fail(record, "truncated header");
    for (std::size_t q = 0; q < header.size();) {
      if (header.size() - q < 4) fail(record, "truncated header field");
      const std::uint32_t field = le32(header.data() + q);
      q += 4;
      if (field > header.size() - q)
        fail(record, "header field of " + std::to_string(field) + " bytes beyond its header");
      if (std::find(header.begin() + q, header.begin() + q + field, '=') ==
          header.begin() + q + field)
        fail(record, "header field without '='");
      q += field;
    }
    pos += header_length;
    const std::uint32_t data_length = readLength(record);
    pos += 4;
    if (data_length > size - pos)
      fail(record, "data length " + std::to_string(data_length) + " beyond the file");
    pos += data_length;
    in.seekg(static_cast<std::streamoff>(pos));
  }
}

void openBag(rosbag::Bag* bag, const std::string& file) {
  // rosbag logs through console_bridge to stderr; our errors are one line of our own.
  console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_NONE);
  if (!std::filesystem::is_regular_file(file))
    throw DatasetError(file + ": cannot open bag (no such file)");
  checkTopLevelRecords(file);
  try {
    bag->open(file, rosbag::bagmode::Read);
  } catch (const std::exception& e) {
    throw DatasetError(file + ": not a readable ROS1 bag (truncated, unindexed or corrupt: " +
                       oneLine(e.what()) + ")");
  }
}

std::vector<BagTopic> topicsOf(const rosbag::Bag& bag, const std::string& file) {
  try {
    rosbag::View all(bag);
    std::vector<BagTopic> topics;
    for (const rosbag::ConnectionInfo* c : all.getConnections()) {
      auto it = std::find_if(topics.begin(), topics.end(),
                             [&](const BagTopic& t) { return t.topic == c->topic; });
      if (it == topics.end()) topics.push_back({c->topic, c->datatype, 0});
    }
    for (BagTopic& t : topics) t.messages = rosbag::View(bag, rosbag::TopicQuery(t.topic)).size();
    std::sort(topics.begin(), topics.end(),
              [](const BagTopic& a, const BagTopic& b) { return a.topic < b.topic; });
    return topics;
  } catch (const std::exception& e) {
    throw DatasetError(file + ": cannot read the bag's index (" + oneLine(e.what()) + ")");
  }
}

const BagTopic& requireTopic(const std::vector<BagTopic>& topics, const std::string& file,
                             const std::string& topic, const std::string& option,
                             const std::vector<std::string>& types) {
  auto it = std::find_if(topics.begin(), topics.end(),
                         [&](const BagTopic& t) { return t.topic == topic; });
  if (it == topics.end())
    throw DatasetError(file + ": " + option + " '" + topic +
                       "' is not in the bag (available: " + describeTopics(topics) + ")");
  if (std::find(types.begin(), types.end(), it->datatype) == types.end()) {
    std::string want;
    for (const std::string& t : types) want += (want.empty() ? "" : " or ") + t;
    throw DatasetError(file + ": " + option + " '" + topic + "' carries " + it->datatype +
                       ", expected " + want);
  }
  return *it;
}

bool finitePose(const geometry_msgs::Pose& p) {
  const double v[] = {p.position.x,    p.position.y,    p.position.z,   p.orientation.w,
                      p.orientation.x, p.orientation.y, p.orientation.z};
  return std::all_of(std::begin(v), std::end(v), [](double x) { return std::isfinite(x); });
}

/// Body pose from a message; nullopt when non-finite or the quaternion is (near) zero.
std::optional<Eigen::Isometry3d> toIsometry(const geometry_msgs::Pose& p) {
  if (!finitePose(p)) return std::nullopt;
  Eigen::Quaterniond q(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z);
  if (!(q.norm() > 1e-6)) return std::nullopt;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return T;
}

/// Acquisition time: the header stamp (REP 103/ROS convention), also when it is 0 (simulated
/// clocks start there), never the bag's receive time, which is later by the transport delay.
double stampOf(const ros::Time& header_stamp, const rosbag::MessageInstance&) {
  // nsec / 1e9 is correctly rounded (toSec's nsec * 1e-9 is not): "0.3" stays 0.3 as in TUM.
  return static_cast<double>(header_stamp.sec) + static_cast<double>(header_stamp.nsec) / 1e9;
}

}  // namespace

bool RosbagOptions::isValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (depth_topic.empty()) return fail("depth_topic: required");
  if (!(depth_16u_per_metre > 0.0) || !std::isfinite(depth_16u_per_metre))
    return fail("depth_16u_per_metre: must be positive");
  return true;
}

std::string describeTopics(const std::vector<BagTopic>& topics) {
  if (topics.empty()) return "none";
  std::string s;
  for (const BagTopic& t : topics)
    s += (s.empty() ? "" : ", ") + t.topic + " (" + t.datatype + ", " + std::to_string(t.messages) +
         " msgs)";
  return s;
}

std::vector<BagTopic> listBagTopics(const std::string& file) {
  rosbag::Bag bag;
  openBag(&bag, file);
  return topicsOf(bag, file);
}

struct RosbagSource::Impl {
  std::string file;
  RosbagOptions options;
  core::PinholeCamera camera;
  bool camera_from_info = false;
  rosbag::Bag bag;
  std::vector<BagTopic> topics;
  std::uint32_t depth_messages = 0;
  std::unique_ptr<rosbag::View> view;
  rosbag::View::iterator it;
  std::uint32_t index = 0;  // of the next depth message
  bool ended = false;
  SkipLog skipped;
  PoseHistory poses;
  SkipLog pose_skips;

  void readCameraInfo();
  void readPoses();
  /// Converts one image; false (and a skip entry) when it cannot be used.
  bool convert(const sensor_msgs::Image& msg, const std::string& origin, cv::Mat* depth_m);
};

RosbagSource::RosbagSource(const std::string& file, const RosbagOptions& options,
                           const core::PinholeCamera& camera)
    : impl_(std::make_unique<Impl>()) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("RosbagOptions: " + why);
  Impl& s = *impl_;
  s.file = file;
  s.options = options;
  s.camera = camera;
  openBag(&s.bag, file);
  s.topics = topicsOf(s.bag, file);
  s.depth_messages =
      requireTopic(s.topics, file, options.depth_topic, "depth topic", {kImageType}).messages;
  if (!options.camera_info_topic.empty()) {
    requireTopic(s.topics, file, options.camera_info_topic, "camera-info topic", {kCameraInfoType});
    s.readCameraInfo();
  }
  if (!s.camera.isValid(&why))
    throw DatasetError(file + ": camera " + (s.camera_from_info ? "from camera info" : "file") +
                       " invalid: " + why);
  if (!options.pose_topic.empty()) {
    requireTopic(s.topics, file, options.pose_topic, "pose topic",
                 {kPoseStampedType, kOdometryType});
    s.readPoses();
  }
  try {
    s.view = std::make_unique<rosbag::View>(s.bag, rosbag::TopicQuery(options.depth_topic));
    s.it = s.view->begin();
  } catch (const std::exception& e) {
    throw DatasetError(file + ": cannot read depth topic '" + options.depth_topic + "' (" +
                       oneLine(e.what()) + ")");
  }
}

RosbagSource::~RosbagSource() = default;

void RosbagSource::Impl::readCameraInfo() {
  const std::string& topic = options.camera_info_topic;
  sensor_msgs::CameraInfo::ConstPtr info;
  try {
    rosbag::View v(bag, rosbag::TopicQuery(topic));
    for (const rosbag::MessageInstance& m : v) {
      info = m.instantiate<sensor_msgs::CameraInfo>();
      if (info) break;
    }
  } catch (const std::exception& e) {
    throw DatasetError(file + ": camera-info topic '" + topic + "': cannot read (" +
                       oneLine(e.what()) + ")");
  }
  if (!info) throw DatasetError(file + ": camera-info topic '" + topic + "' has no message");
  // K is row-major [fx 0 cx; 0 fy cy; 0 0 1].
  const double fx = info->K[0], fy = info->K[4], cx = info->K[2], cy = info->K[5];
  if (!(fx > 0.0 && fy > 0.0 && std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) &&
        std::isfinite(cy)))
    throw DatasetError(file + ": camera-info topic '" + topic +
                       "': K has fx = " + std::to_string(fx) + ", fy = " + std::to_string(fy) +
                       " (must be positive and finite)");
  if (info->width == 0 || info->height == 0 || info->width > 100000 || info->height > 100000)
    throw DatasetError(file + ": camera-info topic '" + topic + "': width/height " +
                       std::to_string(info->width) + "x" + std::to_string(info->height));
  camera.width = static_cast<int>(info->width);
  camera.height = static_cast<int>(info->height);
  camera.fx = fx;
  camera.fy = fy;
  camera.cx = cx;
  camera.cy = cy;
  camera_from_info = true;
}

void RosbagSource::Impl::readPoses() {
  const std::string& topic = options.pose_topic;
  try {
    rosbag::View v(bag, rosbag::TopicQuery(topic));
    std::uint32_t i = 0;
    for (const rosbag::MessageInstance& m : v) {
      const std::string origin = topic + " #" + std::to_string(i++);
      std::optional<Eigen::Isometry3d> pose;
      double t = 0.0;
      try {
        if (auto p = m.instantiate<geometry_msgs::PoseStamped>()) {
          t = stampOf(p->header.stamp, m);
          pose = toIsometry(p->pose);
        } else if (auto o = m.instantiate<nav_msgs::Odometry>()) {
          t = stampOf(o->header.stamp, m);
          pose = toIsometry(o->pose.pose);
        } else {
          pose_skips.add(skip::kUndecodable, origin + ": " + m.getDataType());
          continue;
        }
      } catch (const std::exception& e) {
        pose_skips.add(skip::kUndecodable, origin + ": " + oneLine(e.what()));
        continue;
      }
      if (!pose) {
        pose_skips.add(skip::kBadPose, origin + ": non-finite or zero quaternion");
        continue;
      }
      if (!poses.add({t, *pose}))
        pose_skips.add(skip::kDuplicateTimestamp, origin + ": t = " + std::to_string(t));
    }
  } catch (const std::exception& e) {
    // The index was readable (the topic is listed) but a chunk is not: keep what was read.
    pose_skips.add(skip::kUnreadableBag, topic + ": " + oneLine(e.what()));
  }
}

bool RosbagSource::Impl::convert(const sensor_msgs::Image& msg, const std::string& origin,
                                 cv::Mat* depth_m) {
  int bytes = 0;
  if (msg.encoding == "16UC1" || msg.encoding == "mono16")
    bytes = 2;
  else if (msg.encoding == "32FC1")
    bytes = 4;
  if (bytes == 0) {
    skipped.add(skip::kWrongEncoding,
                origin + ": encoding '" + msg.encoding + "' (expected 16UC1 or 32FC1)");
    return false;
  }
  if (static_cast<int>(msg.width) != camera.width ||
      static_cast<int>(msg.height) != camera.height) {
    skipped.add(skip::kWrongSize, origin + ": " + std::to_string(msg.width) + "x" +
                                      std::to_string(msg.height) + ", camera is " +
                                      std::to_string(camera.width) + "x" +
                                      std::to_string(camera.height));
    return false;
  }
  const std::size_t row_bytes = static_cast<std::size_t>(msg.width) * bytes;
  if (msg.step < row_bytes || msg.data.size() < static_cast<std::size_t>(msg.step) * msg.height) {
    skipped.add(skip::kWrongSize, origin + ": step " + std::to_string(msg.step) + ", data " +
                                      std::to_string(msg.data.size()) + " bytes for " +
                                      std::to_string(msg.width) + "x" + std::to_string(msg.height) +
                                      " " + msg.encoding);
    return false;
  }
  const bool swap = msg.is_bigendian != 0;  // this code runs on little-endian hosts only
  *depth_m = cv::Mat(camera.height, camera.width, CV_32FC1);  // fresh: callers may keep frames
  const double per_metre = options.depth_16u_per_metre;
  for (int r = 0; r < camera.height; ++r) {
    const std::uint8_t* src = msg.data.data() + static_cast<std::size_t>(r) * msg.step;
    float* dst = depth_m->ptr<float>(r);
    for (int c = 0; c < camera.width; ++c, src += bytes) {
      std::uint8_t b[4];
      std::memcpy(b, src, bytes);  // rows need not be aligned
      if (swap) std::reverse(b, b + bytes);
      if (bytes == 2) {
        std::uint16_t v;
        std::memcpy(&v, b, 2);
        // Division in double, then float: bit-identical to the TUM reader's unitsToMetres.
        dst[c] = v ? static_cast<float>(v / per_metre) : 0.0f;
      } else {
        float v;
        std::memcpy(&v, b, 4);
        dst[c] = (std::isfinite(v) && v > 0.0f) ? v : 0.0f;
      }
    }
  }
  return true;
}

bool RosbagSource::next(DepthImage* image) {
  Impl& s = *impl_;
  while (!s.ended) {
    try {
      if (s.it == s.view->end()) {
        s.ended = true;
        break;
      }
    } catch (const std::exception&) {
      s.ended = true;
      break;
    }
    const std::string origin = s.options.depth_topic + " #" + std::to_string(s.index++);
    bool ok = false;
    try {
      const rosbag::MessageInstance& m = *s.it;
      sensor_msgs::Image::ConstPtr msg = m.instantiate<sensor_msgs::Image>();
      if (!msg) {
        s.skipped.add(skip::kUndecodable, origin + ": " + m.getDataType());
      } else if (s.convert(*msg, origin, &image->depth_m)) {
        image->t = stampOf(msg->header.stamp, m);
        image->origin = origin;
        ok = true;
      }
    } catch (const std::exception& e) {
      s.skipped.add(skip::kUndecodable, origin + ": " + oneLine(e.what()));
    }
    try {
      ++s.it;
    } catch (const std::exception& e) {
      // A chunk that cannot be read or decompressed: the rest of the topic is lost.
      const std::uint32_t lost = s.depth_messages > s.index ? s.depth_messages - s.index : 0;
      for (std::uint32_t k = 0; k < lost; ++k)
        s.skipped.add(
            skip::kUnreadableBag,
            s.options.depth_topic + " #" + std::to_string(s.index + k) + ": " + oneLine(e.what()));
      s.ended = true;
    }
    if (ok) return true;
  }
  return false;
}

const SkipLog& RosbagSource::skipped() const { return impl_->skipped; }
const core::PinholeCamera& RosbagSource::camera() const { return impl_->camera; }
const PoseHistory& RosbagSource::poses() const { return impl_->poses; }
const SkipLog& RosbagSource::poseSkips() const { return impl_->pose_skips; }
bool RosbagSource::cameraFromInfo() const { return impl_->camera_from_info; }
std::uint32_t RosbagSource::depthMessages() const { return impl_->depth_messages; }
const std::vector<BagTopic>& RosbagSource::topics() const { return impl_->topics; }

}  // namespace racer::datasets
