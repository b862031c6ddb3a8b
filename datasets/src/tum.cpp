#include "racer/datasets/tum.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

namespace racer::datasets {
namespace fs = std::filesystem;

namespace {

bool fail(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return false;
}

// Whitespace-separated tokens of a line, with a trailing '\r' (CRLF files) removed.
std::vector<std::string> tokens(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string tok; in >> tok;) out.push_back(tok);
  return out;
}

// Blank or '#' comment line.
bool isComment(const std::string& line) {
  const auto first = line.find_first_not_of(" \t\r");
  return first == std::string::npos || line[first] == '#';
}

bool parseNumber(const std::string& token, double* v) {
  try {
    std::size_t used = 0;
    *v = std::stod(token, &used);
    return used == token.size() && std::isfinite(*v);
  } catch (const std::exception&) {
    return false;
  }
}

// A PNG ends with the IEND chunk: length 0, "IEND", CRC AE 42 60 82.
bool endsWithIend(const std::string& file) {
  static const unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  std::ifstream in(file, std::ios::binary | std::ios::ate);
  if (!in) return false;
  const std::streamoff size = in.tellg();
  if (size < 12) return false;
  in.seekg(size - 12);
  unsigned char tail[12];
  if (!in.read(reinterpret_cast<char*>(tail), 12)) return false;
  return std::equal(tail, tail + 12, kIend);
}

bool hasPngSignature(const std::string& file) {
  static const unsigned char kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::ifstream in(file, std::ios::binary);
  unsigned char head[8];
  if (!in.read(reinterpret_cast<char*>(head), 8)) return false;
  return std::equal(head, head + 8, kSig);
}

}  // namespace

bool parseTimestamp(const std::string& token, double* t) {
  return parseNumber(token, t) && *t >= 0;
}

cv::Mat metresToUnits(const cv::Mat& depth_m, double depth_scale) {
  CV_Assert(depth_m.type() == CV_32FC1);
  cv::Mat units(depth_m.size(), CV_16UC1, cv::Scalar(0));
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* src = depth_m.ptr<float>(v);
    std::uint16_t* dst = units.ptr<std::uint16_t>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      const double z = src[u];
      if (!(z > 0.0) || !std::isfinite(z)) continue;
      dst[u] = static_cast<std::uint16_t>(std::min(65535.0, std::round(z * depth_scale)));
    }
  }
  return units;
}

cv::Mat unitsToMetres(const cv::Mat& units, double depth_scale) {
  CV_Assert(units.type() == CV_16UC1);
  cv::Mat depth_m(units.size(), CV_32FC1);
  for (int v = 0; v < units.rows; ++v) {
    const std::uint16_t* src = units.ptr<std::uint16_t>(v);
    float* dst = depth_m.ptr<float>(v);
    // Division in double, then rounding to float: the same value as a renderer that quantises
    // with round(z * scale) / scale in double.
    for (int u = 0; u < units.cols; ++u)
      dst[u] = src[u] ? static_cast<float>(src[u] / depth_scale) : 0.0f;
  }
  return depth_m;
}

// ------------------------------------------------------------------------------------------
// Reader

bool TumReaderOptions::isValid(std::string* why) const { return true; }

TumDepthSource::TumDepthSource(const std::string& dir, const core::PinholeCamera& camera,
                               TumReaderOptions options)
    : dir_(dir), camera_(camera), options_(options) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("TUM reader options: " + why);
  if (!camera_.isValid(&why)) throw std::invalid_argument("camera: " + why);
  const std::string list = (fs::path(dir) / TumLayout::kDepthList).string();
  std::ifstream in(list);
  if (!in) throw DatasetError(list + ": cannot open (the depth frame list of a TUM dataset)");
  std::string line;
  int number = 0;
  double last_t = -1.0;
  std::vector<Entry> parsed;
  while (std::getline(in, line)) {
    ++number;
    if (isComment(line)) continue;
    ++listed_lines_;
    const std::string where = std::string(TumLayout::kDepthList) + ":" + std::to_string(number);
    const std::vector<std::string> tok = tokens(line);
    if (tok.size() != 2) {
      skipped_.add(skip::kMalformedLine, where + " (expected 'timestamp filename')");
      continue;
    }
    double t = 0.0;
    if (!parseTimestamp(tok[0], &t)) {
      skipped_.add(skip::kBadTimestamp, where + " '" + tok[0] + "'");
      continue;
    }
    if (t < last_t) ++out_of_order_;
    last_t = std::max(last_t, t);
    parsed.push_back({t, tok[1], number});
  }
  // Sorted by time; equal times keep the earlier line.
  std::stable_sort(parsed.begin(), parsed.end(),
                   [](const Entry& a, const Entry& b) { return a.t < b.t; });
  for (const Entry& e : parsed) {
    if (!entries_.empty() && entries_.back().t == e.t) {
      skipped_.add(skip::kDuplicateTimestamp, std::string(TumLayout::kDepthList) + ":" +
                                                  std::to_string(e.line) + " (" + e.file +
                                                  ", same time as line " +
                                                  std::to_string(entries_.back().line) + ")");
      continue;
    }
    entries_.push_back(e);
  }
}

