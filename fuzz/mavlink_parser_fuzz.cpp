// libFuzzer harness for the MAVLink v2 streaming parser (racer::link). The first input byte
// picks the chunk size the rest is pushed in (so chunk boundaries are fuzzed too), and bit 7 of
// it ends the input as a UDP datagram (endOfPacket). Every delivered frame is decoded as its
// message and ODOMETRY is converted to racer conventions. Invariants are checked with
// __builtin_trap so a violation is a crash the fuzzer reports.
//
// Build by hand (needs racer core + link sources):
//   clang++ -std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined \
//     -Ilink/include -Icore/include -I/usr/include/eigen3 fuzz/mavlink_parser_fuzz.cpp \
//     link/src/mavlink.cpp link/src/messages.cpp link/src/frames.cpp \
//     link/src/offboard_client.cpp link/src/transport.cpp core/src/*.cpp -o mavlink_fuzz

#include <cstddef>
#include <cstdint>
#include <vector>

#include "racer/link/mavlink.h"
#include "racer/link/messages.h"
#include "racer/link/offboard_client.h"

namespace {

using namespace racer::link;

void check(bool ok) {
  if (!ok) __builtin_trap();
}

void decodeFrame(const Frame& frame) {
  const MessageInfo* info = findMessageInfo(frame.msgid);
  check(info != nullptr);
  check(frame.payload.size() == info->max_length);
  check(frame.wire_length <= info->max_length);
  check(frame.incompat_flags == 0);
  switch (frame.msgid) {
    case Heartbeat::kId: {
      Heartbeat m;
      check(decodeMessage(frame, &m));
      break;
    }
    case AttitudeQuaternion::kId: {
      AttitudeQuaternion m;
      check(decodeMessage(frame, &m));
      break;
    }
    case LocalPositionNed::kId: {
      LocalPositionNed m;
      check(decodeMessage(frame, &m));
      break;
    }
    case Odometry::kId: {
      Odometry m;
      check(decodeMessage(frame, &m));
      OdometrySample sample;
      odometryFromMessage(m, &sample);  // any floats (NaN, Inf) must not crash
      break;
    }
    case CommandLong::kId: {
      CommandLong m;
      check(decodeMessage(frame, &m));
      break;
    }
    case CommandAck::kId: {
      CommandAck m;
      check(decodeMessage(frame, &m));
      break;
    }
    case SetAttitudeTarget::kId: {
      SetAttitudeTarget m;
      check(decodeMessage(frame, &m));
      break;
    }
    case SetPositionTargetLocalNed::kId: {
      SetPositionTargetLocalNed m;
      check(decodeMessage(frame, &m));
      break;
    }
    case HighresImu::kId: {
      HighresImu m;
      check(decodeMessage(frame, &m));
      break;
    }
    case Timesync::kId: {
      Timesync m;
      check(decodeMessage(frame, &m));
      break;
    }
    default:
      check(false);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + (data[0] & 0x7F);
  const bool datagram = (data[0] & 0x80) != 0;
  ++data;
  --size;
  Parser parser;
  std::vector<Frame> frames;
  for (std::size_t pos = 0; pos < size; pos += chunk) {
    const std::size_t n = size - pos < chunk ? size - pos : chunk;
    parser.push(data + pos, n, &frames);
  }
  if (datagram) parser.endOfPacket(&frames);
  const ParserStats& stats = parser.stats();
  check(stats.bytes == size);
  check(stats.frames == frames.size());
  // Each delivered frame used at least a header and a checksum of the input.
  check(frames.size() * (kMavlinkHeaderLength + 1 + kMavlinkChecksumLength) <= size);
  for (const Frame& frame : frames) decodeFrame(frame);
  // Re-encoding a delivered frame reproduces a frame the parser accepts with the same payload.
  for (const Frame& frame : frames) {
    std::vector<std::uint8_t> bytes;
    check(encodeFrame(frame.seq, frame.sysid, frame.compid, frame.msgid, frame.payload.data(),
                      frame.payload.size(), &bytes));
    Parser again;
    std::vector<Frame> out;
    again.push(bytes.data(), bytes.size(), &out);
    check(out.size() == 1 && out[0].payload == frame.payload);
  }
  return 0;
}
