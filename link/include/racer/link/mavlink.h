#pragma once
// MAVLink v2 framing, written from the protocol specification
// (https://mavlink.io/en/guide/serialization.html):
//
//   STX=0xFD | len | incompat_flags | compat_flags | seq | sysid | compid | msgid (24 bit LE)
//   | payload (len bytes) | checksum (16 bit LE) [| signature (13 bytes) if incompat & 0x01]
//
// The checksum is CRC-16/MCRF4XX (X.25 polynomial 0x1021 reflected, init 0xFFFF) over every
// byte after STX up to the end of the payload, followed by the message's CRC_EXTRA byte. v2
// senders drop trailing zero bytes of the payload (keeping at least one); receivers zero-fill
// back to the message's full length. Signed frames are not supported: any incompatibility flag
// makes the frame unsupported (counted and skipped), as the specification requires for flags a
// receiver does not understand.

#include <cstddef>
#include <cstdint>
#include <map>
#include <utility>
#include <vector>

namespace racer::link {

constexpr std::uint8_t kMavlinkV2Stx = 0xFD;
constexpr std::size_t kMavlinkHeaderLength = 10;  ///< STX .. msgid
constexpr std::size_t kMavlinkChecksumLength = 2;
constexpr std::size_t kMavlinkSignatureLength = 13;
constexpr std::size_t kMavlinkMaxPayload = 255;
constexpr std::size_t kMavlinkMaxFrame =
    kMavlinkHeaderLength + kMavlinkMaxPayload + kMavlinkChecksumLength + kMavlinkSignatureLength;
constexpr std::uint8_t kMavlinkIncompatSigned = 0x01;

/// CRC-16/MCRF4XX accumulation of one byte (the MAVLink "x25" checksum).
std::uint16_t crcAccumulate(std::uint8_t byte, std::uint16_t crc);
/// CRC-16/MCRF4XX of a buffer, starting from `crc` (0xFFFF for a fresh checksum).
std::uint16_t crcCalculate(const std::uint8_t* data, std::size_t length,
                           std::uint16_t crc = 0xFFFF);

/// Static description of a message the codec knows.
struct MessageInfo {
  std::uint32_t id = 0;
  const char* name = "";
  std::uint8_t crc_extra = 0;
  std::uint8_t min_length = 0;  ///< payload bytes without extension fields (MAVLink 1 length)
  std::uint8_t max_length = 0;  ///< payload bytes with every extension field
};
/// nullptr for a message id the codec does not know.
const MessageInfo* findMessageInfo(std::uint32_t id);
/// Every message the codec knows, sorted by id.
const std::vector<MessageInfo>& knownMessages();

/// One decoded frame. `payload` is zero-filled to the message's max_length (for known ids).
struct Frame {
  std::uint8_t incompat_flags = 0;
  std::uint8_t compat_flags = 0;
  std::uint8_t seq = 0;
  std::uint8_t sysid = 0;
  std::uint8_t compid = 0;
  std::uint32_t msgid = 0;
  std::uint8_t wire_length = 0;  ///< payload bytes on the wire (after truncation)
  std::uint16_t checksum = 0;
  std::vector<std::uint8_t> payload;
};

/// Encodes one v2 frame (trailing zeros truncated) and appends it to `out`. `payload` holds the
/// message's full serialised payload (max_length bytes). Returns false (nothing appended) for an
/// unknown id or a payload longer than 255 bytes.
bool encodeFrame(std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid, std::uint32_t msgid,
                 const std::uint8_t* payload, std::size_t payload_length,
                 std::vector<std::uint8_t>* out);

/// Link statistics of a parser.
struct ParserStats {
  std::uint64_t bytes = 0;          ///< bytes pushed
  std::uint64_t frames = 0;         ///< good frames of known messages delivered
  std::uint64_t garbage_bytes = 0;  ///< bytes skipped while looking for STX
  std::uint64_t crc_errors = 0;     ///< frames of known ids whose checksum did not match
  /// Complete frames (or noise looking like one) of ids the codec does not know.
  std::uint64_t unknown_ids = 0;
  std::uint64_t unsupported = 0;     ///< frames with incompatibility flags (e.g. signed)
  std::uint64_t length_errors = 0;   ///< known ids with a payload of 0 or > max_length bytes
  std::uint64_t truncated = 0;       ///< incomplete frames abandoned at endOfPacket()
  std::uint64_t sequence_gaps = 0;   ///< number of gaps in seq over all (sysid, compid)
  std::uint64_t frames_dropped = 0;  ///< frames lost according to seq over all senders
};

/// Streaming v2 parser: push bytes in any chunking, get whole verified frames out. After a bad
/// checksum or an unknown id (which cannot be verified) it drops only the STX byte and rescans,
/// so a good frame that starts inside a corrupted one is still found. Work per pushed byte is
/// bounded (no stall on any input).
class Parser {
 public:
  /// Appends every frame completed by these bytes to `frames` (not cleared). A good frame
  /// behind noise that looks like a long header is delivered once enough bytes arrived to reject
  /// the fake one (at most one maximum frame later), or at endOfPacket().
  void push(const std::uint8_t* data, std::size_t length, std::vector<Frame>* frames);
  /// Tells the parser that the bytes so far were one whole packet (a UDP datagram carries whole
  /// frames): an incomplete frame left at the end is abandoned (counted as truncated) and the
  /// bytes after its STX are rescanned, so nothing waits for bytes that will never come.
  void endOfPacket(std::vector<Frame>* frames);

  const ParserStats& stats() const { return stats_; }
  /// Frames dropped per (sysid, compid) according to their sequence numbers.
  const std::map<std::pair<std::uint8_t, std::uint8_t>, std::uint64_t>& droppedPerSender() const {
    return dropped_per_sender_;
  }

 private:
  /// Tries to take one frame from the front of buffer_; false when more bytes are needed.
  bool parseOne(std::vector<Frame>* frames);
  void noteSequence(std::uint8_t sysid, std::uint8_t compid, std::uint8_t seq);

  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;  ///< first unconsumed byte of buffer_
  ParserStats stats_;
  std::map<std::pair<std::uint8_t, std::uint8_t>, std::uint8_t> last_seq_;
  std::map<std::pair<std::uint8_t, std::uint8_t>, std::uint64_t> dropped_per_sender_;
};

}  // namespace racer::link
