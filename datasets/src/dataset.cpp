#include "racer/datasets/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>

namespace racer::datasets {

bool isRegularFile(const std::string& path, std::string* why) {
  namespace fs = std::filesystem;
  auto fail = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);  // follows symlinks
  if (ec || !fs::exists(status)) return fail("no such file");
  if (fs::is_directory(status)) return fail("is a directory, not a file");
  if (!fs::is_regular_file(status)) return fail("not a regular file (FIFO, device or socket)");
  return true;
}

bool readRegularFile(const std::string& path, std::size_t max_bytes, std::string* contents,
                     std::string* why) {
  namespace fs = std::filesystem;
  auto fail = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  if (!isRegularFile(path, why)) return false;
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) return fail("cannot read size (" + ec.message() + ")");
  if (size > max_bytes)
    return fail("file is " + std::to_string(size) + " bytes, larger than the limit of " +
                std::to_string(max_bytes));
  std::ifstream in(path, std::ios::binary);
  if (!in) return fail("cannot open (permission denied or unreadable)");
  // Read exactly the checked size: a file growing after the check stays bounded.
  std::string data(static_cast<std::size_t>(size), '\0');
  in.read(data.data(), static_cast<std::streamsize>(data.size()));
  data.resize(static_cast<std::size_t>(in.gcount()));
  if (in.bad()) return fail("read error");
  if (in.peek() != std::char_traits<char>::eof()) return fail("file grew while being read");
  *contents = std::move(data);
  return true;
}

namespace {
// Length of the valid UTF-8 sequence starting at s[i], 0 when it is invalid: shortest form only,
// no UTF-16 surrogates, nothing above U+10FFFF (RFC 3629).
std::size_t utf8SequenceLength(const unsigned char* s, std::size_t n, std::size_t i) {
  const unsigned char c = s[i];
  if (c < 0x80) return 1;
  std::size_t len = 0;
  std::uint32_t cp = 0;
  if ((c & 0xE0) == 0xC0) {
    len = 2;
    cp = c & 0x1F;
  } else if ((c & 0xF0) == 0xE0) {
    len = 3;
    cp = c & 0x0F;
  } else if ((c & 0xF8) == 0xF0) {
    len = 4;
    cp = c & 0x07;
  } else {
    return 0;
  }
  if (i + len > n) return 0;
  for (std::size_t k = 1; k < len; ++k) {
    if ((s[i + k] & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (s[i + k] & 0x3F);
  }
  static const std::uint32_t kMinForLength[5] = {0, 0, 0x80, 0x800, 0x10000};
  if (cp < kMinForLength[len] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return len;
}
}  // namespace

bool isValidUtf8(const std::string& text, std::size_t* bad_offset) {
  const auto* s = reinterpret_cast<const unsigned char*>(text.data());
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t len = utf8SequenceLength(s, text.size(), i);
    if (len == 0) {
      if (bad_offset) *bad_offset = i;
      return false;
    }
    i += len;
  }
  return true;
}

std::string sanitizeUtf8(const std::string& text) {
  const auto* s = reinterpret_cast<const unsigned char*>(text.data());
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t len = utf8SequenceLength(s, text.size(), i);
    if (len == 0) {
      out += '?';
      ++i;
    } else {
      out.append(text, i, len);
      i += len;
    }
  }
  return out;
}

void SkipLog::add(const std::string& reason, const std::string& detail) {
  ++counts_[reason];
  if (examples_.size() < kMaxExamples) examples_.push_back(detail + ": " + reason);
}

int SkipLog::total() const {
  int n = 0;
  for (const auto& [reason, count] : counts_) n += count;
  return n;
}

int SkipLog::count(const std::string& reason) const {
  const auto it = counts_.find(reason);
  return it == counts_.end() ? 0 : it->second;
}

void SkipLog::merge(const SkipLog& other) {
  for (const auto& [reason, count] : other.counts_) counts_[reason] += count;
  for (const std::string& e : other.examples_)
    if (examples_.size() < kMaxExamples) examples_.push_back(e);
}

bool PoseHistory::add(const StampedPose& pose) {
  if (!std::isfinite(pose.t) || !pose.world_T_body.matrix().allFinite()) return false;
  if (poses_.empty() || pose.t > poses_.back().t) {
    poses_.push_back(pose);
    return true;
  }
  const auto it = std::lower_bound(poses_.begin(), poses_.end(), pose.t,
                                   [](const StampedPose& p, double t) { return p.t < t; });
  if (it != poses_.end() && it->t == pose.t) return false;
  poses_.insert(it, pose);
  return true;
}

std::optional<Eigen::Isometry3d> PoseHistory::at(double t, double max_gap) const {
  if (poses_.empty() || !std::isfinite(t) || t < poses_.front().t || t > poses_.back().t)
    return std::nullopt;
  // First pose with time >= t.
  const auto hi = std::lower_bound(poses_.begin(), poses_.end(), t,
                                   [](const StampedPose& p, double tt) { return p.t < tt; });
  if (hi->t == t) return hi->world_T_body;
  const auto lo = hi - 1;
  if (hi->t - lo->t > max_gap) return std::nullopt;
  const double a = (t - lo->t) / (hi->t - lo->t);
  const Eigen::Quaterniond q0(lo->world_T_body.rotation()), q1(hi->world_T_body.rotation());
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = q0.slerp(a, q1).normalized().toRotationMatrix();
  out.translation() =
      (1.0 - a) * lo->world_T_body.translation() + a * hi->world_T_body.translation();
  return out;
}

}  // namespace racer::datasets
