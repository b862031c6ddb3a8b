// `racer replay FILE.bag`: the ROS1 bags written from the sample dataset (make_bags.py) replay
// to exactly the detections of the same frames as a TUM dataset (16UC1 + PoseStamped,
// 32FC1 + Odometry in bz2, lz4); bad messages are counted; unknown topics, missing options and
// truncated bags exit 2 with one line naming the file and the topic.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "racer_process.h"

namespace racer {
namespace {

// m, s, -: agreement of numbers computed from poses that differ in their last bits.
constexpr double kSameNumberTolerance = 1e-9;

// Equal JSON, numbers within kSameNumberTolerance.
void expectSameJson(const nlohmann::json& a, const nlohmann::json& b, const std::string& path) {
  if (a.is_number() && b.is_number()) {
    EXPECT_NEAR(a.get<double>(), b.get<double>(), kSameNumberTolerance) << path;
    return;
  }
  ASSERT_EQ(a.type(), b.type()) << path;
  if (a.is_array()) {
    ASSERT_EQ(a.size(), b.size()) << path;
    for (std::size_t i = 0; i < a.size(); ++i)
      expectSameJson(a[i], b[i], path + "[" + std::to_string(i) + "]");
  } else if (a.is_object()) {
    ASSERT_EQ(a.size(), b.size()) << path;
    for (auto it = a.begin(); it != a.end(); ++it) {
      ASSERT_TRUE(b.contains(it.key())) << path << "." << it.key();
      expectSameJson(it.value(), b[it.key()], path + "." + it.key());
    }
  } else {
    EXPECT_EQ(a, b) << path;
  }
}
namespace fs = std::filesystem;
using testing::runRacer;

#if defined(RACER_TEST_BAG_DIR) && defined(RACER_HAVE_ROSBAG)

constexpr const char* kDepth16 = "/camera/depth/image_rect_raw";
constexpr const char* kDepth32 = "/camera/depth/image";
constexpr const char* kInfo = "/camera/depth/camera_info";

std::string bag(const std::string& name) { return std::string(RACER_TEST_BAG_DIR) + "/" + name; }

std::string readFile(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// detections.jsonl lines without the frame name (a file name vs a bag message index).
std::vector<nlohmann::json> detections(const fs::path& file) {
  std::vector<nlohmann::json> lines;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    nlohmann::json j = nlohmann::json::parse(line);
    j.erase("frame");
    lines.push_back(j);
  }
  return lines;
}

bool oneLine(const std::string& s) {
  const std::string t = s.substr(0, s.find_last_not_of('\n') + 1);
  return !t.empty() && t.find('\n') == std::string::npos;
}

class ReplayBag : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("racer_replay_bag_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// The first RACER_TEST_BAG_FRAMES frames of the sample as a TUM dataset (what the bags hold).
  fs::path tumSubset() {
    const fs::path sample = RACER_SAMPLE_DATASET_DIR, d = dir_ / "tum";
    fs::create_directories(d);
    for (const char* f : {"camera.yaml", "track.yaml", "quadrotor.yaml", "groundtruth.txt"})
      fs::copy_file(sample / f, d / f);
    fs::create_directory_symlink(fs::absolute(sample / "depth"), d / "depth");
    std::ifstream in(sample / "depth.txt");
    std::ofstream out(d / "depth.txt");
    int n = 0;
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] == '#') continue;
      if (n++ < RACER_TEST_BAG_FRAMES) out << line << '\n';
    }
    return d;
  }

  std::string bagArgs(const std::string& file, const char* depth, const char* pose) {
    const fs::path sample = RACER_SAMPLE_DATASET_DIR;
    return "replay " + bag(file) + " --depth-topic " + depth + " --camera-info-topic " + kInfo +
           " --pose-topic " + pose + " --camera " + (sample / "camera.yaml").string() +
           " --track " + (sample / "track.yaml").string() + " --quadrotor " +
           (sample / "quadrotor.yaml").string();
  }

  fs::path dir_;
};

