#pragma once
// In-memory packet transport for deterministic link tests: two ends of a pipe of packets.

#include <deque>
#include <memory>
#include <random>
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
    if (rng_) {
      // A bad link: the packet "left" (send succeeds) but may be lost or get one bit flipped.
      std::uniform_real_distribution<double> u(0.0, 1.0);
      if (u(*rng_) < drop_probability) {
        ++dropped;
        return true;
      }
      std::vector<std::uint8_t> packet(data, data + length);
      if (u(*rng_) < corrupt_probability) {
        std::uniform_int_distribution<std::size_t> bit(0, 8 * length - 1);
        const std::size_t b = bit(*rng_);
        packet[b / 8] ^= static_cast<std::uint8_t>(1u << (b % 8));
        ++corrupted;
      }
      out_->packets.push_back(std::move(packet));
      return true;
    }
    out_->packets.emplace_back(data, data + length);
    return true;
  }
  /// Makes sends lossy (seeded): each packet is dropped with drop_p, else one bit is flipped
  /// with corrupt_p.
  void makeLossy(double drop_p, double corrupt_p, unsigned seed) {
    drop_probability = drop_p;
    corrupt_probability = corrupt_p;
    rng_ = std::make_unique<std::mt19937>(seed);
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
  double drop_probability = 0.0;
  double corrupt_probability = 0.0;
  std::uint64_t dropped = 0;    ///< packets lost by makeLossy
  std::uint64_t corrupted = 0;  ///< packets with a flipped bit

 private:
  std::shared_ptr<PacketQueue> in_, out_;
  std::unique_ptr<std::mt19937> rng_;
};

/// Two connected ends: a.send -> b.receive and b.send -> a.receive.
struct MemoryLink {
  std::shared_ptr<PacketQueue> a_to_b = std::make_shared<PacketQueue>();
  std::shared_ptr<PacketQueue> b_to_a = std::make_shared<PacketQueue>();
  MemoryTransport a{b_to_a, a_to_b};
  MemoryTransport b{a_to_b, b_to_a};
};

}  // namespace racer::link::testing
