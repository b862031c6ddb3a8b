#pragma once
// In-memory packet transport for deterministic link tests: two ends of a pipe of packets.

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "racer/link/transport.h"

namespace racer::link::testing {

struct PacketQueue {
  std::deque<std::vector<std::uint8_t>> packets;
};

class MemoryTransport : public Transport {
 public:
  MemoryTransport(std::shared_ptr<PacketQueue> in, std::shared_ptr<PacketQueue> out)
      : in_(std::move(in)), out_(std::move(out)) {}
  bool send(const std::uint8_t* data, std::size_t length) override {
    if (broken) return false;
    out_->packets.emplace_back(data, data + length);
    return true;
  }
  long receive(std::uint8_t* buffer, std::size_t capacity, int) override {
    if (in_->packets.empty()) return 0;
    std::vector<std::uint8_t> packet = std::move(in_->packets.front());
    in_->packets.pop_front();
    const std::size_t n = std::min(capacity, packet.size());
    std::copy(packet.begin(), packet.begin() + static_cast<std::ptrdiff_t>(n), buffer);
    return static_cast<long>(n);
  }
  std::string describe() const override { return "memory"; }
  bool packetized() const override { return true; }
  bool broken = false;  ///< sends fail while true

 private:
  std::shared_ptr<PacketQueue> in_, out_;
};

/// Two connected ends: a.send -> b.receive and b.send -> a.receive.
struct MemoryLink {
  std::shared_ptr<PacketQueue> a_to_b = std::make_shared<PacketQueue>();
  std::shared_ptr<PacketQueue> b_to_a = std::make_shared<PacketQueue>();
  MemoryTransport a{b_to_a, a_to_b};
  MemoryTransport b{a_to_b, b_to_a};
};

}  // namespace racer::link::testing
