#pragma once
// Byte transports for MAVLink: UDP (IPv4, bind + peer) and serial (termios, raw 8N1). Both are
// non-blocking; receive() waits at most `timeout_ms` with poll(2).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

namespace racer::link {

class Transport {
 public:
  virtual ~Transport() = default;
  /// Sends all bytes (one datagram for UDP). False on error or when no peer is known yet.
  virtual bool send(const std::uint8_t* data, std::size_t length) = 0;
  /// Receives up to `capacity` bytes, waiting at most timeout_ms (0: do not wait). Returns the
  /// number of bytes (0 when nothing arrived in time), -1 on error.
  virtual long receive(std::uint8_t* buffer, std::size_t capacity, int timeout_ms) = 0;
  /// Human-readable endpoint, e.g. "udp://127.0.0.1:14540".
  virtual std::string describe() const = 0;
  /// True when each receive() returns one whole packet of whole frames (UDP datagrams).
  virtual bool packetized() const { return false; }
};

struct UdpOptions {
  std::string bind_address = "0.0.0.0";  ///< IPv4 dotted quad
  int bind_port = 0;                     ///< 0: ephemeral
  std::string peer_address;              ///< empty: learn the peer from the first datagram
  int peer_port = 0;
};

class UdpTransport : public Transport {
 public:
  /// Throws std::runtime_error with the reason (address, errno text) when bind fails.
  explicit UdpTransport(const UdpOptions& options);
  ~UdpTransport() override;
  UdpTransport(const UdpTransport&) = delete;
  UdpTransport& operator=(const UdpTransport&) = delete;

  bool send(const std::uint8_t* data, std::size_t length) override;
  long receive(std::uint8_t* buffer, std::size_t capacity, int timeout_ms) override;
  std::string describe() const override;
  bool packetized() const override { return true; }
  /// The bound local port (useful after binding port 0).
  int localPort() const;
  bool hasPeer() const { return has_peer_; }

 private:
  int fd_ = -1;
  bool has_peer_ = false;
  bool learn_peer_ = false;
  std::uint32_t peer_address_ = 0;  ///< network byte order
  std::uint16_t peer_port_ = 0;     ///< network byte order
  UdpOptions options_;
};

struct SerialOptions {
  std::string device;  ///< e.g. /dev/ttyACM0
  int baud = 921600;   ///< one of the standard termios rates 9600 .. 4000000
};

class SerialTransport : public Transport {
 public:
  /// Throws std::runtime_error when the device cannot be opened or the baud rate is not a
  /// supported termios rate.
  explicit SerialTransport(const SerialOptions& options);
  ~SerialTransport() override;
  SerialTransport(const SerialTransport&) = delete;
  SerialTransport& operator=(const SerialTransport&) = delete;

  bool send(const std::uint8_t* data, std::size_t length) override;
  long receive(std::uint8_t* buffer, std::size_t capacity, int timeout_ms) override;
  std::string describe() const override;

 private:
  int fd_ = -1;
  SerialOptions options_;
};

/// True when `baud` is a rate SerialTransport accepts.
bool isSupportedBaud(int baud);

/// A parsed link URL:
///   udp://ADDR:PORT      bind ADDR:PORT, reply to whoever sends first (PX4 SITL 14540 style)
///   udpout://ADDR:PORT   bind an ephemeral port, send to ADDR:PORT
///   serial:DEVICE:BAUD   serial port, e.g. serial:/dev/ttyACM0:921600
struct LinkEndpoint {
  enum class Kind { kUdp, kSerial };
  Kind kind = Kind::kUdp;
  UdpOptions udp;
  SerialOptions serial;
};
/// False with a one-line reason for a malformed URL.
bool parseLinkEndpoint(const std::string& url, LinkEndpoint* endpoint, std::string* why);
/// Opens the transport of an endpoint (throws std::runtime_error like the constructors).
std::unique_ptr<Transport> openTransport(const LinkEndpoint& endpoint);

}  // namespace racer::link
