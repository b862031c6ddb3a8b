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

// Far more chunks than any encoder writes (one IDAT per 8 KiB of a 256 MiB file is 32768).
constexpr int kMaxPngChunks = 100000;

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};

// A PNG ends with the IEND chunk: length 0, "IEND", CRC AE 42 60 82.
bool endsWithIend(const std::string& bytes) {
  static const unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  if (bytes.size() < 12) return false;
  return std::equal(kIend, kIend + 12,
                    reinterpret_cast<const unsigned char*>(bytes.data()) + bytes.size() - 12);
}

bool hasPngSignature(const std::string& bytes) {
  return bytes.size() >= 8 && std::equal(kPngSignature, kPngSignature + 8,
                                         reinterpret_cast<const unsigned char*>(bytes.data()));
}

// Reads an unsigned integer of `size` bytes at `offset` (big or little endian); false when it
// lies outside the buffer.
bool readUnsigned(const std::string& bytes, std::size_t offset, int size, bool big_endian,
                  std::uint32_t* v) {
  if (offset > bytes.size() || bytes.size() - offset < static_cast<std::size_t>(size)) return false;
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data()) + offset;
  std::uint32_t out = 0;
  for (int i = 0; i < size; ++i) {
    const int shift = big_endian ? 8 * (size - 1 - i) : 8 * i;
    out |= static_cast<std::uint32_t>(p[i]) << shift;
  }
  *v = out;
  return true;
}

bool failWhy(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return false;
}

// Lines of a text list, read whole with the size limit (a FIFO, a device or a huge file is a
// DatasetError naming the file, never a hang).
std::vector<std::string> readListLines(const std::string& file, const std::string& what) {
  std::string text, why;
  if (!readRegularFile(file, InputLimits::kMaxTextFileBytes, &text, &why))
    throw DatasetError(file + ": cannot use (" + why + "; " + what + ")");
  std::vector<std::string> lines;
  std::size_t begin = 0;
  while (begin < text.size()) {
    std::size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    lines.push_back(text.substr(begin, end - begin));
    begin = end + 1;
  }
  return lines;
}

// Why a list line cannot even be tokenised ("" when it can): too long or not UTF-8 (its text
// would end up in JSON summaries).
std::string unusableLine(const std::string& line) {
  if (line.size() > InputLimits::kMaxLineBytes)
    return "longer than " + std::to_string(InputLimits::kMaxLineBytes) + " bytes";
  if (!isValidUtf8(line)) return "invalid UTF-8";
  return "";
}

// TIFF 6.0 header and first IFD: ImageWidth (256), ImageLength (257), TileWidth (322),
// TileLength (323) as SHORT (3) or LONG (4).
bool tiffHeader(const std::string& bytes, int* width, int* height, std::string* why) {
  const bool big = bytes[0] == 'M';
  std::uint32_t magic = 0, ifd = 0, count = 0;
  if (!readUnsigned(bytes, 2, 2, big, &magic) || magic != 42)
    return failWhy(why, "not a classic TIFF (BigTIFF and others are not supported)");
  if (!readUnsigned(bytes, 4, 4, big, &ifd) || !readUnsigned(bytes, ifd, 2, big, &count))
    return failWhy(why, "TIFF directory offset outside the file");
  std::uint32_t tags[4] = {0, 0, 0, 0};  // width, length, tile width, tile length
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::size_t entry = static_cast<std::size_t>(ifd) + 2 + 12 * static_cast<std::size_t>(i);
    std::uint32_t tag = 0, type = 0, n = 0, value = 0;
    if (!readUnsigned(bytes, entry, 2, big, &tag) ||
        !readUnsigned(bytes, entry + 2, 2, big, &type) ||
        !readUnsigned(bytes, entry + 4, 4, big, &n))
      return failWhy(why, "TIFF directory entry outside the file");
    int slot = tag == 256 ? 0 : tag == 257 ? 1 : tag == 322 ? 2 : tag == 323 ? 3 : -1;
    if (slot < 0) continue;
    if (n != 1 || (type != 3 && type != 4) ||
        !readUnsigned(bytes, entry + 8, type == 3 ? 2 : 4, big, &value))
      return failWhy(why, "TIFF size tag " + std::to_string(tag) + " is malformed");
    tags[slot] = value;
  }
  if (tags[0] == 0 || tags[1] == 0) return failWhy(why, "TIFF without image width/length");
  if (tags[0] > static_cast<std::uint32_t>(kMaxDepthImageSide) ||
      tags[1] > static_cast<std::uint32_t>(kMaxDepthImageSide))
    return failWhy(why, "image is " + std::to_string(tags[0]) + "x" + std::to_string(tags[1]) +
                            ", larger than " + std::to_string(kMaxDepthImageSide) + " px a side");
  // Tiles larger than the (bounded) image would make the decoder allocate beyond it.
  if (tags[2] > tags[0] + 16 || tags[3] > tags[1] + 16)
    return failWhy(why, "TIFF tiles larger than the image");
  *width = static_cast<int>(tags[0]);
  *height = static_cast<int>(tags[1]);
  return true;
}

}  // namespace