bool TumDepthSource::next(DepthImage* image) {
  while (next_ < entries_.size()) {
    const Entry& e = entries_[next_++];
    const std::string path = (fs::path(dir_) / e.file).string();
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) {
      skipped_.add(skip::kMissingFile, e.file);
      continue;
    }
    const bool png = hasPngSignature(path);
    if (png && options_.check_png_end && !endsWithIend(path)) {
      skipped_.add(skip::kTruncatedPng, e.file);
      continue;
    }
    cv::Mat raw;
    try {
      raw = cv::imread(path, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception&) {
      raw.release();
    }
    if (raw.empty()) {
      skipped_.add(skip::kUnreadableImage, e.file);
      continue;
    }
    if (raw.cols != camera_.width || raw.rows != camera_.height) {
      skipped_.add(skip::kWrongSize, e.file + " (" + std::to_string(raw.cols) + "x" +
                                         std::to_string(raw.rows) + ", camera " +
                                         std::to_string(camera_.width) + "x" +
                                         std::to_string(camera_.height) + ")");
      continue;
    }
    if (raw.type() == CV_16UC1) {
      image->depth_m = unitsToMetres(raw, camera_.depth_scale);
    } else if (options_.accept_float && raw.type() == CV_32FC1) {
      image->depth_m = raw.clone();
      cv::patchNaNs(image->depth_m, 0.0);
      image->depth_m.setTo(0.0f, image->depth_m == std::numeric_limits<float>::infinity());
    } else {
      const int bits = raw.depth() == CV_8U ? 8 : raw.depth() == CV_32F ? 32 : 0;
      skipped_.add(skip::kWrongDepth, e.file + " (" +
                                          (bits ? std::to_string(bits) + "-bit" : "unsupported") +
                                          ", " + std::to_string(raw.channels()) +
                                          " channel(s); expected 16-bit single-channel)");
      continue;
    }
    image->t = e.t;
    image->origin = e.file;
    return true;
  }
  return false;
}

PoseHistory readTumGroundTruth(const std::string& file, SkipLog* skipped) {
  std::ifstream in(file);
  if (!in) throw DatasetError(file + ": cannot open (ground-truth poses of a TUM dataset)");
  const std::string name = fs::path(file).filename().string();
  PoseHistory history;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (isComment(line)) continue;
    const std::string where = name + ":" + std::to_string(number);
    const std::vector<std::string> tok = tokens(line);
    if (tok.size() != 8) {
      skipped->add(skip::kMalformedLine, where + " (expected 'timestamp tx ty tz qx qy qz qw')");
      continue;
    }
    double t = 0.0;
    if (!parseTimestamp(tok[0], &t)) {
      skipped->add(skip::kBadTimestamp, where + " '" + tok[0] + "'");
      continue;
    }
    double v[7];
    bool ok = true;
    for (int i = 0; i < 7; ++i) ok = ok && parseNumber(tok[i + 1], &v[i]);
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // file order qx qy qz qw
    if (!ok || !(q.norm() > 1e-6)) {
      skipped->add(skip::kBadPose, where);
      continue;
    }
    StampedPose pose;
    pose.t = t;
    pose.world_T_body.linear() = q.normalized().toRotationMatrix();
    pose.world_T_body.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    if (!history.add(pose)) skipped->add(skip::kDuplicateTimestamp, where);
  }
  return history;
}

