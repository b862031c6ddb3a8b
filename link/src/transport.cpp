#include "racer/link/transport.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace racer::link {
namespace {

std::string errnoText() { return std::strerror(errno); }

bool parseIpv4(const std::string& text, std::uint32_t* address_be) {
  in_addr addr{};
  if (inet_pton(AF_INET, text.c_str(), &addr) != 1) return false;
  *address_be = addr.s_addr;
  return true;
}

/// Waits until fd is readable; >0 readable, 0 timeout, <0 error.
int waitReadable(int fd, int timeout_ms) {
  pollfd pfd{fd, POLLIN, 0};
  for (;;) {
    const int r = ::poll(&pfd, 1, timeout_ms);
    if (r < 0 && errno == EINTR) continue;
    return r;
  }
}

bool parsePort(const std::string& text, int* port) {
  if (text.empty() || text.size() > 5) return false;
  for (char c : text)
    if (c < '0' || c > '9') return false;
  *port = std::stoi(text);
  return *port <= 65535;
}

}  // namespace

// ---------------------------------------------------------------------------------------- UDP

UdpTransport::UdpTransport(const UdpOptions& options) : options_(options) {
  std::uint32_t bind_be = 0;
  if (!parseIpv4(options.bind_address, &bind_be))
    throw std::runtime_error("udp: bad bind address '" + options.bind_address + "'");
  if (options.bind_port < 0 || options.bind_port > 65535)
    throw std::runtime_error("udp: bad bind port " + std::to_string(options.bind_port));
  if (!options.peer_address.empty()) {
    if (!parseIpv4(options.peer_address, &peer_address_) || options.peer_port <= 0 ||
        options.peer_port > 65535)
      throw std::runtime_error("udp: bad peer '" + options.peer_address + ":" +
                               std::to_string(options.peer_port) + "'");
    peer_port_ = htons(static_cast<std::uint16_t>(options.peer_port));
    has_peer_ = true;
  } else {
    learn_peer_ = true;
  }
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error("udp: socket: " + errnoText());
  sockaddr_in local{};
  local.sin_family = AF_INET;
  local.sin_addr.s_addr = bind_be;
  local.sin_port = htons(static_cast<std::uint16_t>(options.bind_port));
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&local), sizeof local) != 0) {
    const std::string why = errnoText();
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error("udp: bind " + options.bind_address + ":" +
                             std::to_string(options.bind_port) + ": " + why);
  }
}

UdpTransport::~UdpTransport() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpTransport::send(const std::uint8_t* data, std::size_t length) {
  if (!has_peer_) return false;
  sockaddr_in peer{};
  peer.sin_family = AF_INET;
  peer.sin_addr.s_addr = peer_address_;
  peer.sin_port = peer_port_;
  const ssize_t n = ::sendto(fd_, data, length, MSG_NOSIGNAL,
                             reinterpret_cast<const sockaddr*>(&peer), sizeof peer);
  return n == static_cast<ssize_t>(length);
}

long UdpTransport::receive(std::uint8_t* buffer, std::size_t capacity, int timeout_ms) {
  const int ready = waitReadable(fd_, timeout_ms);
  if (ready <= 0) return ready;
  sockaddr_in from{};
  socklen_t from_length = sizeof from;
  const ssize_t n =
      ::recvfrom(fd_, buffer, capacity, 0, reinterpret_cast<sockaddr*>(&from), &from_length);
  if (n < 0) return (errno == EAGAIN || errno == EWOULDBLOCK) ? 0 : -1;
  if (learn_peer_ && !has_peer_) {
    peer_address_ = from.sin_addr.s_addr;
    peer_port_ = from.sin_port;
    has_peer_ = true;
  }
  return n;
}

int UdpTransport::localPort() const {
  sockaddr_in local{};
  socklen_t length = sizeof local;
  if (::getsockname(fd_, reinterpret_cast<sockaddr*>(&local), &length) != 0) return -1;
  return ntohs(local.sin_port);
}

std::string UdpTransport::describe() const {
  std::string text = "udp://" + options_.bind_address + ":" + std::to_string(localPort());
  if (has_peer_) {
    char peer[INET_ADDRSTRLEN] = {};
    in_addr addr{};
    addr.s_addr = peer_address_;
    inet_ntop(AF_INET, &addr, peer, sizeof peer);
    text += " -> " + std::string(peer) + ":" + std::to_string(ntohs(peer_port_));
  }
  return text;
}

// ------------------------------------------------------------------------------------- serial

namespace {

speed_t termiosSpeed(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 500000:
      return B500000;
    case 921600:
      return B921600;
    case 1000000:
      return B1000000;
    case 1500000:
      return B1500000;
    case 2000000:
      return B2000000;
    case 3000000:
      return B3000000;
    case 4000000:
      return B4000000;
    default:
      return B0;
  }
}

}  // namespace

bool isSupportedBaud(int baud) { return termiosSpeed(baud) != B0; }

