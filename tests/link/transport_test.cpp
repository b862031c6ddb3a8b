#include "racer/link/transport.h"

#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "racer/link/messages.h"

namespace racer::link {
namespace {

// Bounded waits for loopback delivery: generous so a loaded CI machine does not flake, but a
// broken transport fails in well under a second per call.
constexpr int kReceiveTimeoutMs = 500;

TEST(Udp, LoopbackBothWaysWithLearnedPeer) {
  UdpOptions server_options;
  server_options.bind_address = "127.0.0.1";
  server_options.bind_port = 0;  // ephemeral; no peer: learn it
  UdpTransport server(server_options);
  ASSERT_GT(server.localPort(), 0);
  EXPECT_FALSE(server.hasPeer());
  const std::uint8_t nothing[1] = {0};
  EXPECT_FALSE(server.send(nothing, 1));  // no peer yet

  UdpOptions client_options;
  client_options.bind_address = "127.0.0.1";
  client_options.peer_address = "127.0.0.1";
  client_options.peer_port = server.localPort();
  UdpTransport client(client_options);

  std::vector<std::uint8_t> frame;
  Heartbeat hb;
  hb.type = kMavTypeQuadrotor;
  encodeMessage(hb, 3, 1, 1, &frame);
  ASSERT_TRUE(client.send(frame.data(), frame.size()));
  std::uint8_t buffer[512];
  const long n = server.receive(buffer, sizeof buffer, kReceiveTimeoutMs);
  ASSERT_EQ(n, static_cast<long>(frame.size()));
  EXPECT_EQ(std::memcmp(buffer, frame.data(), frame.size()), 0);
  EXPECT_TRUE(server.hasPeer());
  EXPECT_TRUE(server.packetized());

  const std::uint8_t reply[3] = {7, 8, 9};
  ASSERT_TRUE(server.send(reply, 3));
  ASSERT_EQ(client.receive(buffer, sizeof buffer, kReceiveTimeoutMs), 3);
  EXPECT_EQ(buffer[2], 9);
  EXPECT_NE(server.describe().find("127.0.0.1"), std::string::npos);
}

TEST(Udp, ReceiveTimesOutWithZero) {
  UdpOptions options;
  options.bind_address = "127.0.0.1";
  UdpTransport udp(options);
  std::uint8_t buffer[16];
  EXPECT_EQ(udp.receive(buffer, sizeof buffer, 0), 0);
  EXPECT_EQ(udp.receive(buffer, sizeof buffer, 5), 0);  // bounded poll, nothing sent
}

TEST(Udp, BadOptionsThrowWithReason) {
  UdpOptions options;
  options.bind_address = "not-an-ip";
  EXPECT_THROW(UdpTransport{options}, std::runtime_error);
  UdpOptions first;
  first.bind_address = "127.0.0.1";
  UdpTransport bound(first);
  UdpOptions second = first;
  second.bind_port = bound.localPort();  // already in use
  try {
    UdpTransport clash(second);
    FAIL() << "binding a used port must throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bind"), std::string::npos);
  }
}

