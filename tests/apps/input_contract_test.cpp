// The exit-code contract of every `racer` subcommand (apps/include/racer/apps/command.h), one
// regression test per class of bad input found by the mutated-input campaign
// (scripts/mutate_inputs.py) and the fuzz harnesses (fuzz/): exit 2 with one "error: " line
// naming the file or option and the field; no hang on FIFOs or devices; image sizes checked
// before decoding; no NaN in the JSON.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "racer/apps/command.h"
#include "racer/apps/replay_json.h"
#include "racer_process.h"

namespace racer {
namespace {

namespace fs = std::filesystem;
using racer::testing::CommandRun;
using racer::testing::runRacer;
using racer::testing::writeTempFile;

constexpr int kBadInputExit = 2;

const std::string kTraj =
    "head: [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\ntail: [[3, 1, 0], [0, 0, 0], [0, 0, 0]]\n"
    "waypoints: [[1, 0, 0], [2, 1, 0]]\ndurations: [1.0, 1.0, 1.5]\n";

std::string configFile(const std::string& rel) { return std::string(RACER_CONFIG_DIR) + "/" + rel; }

std::string readText(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Exit 2, one line starting "error: " that contains every `needles` entry.
void expectBadInput(const CommandRun& run, const std::vector<std::string>& needles) {
  EXPECT_EQ(run.exit_code, kBadInputExit) << run.out << run.err;
  EXPECT_EQ(run.err.rfind("error: ", 0), 0u) << run.err;
  EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
  for (const std::string& n : needles) EXPECT_NE(run.err.find(n), std::string::npos) << run.err;
}

class ContractTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("racer_contract_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    fs::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << text;
    return p.string();
  }
  std::string fifo(const std::string& name) {
    const std::string p = (dir_ / name).string();
    EXPECT_EQ(::mkfifo(p.c_str(), 0600), 0);
    return p;
  }
  // A problem file next to the given track / quadrotor texts (or the repository's files).
  std::string problem(const std::string& track_text, const std::string& quad_text,
                      const std::string& extra = "planner: {horizon: 2}\nstart: {time: 0}\n") {
    const std::string track =
        track_text.empty() ? configFile("tracks/split_s.yaml") : write("track.yaml", track_text);
    const std::string quad = quad_text.empty() ? configFile("quadrotors/split_s_quadrotor.yaml")
                                               : write("quad.yaml", quad_text);
    return write("problem.yaml", "track: " + track + "\nquadrotor: " + quad + "\n" + extra);
  }
  fs::path dir_;
};

// --- files that are not regular files: rejected before they are opened (no hang) -----------

TEST_F(ContractTest, FifoAsInputFileIsRejectedNotRead) {
  // A FIFO without a writer would block open() forever.
  expectBadInput(runRacer("traj " + fifo("traj.fifo")), {"traj.fifo", "not a regular file"});
  const std::string track = fifo("track.fifo");
  expectBadInput(runRacer("plan " + write("p.yaml", "track: " + track + "\nquadrotor: " +
                                                        configFile("quadrotors/racer.yaml") +
                                                        "\nstart: {time: 0}\n")),
                 {"track.fifo", "not a regular file"});
}

TEST_F(ContractTest, DevZeroAndDirectoriesAreRejected) {
  expectBadInput(runRacer("traj /dev/zero"), {"/dev/zero", "not a regular file"});
  expectBadInput(runRacer("traj " + dir_.string()), {dir_.string(), "is a directory"});
  expectBadInput(runRacer("plan " + problem("", "") + "x"), {"no such file"});
}

TEST_F(ContractTest, FifoAsCameraOfDetectIsRejected) {
  const std::string png = std::string(RACER_SAMPLE_DATASET_DIR) + "/depth/0.000000.png";
  expectBadInput(runRacer("detect " + png + " --camera " + fifo("camera.fifo")),
                 {"camera.fifo", "not a regular file"});
  expectBadInput(runRacer("detect /dev/zero --camera " + configFile("cameras/d435_640x480.yaml")),
                 {"/dev/zero", "not a regular file"});
}

TEST_F(ContractTest, MissingReferencedFileNamesTheReferrerAndItsField) {
  // The campaign's "unnamed" exit 2: the message named only the missing path.
  expectBadInput(runRacer("plan " + write("problem.yaml", "track: nan\nquadrotor: " +
                                                              configFile("quadrotors/racer.yaml") +
                                                              "\nstart: {time: 0}\n")),
                 {"problem.yaml: track: ", "/nan: no such file"});
  // The default track with absolute quadrotor / camera paths, then one of them replaced.
  std::string track = readText(configFile("tracks/default.yaml"));
  const auto replace = [](std::string text, const std::string& from, const std::string& to) {
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? text : text.replace(at, from.size(), to);
  };
  track = replace(track, "../quadrotors/", configFile("quadrotors/"));
  track = replace(track, "../cameras/", configFile("cameras/"));
  expectBadInput(
      runRacer("simulate --known-gates " +
               write("t.yaml", replace(track, configFile("quadrotors/racer.yaml"), "q/none.yaml"))),
      {"t.yaml: quadrotor: ", "q/none.yaml: no such file"});
  expectBadInput(
      runRacer("simulate --known-gates " +
               write("c.yaml", replace(track, configFile("cameras/d435_640x480.yaml"), "."))),
      {"c.yaml: camera: ", "is a directory"});
}

// --- YAML: duplicate keys, invalid UTF-8, nesting -------------------------------------------

TEST_F(ContractTest, DuplicateYamlKeysAreAnError) {
  expectBadInput(runRacer("traj " + write("dup.yaml", kTraj + "durations: [2, 2, 2]\n")),
                 {"dup.yaml", "durations", "duplicate key"});
}

TEST_F(ContractTest, InvalidUtf8InYamlIsAnError) {
  expectBadInput(runRacer("traj " + write("utf8.yaml", "name: \"g\xff\xfe\"\n" + kTraj)),
                 {"utf8.yaml", "line 1", "UTF-8"});
}

TEST_F(ContractTest, DeeplyNestedYamlIsAnError) {
  expectBadInput(runRacer("traj " + write("deep.yaml", "x: " + std::string(200, '[') +
                                                           std::string(200, ']') + "\n" + kTraj)),
                 {"deep.yaml", "nested deeper"});
}

// --- quadrotor, camera, track fields out of range -------------------------------------------

TEST_F(ContractTest, QuadrotorThatCannotHoverIsBadInput) {
  expectBadInput(runRacer("plan " + problem("",
                                            "mass: 1.0\nthrust_min: 0\nthrust_max: 5.0\n"
                                            "body_rate_max: 10\n")),
                 {"quad.yaml", "thrust_max", "cannot hover"});
}

TEST_F(ContractTest, HugeQuadrotorMassIsBadInput) {
  // 1e308 kg: mass * gravity overflows (NaN in the plan JSON before).
  expectBadInput(runRacer("plan " + problem("",
                                            "mass: 1e308\nthrust_min: 0\nthrust_max: 30\n"
                                            "body_rate_max: 10\n")),
                 {"quad.yaml", "mass"});
}

TEST_F(ContractTest, HugeMotionAxisIsBadInputNamingTheField) {
  std::string track = readText(configFile("tracks/moving_gate.yaml"));
  const std::string axis = "axis: [0.0, 1.0, 0.0]";
  const auto pos = track.find(axis);
  ASSERT_NE(pos, std::string::npos);
  track.replace(pos, axis.size(), "axis: [1e308, 1e308, 0]");
  expectBadInput(runRacer("plan " + problem(track, "")), {"track.yaml", "axis"});
}

class CameraContractTest : public ContractTest {
 protected:
  CommandRun detectWith(const std::string& camera_text) {
    const std::string camera = write("camera.yaml", camera_text);
    return runRacer("detect " + std::string(RACER_SAMPLE_DATASET_DIR) +
                    "/depth/0.000000.png --camera " + camera);
  }
  const std::string intrinsics_ = "width: 640\nheight: 480\nfy: 337.2\ncx: 319.5\ncy: 239.5\n";
};

TEST_F(CameraContractTest, MirrorImageRotationIsRejected) {
  // Orthonormal, determinant -1: a reflection (replay recall fell from 0.67 to 0.20 with it).
  expectBadInput(detectWith(intrinsics_ + "fx: 337.2\nT_body_camera: [[0, 0, 1, 0.1], "
                                          "[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1]]\n"),
                 {"camera.yaml", "T_body_camera", "reflection"});
}

TEST_F(CameraContractTest, TinyDepthScaleAndFocalLengthAreRejected) {
  expectBadInput(detectWith(intrinsics_ + "fx: 337.2\ndepth_scale: 1e-300\n"),
                 {"camera.yaml", "depth_scale"});
  expectBadInput(detectWith(intrinsics_ + "fx: 1e-300\n"), {"camera.yaml", "fx"});
}

// --- images: size checked from the header, before decoding ----------------------------------

// A PNG signature + IHDR claiming w x h, followed by nothing: a decoder would allocate w*h*2
// bytes before finding out the data is missing.
std::string pngHeader(std::uint32_t w, std::uint32_t h) {
  std::string s = "\x89PNG\r\n\x1a\n";
  auto be32 = [&](std::uint32_t v) {
    for (int i = 3; i >= 0; --i) s += static_cast<char>((v >> (8 * i)) & 0xFF);
  };
  be32(13);
  s += "IHDR";
  be32(w);
  be32(h);
  s += std::string("\x10\x00\x00\x00\x00", 5);  // 16-bit grey
  be32(0);                                      // CRC (not checked before the size)
  return s;
}

TEST_F(ContractTest, HugeImageDimensionsAreRejectedBeforeDecoding) {
  const std::string camera = configFile("cameras/d435_640x480.yaml");
  expectBadInput(
      runRacer("detect " + write("huge.png", pngHeader(8192, 8192)) + " --camera " + camera),
      {"huge.png", "8192x8192", "d435_640x480.yaml"});
  expectBadInput(
      runRacer("detect " + write("over.png", pngHeader(100000, 100000)) + " --camera " + camera),
      {"over.png", "larger than 8192"});
  expectBadInput(runRacer("detect " + write("text.png", "not an image") + " --camera " + camera),
                 {"text.png", "not a PNG or TIFF"});
}

TEST_F(ContractTest, CorruptImagesAreOneErrorLineWithoutDecoderNoise) {
  const std::string camera = std::string(RACER_SAMPLE_DATASET_DIR) + "/camera.yaml";
  std::ifstream in(std::string(RACER_SAMPLE_DATASET_DIR) + "/depth/0.000000.png", std::ios::binary);
  std::string png(std::istreambuf_iterator<char>(in), {});
  // A chunk claiming 2 GiB (the decoder spun until killed) ...
  std::string huge_chunk = png.substr(0, 33) + std::string("\x7f\xff\xff\xf0", 4) + "tEXt" +
                           std::string(64, 'x') + png.substr(33);
  expectBadInput(runRacer("detect " + write("chunk.png", huge_chunk) + " --camera " + camera),
                 {"chunk.png", "tEXt", "beyond the end"});
  // ... and corrupt compressed data (libpng printed its own lines on stderr).
  for (std::size_t i = 200; i < 260; ++i) png[i] = static_cast<char>(png[i] ^ 0x5A);
  expectBadInput(runRacer("detect " + write("corrupt.png", png) + " --camera " + camera),
                 {"corrupt.png"});
}

TEST_F(ContractTest, NonFiniteFloatPixelsAreBadInputUnlessAllowed) {
  const std::string camera = std::string(RACER_SAMPLE_DATASET_DIR) + "/camera.yaml";
  cv::Mat metres(480, 640, CV_32FC1, cv::Scalar(3.0f));
  metres.at<float>(10, 10) = std::numeric_limits<float>::quiet_NaN();
  metres.at<float>(20, 20) = -std::numeric_limits<float>::infinity();
  const std::string tiff = (dir_ / "nan.tiff").string();
  ASSERT_TRUE(cv::imwrite(tiff, metres));
  expectBadInput(runRacer("detect " + tiff + " --camera " + camera), {"nan.tiff", "--allow-nan"});
  const CommandRun allowed = runRacer("detect " + tiff + " --camera " + camera + " --allow-nan");
  EXPECT_EQ(allowed.exit_code, 0) << allowed.err;
  EXPECT_EQ(allowed.out.find("non_finite_fields"), std::string::npos) << allowed.out;
}

// --- command line ---------------------------------------------------------------------------

TEST_F(ContractTest, UsageErrorsAreOneErrorLine) {
  expectBadInput(runRacer("traj"), {"INPUT"});
  expectBadInput(runRacer("traj " + write("t.yaml", kTraj) + " --no-such-option"),
                 {"--no-such-option"});
  expectBadInput(runRacer("detect x.png --camera c.yaml --pose 1 2"), {"--pose"});
  expectBadInput(runRacer(""), {"subcommand"});
}

TEST_F(ContractTest, SimulateNumbersOutsideTheirRangeAreBadInputInSingleRunsAndBatches) {
  // NaN was silently replaced by the default, 1e300 accepted, Inf reported under the options
  // structure's name instead of the option's.
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--detection-latency", "nan"}, {"--detection-latency", "inf"}, {"--timeout", "1e300"},
      {"--timeout", "nan"},           {"--speed-limit", "inf"},       {"--speed-limit", "-3"},
      {"--obstacle-margin", "nan"},   {"--odometry-drift", "nan"},    {"--odometry-latency", "2"},
      {"--drop-frames", "nan"}};
  for (const auto& [option, value] : cases) {
    for (const std::string batch : {"", " --seeds 1..2"}) {
      SCOPED_TRACE(option + " " + value + batch);
      expectBadInput(runRacer("simulate --known-gates " + option + " " + value + batch),
                     {option + ": must be in ["});
    }
  }
}

TEST_F(ContractTest, HugePoseQuaternionIsNormalisedNotIdentity) {
  // Components of 1e300: the norm overflows; the pose must equal the unit quaternion's.
  const std::string png = std::string(RACER_SAMPLE_DATASET_DIR) + "/depth/0.000000.png";
  const std::string camera = std::string(RACER_SAMPLE_DATASET_DIR) + "/camera.yaml";
  const CommandRun unit = runRacer("detect " + png + " --camera " + camera +
                                   " --pose 0 0 1 0.7071067811865476 0 0 0.7071067811865476");
  const CommandRun huge =
      runRacer("detect " + png + " --camera " + camera + " --pose 0 0 1 1e300 0 0 1e300");
  ASSERT_EQ(unit.exit_code, 0) << unit.err;
  ASSERT_EQ(huge.exit_code, 0) << huge.err;
  const auto a = nlohmann::json::parse(unit.out), b = nlohmann::json::parse(huge.out);
  EXPECT_EQ(a["gates"], b["gates"]);
  EXPECT_EQ(a["obstacles"], b["obstacles"]);
}

// --- results: finite JSON or a bad-input error ----------------------------------------------

TEST_F(ContractTest, TrajEnergyOverflowIsBadInputNotNull) {
  // Waypoints 1e6 m apart in 1 ms pieces: energy ~ x^2 / T^5 overflows double.
  const std::string file =
      write("far.yaml",
            "head: [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\ntail: [[1e6, 0, 0], [0, 0, 0], [0, 0, 0]]\n"
            "waypoints: [[-1e6, 0, 0]]\ndurations: [0.001, 0.001]\n");
  const CommandRun run = runRacer("traj " + file);
  if (run.exit_code == 0) {
    EXPECT_EQ(run.out.find("null"), std::string::npos) << run.out;
  } else {
    expectBadInput(run, {"far.yaml", "not finite"});
  }
  expectBadInput(runRacer("traj " + write("short.yaml", kTraj.substr(0, kTraj.find("durations")) +
                                                            "durations: [1e-9, 1, 1]\n")),
                 {"durations[0]"});
}

TEST(ReplayJson, RatiosOverEmptySetsAreNullWithTheReason) {
  // A replay in which no gate is visible and none detected: recall and precision are 0 / 0.
  core::Track track;
  track.gates.resize(2);
  track.gates[0].id = "A";
  track.gates[1].id = "B";
  const runtime::DetectionMetrics empty(2);
  const nlohmann::json j = apps::detectionMetricsJson(empty, track);
  EXPECT_TRUE(j["recall"].is_null());
  EXPECT_TRUE(j["precision"].is_null());
  EXPECT_EQ(j["recall_undefined"], "no gate was visible in any frame");
  EXPECT_EQ(j["precision_undefined"], "no gate was detected in any frame");
  nlohmann::json copy = j;
  EXPECT_TRUE(apps::replaceNonFinite(&copy).empty());  // nothing non-finite left to replace
  runtime::DetectionMetrics one(2);
  runtime::FrameMatch match;
  match.visible = {0};
  match.detection_gate = {0};
  match.detection_error = {0.01};
  one.add(match);
  const nlohmann::json k = apps::detectionMetricsJson(one, track);
  EXPECT_DOUBLE_EQ(k["recall"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(k["precision"].get<double>(), 1.0);
  EXPECT_FALSE(k.contains("recall_undefined"));
}

// --- datasets: FIFO lists, device frames ----------------------------------------------------

TEST_F(ContractTest, ReplayOfDatasetWithFifoListsIsRejected) {
  const fs::path sample(RACER_SAMPLE_DATASET_DIR);
  const fs::path ds = dir_ / "ds";
  fs::create_directories(ds);
  fs::copy_file(sample / "camera.yaml", ds / "camera.yaml");
  fs::copy_file(sample / "groundtruth.txt", ds / "groundtruth.txt");
  ASSERT_EQ(::mkfifo((ds / "depth.txt").c_str(), 0600), 0);
  expectBadInput(runRacer("replay " + ds.string() + " --out " + (dir_ / "out").string()),
                 {"depth.txt", "not a regular file"});
}

}  // namespace
}  // namespace racer
