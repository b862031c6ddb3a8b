// Interop with an independent MAVLink implementation, node-mavlink (tests/link/node): it decodes
// every message racer encodes (the offboard client's real output included) and racer decodes
// HEARTBEAT and ODOMETRY that node-mavlink encodes. Skips only when node_modules is absent
// (scripts/install_node_deps.sh installs it).

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "memory_transport.h"
#include "racer/link/messages.h"
#include "racer/link/offboard_client.h"
#include "racer/link/sim_vehicle.h"

namespace racer::link {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path kNodeDir = RACER_LINK_NODE_DIR;

bool nodeModulesPresent() { return fs::exists(kNodeDir / "node_modules" / "node-mavlink"); }

fs::path scratchDir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("racer_link_interop_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

/// Runs node on interop.cjs; returns the exit code and fills `output` with stdout + stderr.
int runNode(const std::string& args, const fs::path& dir, std::string* output) {
  const fs::path log = dir / "node.log";
  const std::string command = std::string("\"") + RACER_NODE_EXECUTABLE + "\" \"" +
                              (kNodeDir / "interop.cjs").string() + "\" " + args + " > \"" +
                              log.string() + "\" 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(log);
  output->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

template <std::size_t N>
json floats(const std::array<float, N>& v) {
  json a = json::array();
  for (float x : v) a.push_back(std::isnan(x) ? json(nullptr) : json(static_cast<double>(x)));
  return a;
}
json number(float x) { return std::isnan(x) ? json(nullptr) : json(static_cast<double>(x)); }

/// Every field of a decoded racer frame, by its common.xml name (64-bit integers as strings:
/// JSON numbers are doubles).
json fieldsOf(const Frame& frame) {
  switch (frame.msgid) {
    case Heartbeat::kId: {
      Heartbeat m;
      decodeMessage(frame, &m);
      return {{"custom_mode", m.custom_mode},     {"type", m.type},
              {"autopilot", m.autopilot},         {"base_mode", m.base_mode},
              {"system_status", m.system_status}, {"mavlink_version", m.mavlink_version}};
    }
    case AttitudeQuaternion::kId: {
      AttitudeQuaternion m;
      decodeMessage(frame, &m);
      return {{"time_boot_ms", m.time_boot_ms},
              {"q1", number(m.q1)},
              {"q2", number(m.q2)},
              {"q3", number(m.q3)},
              {"q4", number(m.q4)},
              {"rollspeed", number(m.rollspeed)},
              {"pitchspeed", number(m.pitchspeed)},
              {"yawspeed", number(m.yawspeed)},
              {"repr_offset_q", floats(m.repr_offset_q)}};
    }
    case LocalPositionNed::kId: {
      LocalPositionNed m;
      decodeMessage(frame, &m);
      return {{"time_boot_ms", m.time_boot_ms},
              {"x", number(m.x)},
              {"y", number(m.y)},
              {"z", number(m.z)},
              {"vx", number(m.vx)},
              {"vy", number(m.vy)},
              {"vz", number(m.vz)}};
    }
    case Odometry::kId: {
      Odometry m;
      decodeMessage(frame, &m);
      return {{"time_usec", std::to_string(m.time_usec)},
              {"x", number(m.x)},
              {"y", number(m.y)},
              {"z", number(m.z)},
              {"q", floats(m.q)},
              {"vx", number(m.vx)},
              {"vy", number(m.vy)},
              {"vz", number(m.vz)},
              {"rollspeed", number(m.rollspeed)},
              {"pitchspeed", number(m.pitchspeed)},
              {"yawspeed", number(m.yawspeed)},
              {"pose_covariance", floats(m.pose_covariance)},
              {"velocity_covariance", floats(m.velocity_covariance)},
              {"frame_id", m.frame_id},
              {"child_frame_id", m.child_frame_id},
              {"reset_counter", m.reset_counter},
              {"estimator_type", m.estimator_type},
              {"quality", m.quality}};
    }
    case CommandLong::kId: {
      CommandLong m;
      decodeMessage(frame, &m);
      json j = {{"command", m.command},
                {"target_system", m.target_system},
                {"target_component", m.target_component},
                {"confirmation", m.confirmation}};
      for (int k = 0; k < 7; ++k) j["param" + std::to_string(k + 1)] = number(m.param[k]);
      return j;
    }
    case CommandAck::kId: {
      CommandAck m;
      decodeMessage(frame, &m);
      return {{"command", m.command},
              {"result", m.result},
              {"progress", m.progress},
              {"result_param2", m.result_param2},
              {"target_system", m.target_system},
              {"target_component", m.target_component}};
    }
    case SetAttitudeTarget::kId: {
      SetAttitudeTarget m;
      decodeMessage(frame, &m);
      return {{"time_boot_ms", m.time_boot_ms},
              {"q", floats(m.q)},
              {"body_roll_rate", number(m.body_roll_rate)},
              {"body_pitch_rate", number(m.body_pitch_rate)},
              {"body_yaw_rate", number(m.body_yaw_rate)},
              {"thrust", number(m.thrust)},
              {"target_system", m.target_system},
              {"target_component", m.target_component},
              {"type_mask", m.type_mask},
              {"thrust_body", floats(m.thrust_body)}};
    }
    case SetPositionTargetLocalNed::kId: {
      SetPositionTargetLocalNed m;
      decodeMessage(frame, &m);
      return {{"time_boot_ms", m.time_boot_ms},
              {"x", number(m.x)},
              {"y", number(m.y)},
              {"z", number(m.z)},
              {"vx", number(m.vx)},
              {"vy", number(m.vy)},
              {"vz", number(m.vz)},
              {"afx", number(m.afx)},
              {"afy", number(m.afy)},
              {"afz", number(m.afz)},
              {"yaw", number(m.yaw)},
              {"yaw_rate", number(m.yaw_rate)},
              {"type_mask", m.type_mask},
              {"target_system", m.target_system},
              {"target_component", m.target_component},
              {"coordinate_frame", m.coordinate_frame}};
    }
    case HighresImu::kId: {
      HighresImu m;
      decodeMessage(frame, &m);
      return {{"time_usec", std::to_string(m.time_usec)},
              {"xacc", number(m.xacc)},
              {"yacc", number(m.yacc)},
              {"zacc", number(m.zacc)},
              {"xgyro", number(m.xgyro)},
              {"ygyro", number(m.ygyro)},
              {"zgyro", number(m.zgyro)},
              {"xmag", number(m.xmag)},
              {"ymag", number(m.ymag)},
              {"zmag", number(m.zmag)},
              {"abs_pressure", number(m.abs_pressure)},
              {"diff_pressure", number(m.diff_pressure)},
              {"pressure_alt", number(m.pressure_alt)},
              {"temperature", number(m.temperature)},
              {"fields_updated", m.fields_updated},
              {"id", m.id}};
    }
    case Timesync::kId: {
      Timesync m;
      decodeMessage(frame, &m);
      return {{"tc1", std::to_string(m.tc1)},
              {"ts1", std::to_string(m.ts1)},
              {"target_system", m.target_system},
              {"target_component", m.target_component}};
    }
  }
  return json::object();
}

/// Explicit instances of every message with distinct, non-zero values in every field.
std::vector<std::uint8_t> everyMessage() {
  std::vector<std::uint8_t> bytes;
  std::uint8_t seq = 100;
  Heartbeat hb;
  hb.custom_mode = 0x01060000, hb.type = 2, hb.autopilot = 12, hb.base_mode = 157;
  hb.system_status = 4;
  encodeMessage(hb, seq++, 1, 1, &bytes);
  AttitudeQuaternion att;
  att.time_boot_ms = 4000000000u;
  att.q1 = 0.5f, att.q2 = -0.5f, att.q3 = 0.5f, att.q4 = -0.5f;
  att.rollspeed = 1.25f, att.pitchspeed = -2.125f, att.yawspeed = 3.0625f;
  att.repr_offset_q = {0.9f, 0.1f, -0.2f, 0.3f};
  encodeMessage(att, seq++, 1, 1, &bytes);
  LocalPositionNed lpn;
  lpn.time_boot_ms = 123, lpn.x = 1.5f, lpn.y = -2.5f, lpn.z = -10.0f;
  lpn.vx = 0.1f, lpn.vy = 0.2f, lpn.vz = -0.3f;
  encodeMessage(lpn, seq++, 1, 1, &bytes);
  Odometry odo;
  odo.time_usec = 0x0123456789ABCDEFULL;  // needs all 64 bits
  odo.x = 3, odo.y = -4, odo.z = -5, odo.q = {0.8f, 0.6f, 0.0f, 0.0f};
  odo.vx = 1, odo.vy = 2, odo.vz = 3, odo.rollspeed = -1, odo.pitchspeed = -2, odo.yawspeed = -3;
  for (int k = 0; k < 21; ++k) {
    odo.pose_covariance[k] = 0.01f * static_cast<float>(k + 1);
    odo.velocity_covariance[k] = -0.02f * static_cast<float>(k + 1);
  }
  odo.frame_id = kMavFrameLocalFrd, odo.child_frame_id = kMavFrameBodyFrd;
  odo.reset_counter = 9, odo.estimator_type = 6, odo.quality = -1;
  encodeMessage(odo, seq++, 1, 1, &bytes);
  CommandLong cmd;
  cmd.param = {1.5f, -2.5f, 3.5f, -4.5f, 5.5f, -6.5f, 7.5f};
  cmd.command = 511, cmd.target_system = 1, cmd.target_component = 1, cmd.confirmation = 2;
  encodeMessage(cmd, seq++, 1, 191, &bytes);
  CommandAck ack;
  ack.command = 400, ack.result = 5, ack.progress = 77, ack.result_param2 = -123456;
  ack.target_system = 1, ack.target_component = 191;
  encodeMessage(ack, seq++, 1, 1, &bytes);
  SetAttitudeTarget sat;
  sat.time_boot_ms = 999, sat.q = {0.0f, 1.0f, 0.0f, 0.0f};
  sat.body_roll_rate = 0.5f, sat.body_pitch_rate = -0.75f, sat.body_yaw_rate = 1.0f;
  sat.thrust = 0.625f, sat.target_system = 1, sat.target_component = 1, sat.type_mask = 7;
  sat.thrust_body = {0.1f, 0.2f, -0.3f};
  encodeMessage(sat, seq++, 1, 191, &bytes);
  SetPositionTargetLocalNed spt;
  spt.time_boot_ms = 5, spt.x = 1, spt.y = 2, spt.z = -3, spt.vx = 0.5f, spt.vy = -0.5f;
  spt.vz = 0.25f, spt.afx = 0.1f, spt.afy = 0.2f, spt.afz = 0.3f, spt.yaw = 1.57f;
  spt.yaw_rate = -0.1f, spt.type_mask = 0x0DF8, spt.target_system = 1;
  spt.target_component = 1, spt.coordinate_frame = kMavFrameLocalNed;
  encodeMessage(spt, seq++, 1, 191, &bytes);
  HighresImu imu;
  imu.time_usec = 1700000000000000ULL, imu.xacc = 0.1f, imu.yacc = -0.2f, imu.zacc = -9.81f;
  imu.xgyro = 0.01f, imu.ygyro = 0.02f, imu.zgyro = 0.03f, imu.xmag = 0.2f, imu.ymag = 0.0f;
  imu.zmag = 0.4f, imu.abs_pressure = 1013.25f, imu.diff_pressure = 0.5f;
  imu.pressure_alt = 120.5f, imu.temperature = 35.0f, imu.fields_updated = 0x1FFF, imu.id = 1;
  encodeMessage(imu, seq++, 1, 1, &bytes);
  Timesync ts;
  ts.tc1 = -42, ts.ts1 = 1700000000123456789LL, ts.target_system = 1, ts.target_component = 1;
  encodeMessage(ts, seq++, 1, 191, &bytes);
  return bytes;
}

/// What the offboard client and the simulated vehicle really put on the wire.
std::vector<std::uint8_t> clientAndVehicleTraffic() {
  testing::MemoryLink link;
  core::QuadrotorParams params;
  params.thrust_max = 29.0;
  sim::QuadrotorState initial;
  initial.p_world = Eigen::Vector3d(1, 2, 3);
  initial.world_q_body = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  SimVehicle vehicle(link.a, params, {}, initial);
  OffboardClient client(link.b, params);
  std::vector<std::uint8_t> wire;
  // Copies the queued packets (the receiver still gets them).
  auto capture = [&](const testing::PacketQueue& queue) {
    for (const auto& p : queue.packets) wire.insert(wire.end(), p.begin(), p.end());
  };
  vehicle.update(0.0);  // HEARTBEAT + ODOMETRY (with NaN "unknown" covariances)
  capture(*link.a_to_b);
  client.poll(0.0);  // client HEARTBEAT
  client.sendBodyRateThrust(Eigen::Vector3d(0.1, -0.2, 0.3), 12.0, 0.02);
  client.requestArm(true, 0.02);
  client.requestOffboard(0.02);
  capture(*link.b_to_a);
  vehicle.update(0.03);  // COMMAND_ACKs (+ ODOMETRY)
  capture(*link.a_to_b);
  return wire;
}

TEST(NodeInterop, NodeMavlinkDecodesEveryRacerFrame) {
  if (!nodeModulesPresent())
    GTEST_SKIP() << "node-mavlink not installed: run scripts/install_node_deps.sh ("
                 << (kNodeDir / "node_modules").string() << " is absent)";
  std::vector<std::uint8_t> bytes = everyMessage();
  const std::vector<std::uint8_t> traffic = clientAndVehicleTraffic();
  bytes.insert(bytes.end(), traffic.begin(), traffic.end());

  Parser parser;
  std::vector<Frame> frames;
  parser.push(bytes.data(), bytes.size(), &frames);
  ASSERT_EQ(parser.stats().crc_errors, 0u);
  json expected = json::array();
  std::set<std::uint32_t> ids;
  for (const Frame& f : frames) {
    const MessageInfo* info = findMessageInfo(f.msgid);
    ASSERT_NE(info, nullptr);
    ids.insert(f.msgid);
    expected.push_back({{"name", info->name},
                        {"msgid", f.msgid},
                        {"sysid", f.sysid},
                        {"compid", f.compid},
                        {"seq", f.seq},
                        {"fields", fieldsOf(f)}});
  }
  EXPECT_EQ(ids.size(), knownMessages().size());  // every message the codec knows
  EXPECT_GE(frames.size(), knownMessages().size() + 5);

  const fs::path dir = scratchDir("decode");
  {
    std::ofstream out(dir / "frames.bin", std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    std::ofstream(dir / "expected.json") << expected.dump(1);
  }
  std::string output;
  const int code = runNode("decode \"" + (dir / "frames.bin").string() + "\" \"" +
                               (dir / "expected.json").string() + "\"",
                           dir, &output);
  EXPECT_EQ(code, 0) << output;
  std::cout << output;
  EXPECT_NE(output.find("node-mavlink decoded " + std::to_string(frames.size())), std::string::npos)
      << output;
  fs::remove_all(dir);
}

TEST(NodeInterop, RacerDecodesNodeMavlinkHeartbeatAndOdometry) {
  if (!nodeModulesPresent())
    GTEST_SKIP() << "node-mavlink not installed: run scripts/install_node_deps.sh ("
                 << (kNodeDir / "node_modules").string() << " is absent)";
  const fs::path dir = scratchDir("encode");
  std::string output;
  ASSERT_EQ(runNode("encode \"" + (dir / "node.bin").string() + "\" \"" +
                        (dir / "values.json").string() + "\"",
                    dir, &output),
            0)
      << output;
  std::ifstream in(dir / "node.bin", std::ios::binary);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
  json values;
  std::ifstream(dir / "values.json") >> values;
  fs::remove_all(dir);

  Parser parser;
  std::vector<Frame> frames;
  parser.push(bytes.data(), bytes.size(), &frames);
  parser.endOfPacket(&frames);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(parser.stats().crc_errors, 0u);
  EXPECT_EQ(parser.stats().unknown_ids + parser.stats().truncated, 0u);

  const json& h = values.at("heartbeat");
  Heartbeat hb;
  ASSERT_TRUE(decodeMessage(frames[0], &hb));
  EXPECT_EQ(frames[0].seq, h.at("seq").get<int>());
  EXPECT_EQ(frames[0].sysid, h.at("sysid").get<int>());
  EXPECT_EQ(frames[0].compid, h.at("compid").get<int>());
  EXPECT_EQ(hb.custom_mode, h.at("custom_mode").get<std::uint32_t>());
  EXPECT_EQ(hb.type, h.at("type").get<int>());
  EXPECT_EQ(hb.autopilot, h.at("autopilot").get<int>());
  EXPECT_EQ(hb.base_mode, h.at("base_mode").get<int>());
  EXPECT_EQ(hb.system_status, h.at("system_status").get<int>());
  EXPECT_EQ(hb.mavlink_version, h.at("mavlink_version").get<int>());

  const json& o = values.at("odometry");
  Odometry odo;
  ASSERT_TRUE(decodeMessage(frames[1], &odo));
  EXPECT_EQ(frames[1].seq, o.at("seq").get<int>());
  EXPECT_EQ(odo.time_usec, o.at("time_usec").get<std::uint64_t>());
  // node-mavlink wrote float32 values; JSON holds them exactly, so equality is exact.
  EXPECT_EQ(odo.x, o.at("x").get<double>());
  EXPECT_EQ(odo.y, o.at("y").get<double>());
  EXPECT_EQ(odo.z, o.at("z").get<double>());
  for (int k = 0; k < 4; ++k) EXPECT_EQ(odo.q[k], o.at("q")[k].get<double>()) << k;
  EXPECT_EQ(odo.vx, o.at("vx").get<double>());
  EXPECT_EQ(odo.vy, o.at("vy").get<double>());
  EXPECT_EQ(odo.vz, o.at("vz").get<double>());
  EXPECT_EQ(odo.rollspeed, o.at("rollspeed").get<double>());
  EXPECT_EQ(odo.pitchspeed, o.at("pitchspeed").get<double>());
  EXPECT_EQ(odo.yawspeed, o.at("yawspeed").get<double>());
  for (int k = 0; k < 21; ++k) {
    EXPECT_EQ(odo.pose_covariance[k], o.at("pose_covariance")[k].get<double>()) << k;
    EXPECT_EQ(odo.velocity_covariance[k], o.at("velocity_covariance")[k].get<double>()) << k;
  }
  EXPECT_EQ(odo.frame_id, o.at("frame_id").get<int>());
  EXPECT_EQ(odo.child_frame_id, o.at("child_frame_id").get<int>());
  EXPECT_EQ(odo.reset_counter, o.at("reset_counter").get<int>());
  EXPECT_EQ(odo.estimator_type, o.at("estimator_type").get<int>());
  EXPECT_EQ(odo.quality, o.at("quality").get<int>());

  // And through the client: node's ODOMETRY becomes racer odometry (NED 30 deg yaw -> world
  // yaw 60 deg; position NED (1.25, -2.5, -3.75) -> world (-2.5, 1.25, 3.75)).
  OdometrySample sample;
  ASSERT_TRUE(odometryFromMessage(odo, &sample));
  constexpr double kFloatTol = 1e-6;
  EXPECT_TRUE(sample.p_world.isApprox(Eigen::Vector3d(-2.5, 1.25, 3.75), kFloatTol));
  const Eigen::Vector3d nose = sample.world_q_body * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(std::atan2(nose.y(), nose.x()), std::acos(-1.0) / 3.0, kFloatTol);
}

}  // namespace
}  // namespace racer::link