TEST(Endpoint, ParsesUdpUdpoutAndSerial) {
  LinkEndpoint e;
  std::string why;
  ASSERT_TRUE(parseLinkEndpoint("udp://127.0.0.1:14540", &e, &why)) << why;
  EXPECT_EQ(e.kind, LinkEndpoint::Kind::kUdp);
  EXPECT_EQ(e.udp.bind_address, "127.0.0.1");
  EXPECT_EQ(e.udp.bind_port, 14540);
  EXPECT_TRUE(e.udp.peer_address.empty());
  ASSERT_TRUE(parseLinkEndpoint("udp://:14540", &e, &why)) << why;
  EXPECT_EQ(e.udp.bind_address, "0.0.0.0");
  ASSERT_TRUE(parseLinkEndpoint("udpout://192.168.1.10:14580", &e, &why)) << why;
  EXPECT_EQ(e.udp.peer_address, "192.168.1.10");
  EXPECT_EQ(e.udp.peer_port, 14580);
  EXPECT_EQ(e.udp.bind_port, 0);
  ASSERT_TRUE(parseLinkEndpoint("serial:/dev/ttyACM0:921600", &e, &why)) << why;
  EXPECT_EQ(e.kind, LinkEndpoint::Kind::kSerial);
  EXPECT_EQ(e.serial.device, "/dev/ttyACM0");
  EXPECT_EQ(e.serial.baud, 921600);

  for (const char* bad : {"udp://127.0.0.1", "udp://host:14540", "udp://1.2.3.4:99999",
                          "udpout://1.2.3.4:0", "serial:/dev/ttyS0", "serial:/dev/ttyS0:12345",
                          "serial::57600", "tcp://1.2.3.4:5760", ""}) {
    EXPECT_FALSE(parseLinkEndpoint(bad, &e, &why)) << bad;
    EXPECT_NE(why.find("--mavlink"), std::string::npos) << why;
  }
}

TEST(Serial, PtyPairCarriesFramesBothWays) {
  int master = -1, slave = -1;
  char name[256] = {};
  ASSERT_EQ(openpty(&master, &slave, name, nullptr, nullptr), 0);
  // Raw master side so the line discipline does not translate bytes.
  termios tio{};
  ASSERT_EQ(tcgetattr(master, &tio), 0);
  cfmakeraw(&tio);
  ASSERT_EQ(tcsetattr(master, TCSANOW, &tio), 0);

  SerialOptions options;
  options.device = name;
  options.baud = 115200;
  SerialTransport serial(options);
  EXPECT_EQ(serial.describe(), std::string("serial:") + name + ":115200");
  EXPECT_FALSE(serial.packetized());

  std::vector<std::uint8_t> frame;
  CommandLong command;
  command.command = kMavCmdComponentArmDisarm;
  command.param[0] = 1.0f;
  encodeMessage(command, 0, 1, 191, &frame);
  // 0x0A / 0x0D / 0x11 in MAVLink bytes must survive (no ICRNL / IXON on a raw port).
  frame.push_back(0x0D);
  frame.push_back(0x0A);
  frame.push_back(0x11);
  ASSERT_TRUE(serial.send(frame.data(), frame.size()));
  std::vector<std::uint8_t> got(frame.size());
  std::size_t have = 0;
  for (int tries = 0; tries < 20 && have < got.size(); ++tries) {
    pollfd pfd{master, POLLIN, 0};
    ASSERT_GE(poll(&pfd, 1, kReceiveTimeoutMs), 0);
    const ssize_t n = read(master, got.data() + have, got.size() - have);
    if (n > 0) have += static_cast<std::size_t>(n);
  }
  ASSERT_EQ(have, frame.size());
  EXPECT_EQ(got, frame);

  ASSERT_EQ(write(master, frame.data(), frame.size()), static_cast<ssize_t>(frame.size()));
  std::vector<std::uint8_t> back;
  std::uint8_t buffer[512];
  for (int tries = 0; tries < 20 && back.size() < frame.size(); ++tries) {
    const long n = serial.receive(buffer, sizeof buffer, kReceiveTimeoutMs);
    ASSERT_GE(n, 0);
    back.insert(back.end(), buffer, buffer + n);
  }
  EXPECT_EQ(back, frame);
  close(slave);
  close(master);
}

TEST(Serial, BadDeviceAndBaudThrow) {
  SerialOptions options;
  options.device = "/nonexistent/tty";
  EXPECT_THROW(SerialTransport{options}, std::runtime_error);
  options.baud = 12345;
  EXPECT_THROW(SerialTransport{options}, std::runtime_error);
  EXPECT_TRUE(isSupportedBaud(57600));
  EXPECT_FALSE(isSupportedBaud(12345));
}

}  // namespace
}  // namespace racer::link
