#include "racer/link/mavlink.h"

#include <algorithm>

#include "racer/link/messages.h"

namespace racer::link {

std::uint16_t crcAccumulate(std::uint8_t byte, std::uint16_t crc) {
  // CRC-16/MCRF4XX, byte-wise form of the MAVLink specification (checksum.h).
  std::uint8_t tmp = byte ^ static_cast<std::uint8_t>(crc & 0xFF);
  tmp ^= static_cast<std::uint8_t>(tmp << 4);
  return static_cast<std::uint16_t>((crc >> 8) ^ (static_cast<std::uint16_t>(tmp) << 8) ^
                                    (static_cast<std::uint16_t>(tmp) << 3) ^ (tmp >> 4));
}

std::uint16_t crcCalculate(const std::uint8_t* data, std::size_t length, std::uint16_t crc) {
  for (std::size_t i = 0; i < length; ++i) crc = crcAccumulate(data[i], crc);
  return crc;
}

namespace {

template <typename M>
MessageInfo infoOf(const char* name) {
  return MessageInfo{M::kId, name, M::kCrcExtra, M::kMinLength, M::kMaxLength};
}

}  // namespace

const std::vector<MessageInfo>& knownMessages() {
  static const std::vector<MessageInfo> table = {
      infoOf<Heartbeat>("HEARTBEAT"),
      infoOf<AttitudeQuaternion>("ATTITUDE_QUATERNION"),
      infoOf<LocalPositionNed>("LOCAL_POSITION_NED"),
      infoOf<CommandLong>("COMMAND_LONG"),
      infoOf<CommandAck>("COMMAND_ACK"),
      infoOf<SetAttitudeTarget>("SET_ATTITUDE_TARGET"),
      infoOf<SetPositionTargetLocalNed>("SET_POSITION_TARGET_LOCAL_NED"),
      infoOf<HighresImu>("HIGHRES_IMU"),
      infoOf<Timesync>("TIMESYNC"),
      infoOf<Odometry>("ODOMETRY"),
  };
  return table;
}

const MessageInfo* findMessageInfo(std::uint32_t id) {
  const auto& table = knownMessages();
  auto it = std::lower_bound(table.begin(), table.end(), id,
                             [](const MessageInfo& info, std::uint32_t v) { return info.id < v; });
  return (it != table.end() && it->id == id) ? &*it : nullptr;
}

bool encodeFrame(std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid, std::uint32_t msgid,
                 const std::uint8_t* payload, std::size_t payload_length,
                 std::vector<std::uint8_t>* out) {
  const MessageInfo* info = findMessageInfo(msgid);
  if (info == nullptr || payload_length > kMavlinkMaxPayload) return false;
  // v2 truncation: drop trailing zeros, but keep at least one payload byte.
  std::size_t length = payload_length;
  while (length > 1 && payload[length - 1] == 0) --length;
  const std::size_t begin = out->size();
  out->push_back(kMavlinkV2Stx);
  out->push_back(static_cast<std::uint8_t>(length));
  out->push_back(0);  // incompat_flags: not signed
  out->push_back(0);  // compat_flags
  out->push_back(seq);
  out->push_back(sysid);
  out->push_back(compid);
  out->push_back(static_cast<std::uint8_t>(msgid & 0xFF));
  out->push_back(static_cast<std::uint8_t>((msgid >> 8) & 0xFF));
  out->push_back(static_cast<std::uint8_t>((msgid >> 16) & 0xFF));
  out->insert(out->end(), payload, payload + length);
  std::uint16_t crc = crcCalculate(out->data() + begin + 1, kMavlinkHeaderLength - 1 + length);
  crc = crcAccumulate(info->crc_extra, crc);
  out->push_back(static_cast<std::uint8_t>(crc & 0xFF));
  out->push_back(static_cast<std::uint8_t>(crc >> 8));
  return true;
}

void Parser::push(const std::uint8_t* data, std::size_t length, std::vector<Frame>* frames) {
  stats_.bytes += length;
  buffer_.insert(buffer_.end(), data, data + length);
  while (parseOne(frames)) {
  }
  // Compact: everything before start_ is consumed. The buffer never holds more than one
  // incomplete frame (<= kMavlinkMaxFrame bytes) after parseOne returns false.
  buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
  start_ = 0;
}

void Parser::endOfPacket(std::vector<Frame>* frames) {
  while (parseOne(frames)) {
  }
  while (start_ < buffer_.size()) {
    // parseOne stopped at an STX whose frame is incomplete (garbage is skipped by parseOne).
    ++stats_.truncated;
    ++start_;
    while (parseOne(frames)) {
    }
  }
  buffer_.clear();
  start_ = 0;
}

bool Parser::parseOne(std::vector<Frame>* frames) {
  // Skip to the next STX.
  while (start_ < buffer_.size() && buffer_[start_] != kMavlinkV2Stx) {
    ++start_;
    ++stats_.garbage_bytes;
  }
  const std::size_t available = buffer_.size() - start_;
  if (available < kMavlinkHeaderLength) return false;
  const std::uint8_t* h = buffer_.data() + start_;
  const std::uint8_t length = h[1];
  const std::uint8_t incompat = h[2];
  const std::size_t signature = (incompat & kMavlinkIncompatSigned) ? kMavlinkSignatureLength : 0;
  const std::size_t frame_length =
      kMavlinkHeaderLength + length + kMavlinkChecksumLength + signature;
  if (available < frame_length) return false;
  const std::uint32_t msgid = static_cast<std::uint32_t>(h[7]) |
                              (static_cast<std::uint32_t>(h[8]) << 8) |
                              (static_cast<std::uint32_t>(h[9]) << 16);
  const MessageInfo* info = findMessageInfo(msgid);
  if (info == nullptr) {
    // Without CRC_EXTRA the frame cannot be verified, so it may as well be noise: rescan from
    // the next byte, so that noise posing as a long unknown frame never swallows a good frame.
    ++stats_.unknown_ids;
    ++start_;
    return true;
  }
  const std::uint16_t received = static_cast<std::uint16_t>(
      h[kMavlinkHeaderLength + length] | (h[kMavlinkHeaderLength + length + 1] << 8));
  std::uint16_t crc = crcCalculate(h + 1, kMavlinkHeaderLength - 1 + length);
  crc = crcAccumulate(info->crc_extra, crc);
  if (crc != received) {
    // Resynchronise: the STX may have been noise; a real frame can start after it.
    ++stats_.crc_errors;
    ++start_;
    return true;
  }
  if (incompat != 0) {
    ++stats_.unsupported;
    start_ += frame_length;
    return true;
  }
  // v2 truncation keeps at least one payload byte: a zero-length payload is malformed (a
  // HEARTBEAT of length 0 with a valid checksum was delivered; found by mavlink_parser_fuzz).
  if (length == 0 || length > info->max_length) {
    ++stats_.length_errors;
    start_ += frame_length;
    return true;
  }
  Frame frame;
  frame.incompat_flags = incompat;
  frame.compat_flags = h[3];
  frame.seq = h[4];
  frame.sysid = h[5];
  frame.compid = h[6];
  frame.msgid = msgid;
  frame.wire_length = length;
  frame.checksum = received;
  frame.payload.assign(info->max_length, 0);  // zero-fill truncated bytes
  std::copy(h + kMavlinkHeaderLength, h + kMavlinkHeaderLength + length, frame.payload.begin());
  noteSequence(frame.sysid, frame.compid, frame.seq);
  ++stats_.frames;
  frames->push_back(std::move(frame));
  start_ += frame_length;
  return true;
}

void Parser::noteSequence(std::uint8_t sysid, std::uint8_t compid, std::uint8_t seq) {
  const auto key = std::make_pair(sysid, compid);
  auto it = last_seq_.find(key);
  if (it != last_seq_.end()) {
    // seq wraps at 256: frames between the last and this one were lost.
    const std::uint8_t gap = static_cast<std::uint8_t>(seq - it->second - 1);
    if (gap != 0) {
      ++stats_.sequence_gaps;
      stats_.frames_dropped += gap;
      dropped_per_sender_[key] += gap;
    }
    it->second = seq;
  } else {
    last_seq_.emplace(key, seq);
    dropped_per_sender_.emplace(key, 0);
  }
}

}  // namespace racer::link