TEST_F(ReplayBag, BagsReplayToTheDetectionsOfTheSameTumFrames) {
  const fs::path tum = tumSubset();
  const testing::CommandRun t =
      runRacer("replay " + tum.string() + " --out " + (dir_ / "tum_out").string());
  ASSERT_EQ(t.exit_code, 0) << t.err;
  const nlohmann::json tj = nlohmann::json::parse(t.out);
  ASSERT_EQ(tj["frames"].get<int>(), RACER_TEST_BAG_FRAMES);
  ASSERT_GT(tj["detection"]["detections"].get<int>(), 0)
      << "a bag without detections proves nothing";
  const std::vector<nlohmann::json> expected = detections(dir_ / "tum_out/detections.jsonl");

  struct Variant {
    const char* file;
    const char* depth;
    const char* pose;
  };
  for (const Variant& v : {Variant{"depth16.bag", kDepth16, "/body/pose"},
                           Variant{"depth32_odom_bz2.bag", kDepth32, "/odom"},
                           Variant{"depth16_lz4.bag", kDepth16, "/body/pose"}}) {
    SCOPED_TRACE(v.file);
    const fs::path out = dir_ / (std::string(v.file) + "_out");
    const testing::CommandRun r =
        runRacer(bagArgs(v.file, v.depth, v.pose) + " --out " + out.string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["kind"], "bag");
    EXPECT_EQ(j["frames"].get<int>(), RACER_TEST_BAG_FRAMES);
    EXPECT_EQ(j["frames_skipped"]["total"].get<int>(), 0);
    // Same depth values (bit for bit, see rosbag_source_test) and the same poses up to the last
    // bit of their normalisation (the TUM reader scales a quaternion before normalising it):
    // the same detections, matches and metrics.
    const std::vector<nlohmann::json> got = detections(out / "detections.jsonl");
    ASSERT_EQ(got.size(), expected.size());
    for (std::size_t k = 0; k < got.size(); ++k) expectSameJson(got[k], expected[k], "frame");
    EXPECT_EQ(j["detection"]["recall"], tj["detection"]["recall"]);
    EXPECT_EQ(j["detection"]["precision"], tj["detection"]["precision"]);
    EXPECT_EQ(j["detection"]["detections"], tj["detection"]["detections"]);
    EXPECT_EQ(j["detection"]["center_error"]["median"], tj["detection"]["center_error"]["median"]);
    EXPECT_TRUE(fs::exists(out / "summary.json"));
  }
}

TEST_F(ReplayBag, BadMessagesAreCountedWithReasons) {
  const testing::CommandRun r = runRacer(bagArgs("bad_frames.bag", kDepth16, "/body/pose"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["frames"].get<int>(), RACER_TEST_BAG_FRAMES - 3);
  EXPECT_EQ(j["frames_listed"].get<int>(), RACER_TEST_BAG_FRAMES);
  EXPECT_EQ(j["frames_skipped"]["total"].get<int>(), 3);
  EXPECT_EQ(j["frames_skipped"]["reasons"]["wrong encoding"].get<int>(), 1);
  EXPECT_EQ(j["frames_skipped"]["reasons"]["wrong size"].get<int>(), 2);
}

TEST_F(ReplayBag, UnknownTopicExitsTwoNamingItAndTheAvailableTopics) {
  const testing::CommandRun r =
      runRacer("replay " + bag("depth16.bag") + " --depth-topic /nope --pose-topic /body/pose " +
               "--camera " + std::string(RACER_SAMPLE_DATASET_DIR) + "/camera.yaml");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(oneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find(bag("depth16.bag")), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'/nope'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(std::string("available: /body/pose (geometry_msgs/PoseStamped")),
            std::string::npos)
      << r.err;
}

TEST_F(ReplayBag, MissingOptionsExitTwo) {
  const std::string camera = std::string(RACER_SAMPLE_DATASET_DIR) + "/camera.yaml";
  testing::CommandRun r = runRacer("replay " + bag("depth16.bag") + " --camera " + camera);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--depth-topic is required (available: "), std::string::npos) << r.err;
  r = runRacer("replay " + bag("depth16.bag") + " --depth-topic " + kDepth16 + " --camera " +
               camera);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--pose-topic is required"), std::string::npos) << r.err;
  r = runRacer("replay " + bag("depth16.bag") + " --depth-topic " + kDepth16 +
               " --pose-topic /body/pose");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--camera"), std::string::npos) << r.err;
  r = runRacer("replay " + bag("depth16.bag") + " --depth-topic " + kDepth16 + " --pose-topic " +
               kInfo + " --camera " + camera);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("expected geometry_msgs/PoseStamped or nav_msgs/Odometry"),
            std::string::npos)
      << r.err;
  EXPECT_TRUE(oneLine(r.err)) << r.err;
}

TEST_F(ReplayBag, TruncatedBagExitsTwoWithoutCrashing) {
  const std::string bytes = readFile(bag("depth16_lz4.bag"));
  for (const double share : {0.3, 0.95}) {
    const fs::path cut = dir_ / ("cut_" + std::to_string(share) + ".bag");
    std::ofstream(cut, std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(share * bytes.size()));
    const testing::CommandRun r =
        runRacer("replay " + cut.string() + " --depth-topic " + kDepth16 +
                 " --pose-topic /body/pose --camera " + RACER_SAMPLE_DATASET_DIR + "/camera.yaml");
    EXPECT_EQ(r.exit_code, 2) << r.err;
    EXPECT_TRUE(oneLine(r.err)) << r.err;
    EXPECT_NE(r.err.find(cut.string() + ": not a readable ROS1 bag"), std::string::npos) << r.err;
  }
}

#else
TEST(ReplayBag, NeedsRosbag) {
  GTEST_SKIP() << "built without librosbag-storage-dev or python3-rosbag (test bags not written)";
}
#endif

}  // namespace
}  // namespace racer