bool parseTimestamp(const std::string& token, double* t) {
  return parseNumber(token, t) && *t >= 0 && *t <= InputLimits::kMaxTimestamp;
}

bool depthImageHeader(const std::string& bytes, int* width, int* height, std::string* format,
                      std::string* why) {
  if (hasPngSignature(bytes)) {
    *format = "png";
    std::uint32_t length = 0, w = 0, h = 0;
    // The first chunk must be IHDR (PNG 1.2, 11.2.2): length 13, width and height big-endian.
    if (!readUnsigned(bytes, 8, 4, true, &length) || length != 13 || bytes.size() < 24 ||
        bytes.compare(12, 4, "IHDR") != 0 || !readUnsigned(bytes, 16, 4, true, &w) ||
        !readUnsigned(bytes, 20, 4, true, &h))
      return failWhy(why, "PNG without a valid IHDR chunk");
    if (w == 0 || h == 0) return failWhy(why, "PNG of zero width or height");
    if (w > static_cast<std::uint32_t>(kMaxDepthImageSide) ||
        h > static_cast<std::uint32_t>(kMaxDepthImageSide))
      return failWhy(why, "image is " + std::to_string(w) + "x" + std::to_string(h) +
                              ", larger than " + std::to_string(kMaxDepthImageSide) + " px a side");
    // Every chunk must lie inside the file (a chunk claiming gigabytes made the decoder spin);
    // the walk stops at IEND or at the end of the bytes (truncation is reported later).
    std::size_t offset = 8;
    for (int chunks = 0; offset + 12 <= bytes.size(); ++chunks) {
      std::uint32_t chunk_length = 0;
      readUnsigned(bytes, offset, 4, true, &chunk_length);
      if (chunk_length > bytes.size() - offset - 12)
        return failWhy(why, "PNG chunk '" + sanitizeUtf8(bytes.substr(offset + 4, 4)) +
                                "' at byte " + std::to_string(offset) + " claims " +
                                std::to_string(chunk_length) +
                                " bytes, beyond the end of the file");
      if (bytes.compare(offset + 4, 4, "IEND") == 0) break;
      if (chunks > kMaxPngChunks) return failWhy(why, "PNG with too many chunks");
      offset += 12 + static_cast<std::size_t>(chunk_length);
    }
    *width = static_cast<int>(w);
    *height = static_cast<int>(h);
    return true;
  }
  if (bytes.size() >= 8 && (bytes.compare(0, 2, "II") == 0 || bytes.compare(0, 2, "MM") == 0)) {
    *format = "tiff";
    return tiffHeader(bytes, width, height, why);
  }
  *format = "";
  return failWhy(why, "not a PNG or TIFF file");
}