SerialTransport::SerialTransport(const SerialOptions& options) : options_(options) {
  const speed_t speed = termiosSpeed(options.baud);
  if (speed == B0)
    throw std::runtime_error("serial: unsupported baud rate " + std::to_string(options.baud));
  fd_ = ::open(options.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw std::runtime_error("serial: open " + options.device + ": " + errnoText());
  termios tio{};
  if (::tcgetattr(fd_, &tio) != 0) {
    const std::string why = errnoText();
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error("serial: " + options.device + " is not a tty: " + why);
  }
  // Raw 8N1, no flow control, no echo, no line processing: MAVLink is binary.
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~(CSTOPB | PARENB | CRTSCTS);
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  ::cfsetispeed(&tio, speed);
  ::cfsetospeed(&tio, speed);
  if (::tcsetattr(fd_, TCSANOW, &tio) != 0) {
    const std::string why = errnoText();
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error("serial: configure " + options.device + ": " + why);
  }
}

SerialTransport::~SerialTransport() {
  if (fd_ >= 0) ::close(fd_);
}

bool SerialTransport::send(const std::uint8_t* data, std::size_t length) {
  std::size_t sent = 0;
  int waits = 0;
  constexpr int kMaxWaits = 10;  // bounded: never stall the control loop
  constexpr int kWriteWaitTimeoutMs = 5;
  while (sent < length) {
    const ssize_t n = ::write(fd_, data + sent, length - sent);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) return false;
    if (++waits > kMaxWaits) return false;
    pollfd pfd{fd_, POLLOUT, 0};
    ::poll(&pfd, 1, kWriteWaitTimeoutMs);
  }
  return true;
}

long SerialTransport::receive(std::uint8_t* buffer, std::size_t capacity, int timeout_ms) {
  const int ready = waitReadable(fd_, timeout_ms);
  if (ready <= 0) return ready;
  const ssize_t n = ::read(fd_, buffer, capacity);
  if (n < 0) return (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) ? 0 : -1;
  return n;
}

std::string SerialTransport::describe() const {
  return "serial:" + options_.device + ":" + std::to_string(options_.baud);
}

// -------------------------------------------------------------------------------- endpoints

bool parseLinkEndpoint(const std::string& url, LinkEndpoint* endpoint, std::string* why) {
  auto fail = [&](const std::string& reason) {
    if (why) *why = "--mavlink '" + url + "': " + reason;
    return false;
  };
  auto splitHostPort = [&](const std::string& rest, std::string* host, int* port) {
    const auto colon = rest.rfind(':');
    if (colon == std::string::npos) return false;
    *host = rest.substr(0, colon);
    if (host->empty()) *host = "0.0.0.0";
    std::uint32_t unused = 0;
    return parseIpv4(*host, &unused) && parsePort(rest.substr(colon + 1), port);
  };
  LinkEndpoint e;
  const std::string udp = "udp://", udpout = "udpout://", serial = "serial:";
  if (url.rfind(udp, 0) == 0) {
    e.kind = LinkEndpoint::Kind::kUdp;
    if (!splitHostPort(url.substr(udp.size()), &e.udp.bind_address, &e.udp.bind_port))
      return fail("expected udp://IPV4:PORT");
  } else if (url.rfind(udpout, 0) == 0) {
    e.kind = LinkEndpoint::Kind::kUdp;
    if (!splitHostPort(url.substr(udpout.size()), &e.udp.peer_address, &e.udp.peer_port) ||
        e.udp.peer_port == 0)
      return fail("expected udpout://IPV4:PORT");
    e.udp.bind_address = "0.0.0.0";
    e.udp.bind_port = 0;
  } else if (url.rfind(serial, 0) == 0) {
    e.kind = LinkEndpoint::Kind::kSerial;
    const std::string rest = url.substr(serial.size());
    const auto colon = rest.rfind(':');
    const std::string digits = colon == std::string::npos ? "" : rest.substr(colon + 1);
    bool numeric = !digits.empty() && digits.size() <= 7;
    for (char c : digits) numeric = numeric && c >= '0' && c <= '9';
    if (colon == std::string::npos || colon == 0 || !numeric)
      return fail("expected serial:DEVICE:BAUD");
    const int baud = std::stoi(digits);
    if (!isSupportedBaud(baud)) return fail("unsupported baud rate " + std::to_string(baud));
    e.serial.device = rest.substr(0, colon);
    e.serial.baud = baud;
  } else {
    return fail("expected udp://, udpout:// or serial:");
  }
  *endpoint = e;
  return true;
}

std::unique_ptr<Transport> openTransport(const LinkEndpoint& endpoint) {
  if (endpoint.kind == LinkEndpoint::Kind::kSerial)
    return std::make_unique<SerialTransport>(endpoint.serial);
  return std::make_unique<UdpTransport>(endpoint.udp);
}

}  // namespace racer::link