// ------------------------------------------------------------------------------------------
// Writer

bool TumWriterOptions::isValid(std::string* why) const {
  if (png_compression < 0 || png_compression > 9)
    return fail(why, "png_compression: must be in 0..9");
  if (time_decimals < 3 || time_decimals > 9) return fail(why, "time_decimals: must be in 3..9");
  return true;
}

TumWriter::TumWriter(const std::string& dir, const core::PinholeCamera& camera,
                     TumWriterOptions options)
    : dir_(dir), camera_(camera), options_(options) {
  std::string why;
  if (!options_.isValid(&why)) throw std::invalid_argument("TUM writer options: " + why);
  if (!camera_.isValid(&why)) throw std::invalid_argument("camera: " + why);
  std::error_code ec;
  fs::create_directories(fs::path(dir) / TumLayout::kDepthDir, ec);
  if (ec) throw DatasetError(dir + ": cannot create (" + ec.message() + ")");
}

TumWriter::~TumWriter() {
  try {
    finish();
  } catch (const std::exception&) {
    // Destructors must not throw; an explicit finish() reports the error.
  }
}

std::string TumWriter::formatTime(double t) const {
  std::ostringstream s;
  s << std::fixed << std::setprecision(options_.time_decimals) << t;
  return s.str();
}

std::string TumWriter::addFrame(const DepthImage& image) {
  if (image.depth_m.type() != CV_32FC1 || image.depth_m.cols != camera_.width ||
      image.depth_m.rows != camera_.height)
    throw DatasetError(dir_ + ": frame at t=" + formatTime(image.t) +
                       " is not a CV_32FC1 image of the camera's size");
  const std::string time = formatTime(image.t);
  const std::string name = std::string(TumLayout::kDepthDir) + "/" + time + ".png";
  const std::string path = (fs::path(dir_) / name).string();
  const cv::Mat units = metresToUnits(image.depth_m, camera_.depth_scale);
  bool ok = false;
  try {
    ok = cv::imwrite(path, units, {cv::IMWRITE_PNG_COMPRESSION, options_.png_compression});
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) throw DatasetError(path + ": cannot write PNG");
  std::error_code ec;
  png_bytes_ += fs::file_size(path, ec);
  frame_lines_.emplace_back(image.t, time + " " + name);
  return name;
}

void TumWriter::addPose(const StampedPose& pose) {
  poses_.emplace_back(formatTime(pose.t), pose.world_T_body);
}

void TumWriter::finish() {
  if (finished_) return;
  finished_ = true;
  const std::string list = (fs::path(dir_) / TumLayout::kDepthList).string();
  std::ofstream depth(list);
  depth << "# depth maps\n# file: written by racer (TUM RGB-D layout), depth_scale "
        << camera_.depth_scale << " units per metre\n# timestamp filename\n";
  std::stable_sort(frame_lines_.begin(), frame_lines_.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [t, text] : frame_lines_) depth << text << '\n';
  if (!depth) throw DatasetError(list + ": cannot write");

  // One pose per written timestamp (first added wins), in time order.
  std::map<double, std::pair<std::string, Eigen::Isometry3d>> by_time;
  for (const auto& [time, pose] : poses_)
    by_time.emplace(std::stod(time), std::make_pair(time, pose));
  const std::string gt = (fs::path(dir_) / TumLayout::kGroundTruth).string();
  std::ofstream out(gt);
  out << "# ground truth trajectory (body in world)\n# file: written by racer\n"
         "# timestamp tx ty tz qx qy qz qw\n";
  out << std::setprecision(17);
  for (const auto& [t, entry] : by_time) {
    const Eigen::Isometry3d& world_T_body = entry.second;
    const Eigen::Vector3d p = world_T_body.translation();
    const Eigen::Quaterniond q(world_T_body.rotation());
    out << entry.first << ' ' << p.x() << ' ' << p.y() << ' ' << p.z() << ' ' << q.x() << ' '
        << q.y() << ' ' << q.z() << ' ' << q.w() << '\n';
  }
  if (!out) throw DatasetError(gt + ": cannot write");
}

}  // namespace racer::datasets