std::string decodeDepthImage(const std::string& bytes, int expected_width, int expected_height,
                             cv::Mat* raw, std::string* detail) {
  int width = 0, height = 0;
  std::string format, why;
  // A PNG cut short (no IEND at the end) has a partial last chunk: its size (IHDR alone, the
  // first 33 bytes) is still checked first, then it is reported as truncated.
  if (hasPngSignature(bytes) && !endsWithIend(bytes)) {
    constexpr std::size_t kSignatureAndIhdr = 33;
    if (depthImageHeader(bytes.substr(0, kSignatureAndIhdr), &width, &height, &format, &why)) {
      if ((expected_width > 0 && width != expected_width) ||
          (expected_height > 0 && height != expected_height)) {
        if (detail)
          *detail = std::to_string(width) + "x" + std::to_string(height) + ", camera " +
                    std::to_string(expected_width) + "x" + std::to_string(expected_height);
        return skip::kWrongSize;
      }
    } else if (why.find("larger than") != std::string::npos) {
      if (detail) *detail = why;
      return skip::kWrongSize;
    }
    if (detail) *detail = "no IEND chunk at the end";
    return skip::kTruncatedPng;
  }
  if (!depthImageHeader(bytes, &width, &height, &format, &why)) {
    if (detail) *detail = why;
    return why.find("larger than") != std::string::npos ? skip::kWrongSize : skip::kUnreadableImage;
  }
  if ((expected_width > 0 && width != expected_width) ||
      (expected_height > 0 && height != expected_height)) {
    if (detail)
      *detail = std::to_string(width) + "x" + std::to_string(height) + ", camera " +
                std::to_string(expected_width) + "x" + std::to_string(expected_height);
    return skip::kWrongSize;
  }
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1,
                         const_cast<char*>(bytes.data()));
    *raw = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const std::exception& e) {
    raw->release();
  }
  if (raw->empty()) {
    if (detail) *detail = "the " + format + " decoder failed (corrupt data)";
    return skip::kUnreadableImage;
  }
  // The decoder's size must be the header's (a multi-page or odd file could differ).
  if (raw->cols != width || raw->rows != height) {
    if (detail) *detail = "decoded size differs from the header";
    raw->release();
    return skip::kUnreadableImage;
  }
  return "";
}

std::string readDepthImageFile(const std::string& path, int expected_width, int expected_height,
                               cv::Mat* raw, std::string* detail) {
  std::string bytes, why;
  if (!readRegularFile(path, InputLimits::kMaxImageFileBytes, &bytes, &why)) {
    if (detail) *detail = why;
    return why.find("larger than") != std::string::npos ? skip::kUnreadableImage
                                                        : skip::kMissingFile;
  }
  return decodeDepthImage(bytes, expected_width, expected_height, raw, detail);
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
  const std::vector<std::string> lines =
      readListLines(list, "the depth frame list of a TUM dataset");
  int number = 0;
  double last_t = -1.0;
  std::vector<Entry> parsed;
  for (const std::string& line : lines) {
    ++number;
    if (isComment(line)) continue;
    ++listed_lines_;
    const std::string where = std::string(TumLayout::kDepthList) + ":" + std::to_string(number);
    if (const std::string bad = unusableLine(line); !bad.empty()) {
      skipped_.add(skip::kMalformedLine, where + " (" + bad + ")");
      continue;
    }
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
    cv::Mat raw;
    std::string detail;
    const std::string reason =
        readDepthImageFile(path, camera_.width, camera_.height, &raw, &detail);
    if (reason == skip::kTruncatedPng && !options_.check_png_end) {
      // The caller accepts PNGs without IEND: decode what is there.
      std::string bytes, why;
      if (readRegularFile(path, InputLimits::kMaxImageFileBytes, &bytes, &why)) {
        try {
          raw = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, bytes.data()),
                             cv::IMREAD_UNCHANGED);
        } catch (const std::exception&) {
          raw.release();
        }
      }
      if (raw.empty() || raw.cols != camera_.width || raw.rows != camera_.height) {
        skipped_.add(skip::kUnreadableImage, sanitizeUtf8(e.file));
        continue;
      }
    } else if (!reason.empty()) {
      skipped_.add(
          reason, sanitizeUtf8(e.file) + (reason == skip::kMissingFile ? "" : " (" + detail + ")"));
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
  const std::vector<std::string> lines = readListLines(file, "ground-truth poses of a TUM dataset");
  const std::string name = sanitizeUtf8(fs::path(file).filename().string());
  PoseHistory history;
  int number = 0;
  for (const std::string& line : lines) {
    ++number;
    if (isComment(line)) continue;
    const std::string where = name + ":" + std::to_string(number);
    if (const std::string bad = unusableLine(line); !bad.empty()) {
      skipped->add(skip::kMalformedLine, where + " (" + bad + ")");
      continue;
    }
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
    Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // file order qx qy qz qw
    // Huge components are scaled by the largest first: their norm overflows to Inf (and
    // normalising by it gives a zero quaternion). Ordinary ones are left as written, so that
    // a pose reads back bit for bit as it was written.
    const double q_scale = ok ? q.coeffs().cwiseAbs().maxCoeff() : 0.0;
    constexpr double kScaleAbove = 1e100;
    const double q_divisor = q_scale > kScaleAbove ? q_scale : 1.0;
    q.coeffs() /= q_divisor;
    if (!ok || !(q_scale > 0.0) || !(q.norm() * q_divisor > 1e-6)) {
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
