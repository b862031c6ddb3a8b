// ROS1 bag reader against the TUM dataset the bags were written from (tests/data/bags/
// make_bags.py, official rosbag Python API): same frames bit for bit, same poses, for 16UC1 +
// PoseStamped, 32FC1 + Odometry (bz2) and lz4; CameraInfo overriding intrinsics; bad messages
// counted; unknown topics, wrong types, truncated and non-bag files as one-line DatasetErrors.
#include "racer/datasets/rosbag_source.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "racer/datasets/tum.h"

namespace racer::datasets {
namespace {
namespace fs = std::filesystem;

#ifdef RACER_HAVE_ROSBAG
#ifdef RACER_TEST_BAG_DIR
constexpr const char* kDepth16 = "/camera/depth/image_rect_raw";
constexpr const char* kDepth32 = "/camera/depth/image";
constexpr const char* kInfo = "/camera/depth/camera_info";
constexpr const char* kPose = "/body/pose";
constexpr const char* kOdom = "/odom";

constexpr double kTimeTolerance = 1e-12;  // s
constexpr double kPoseTolerance = 1e-12;  // m and rotation-matrix entries

std::string bag(const std::string& name) { return std::string(RACER_TEST_BAG_DIR) + "/" + name; }

/// The sample's camera.yaml scalars (the YAML loader lives in racer::apps; this file is flat).
core::PinholeCamera sampleCamera() {
  core::PinholeCamera c;
  std::ifstream in(std::string(RACER_SAMPLE_DATASET_DIR) + "/camera.yaml");
  std::string line;
  while (std::getline(in, line)) {
    const auto colon = line.find(':');
    if (line.empty() || line[0] == '#' || colon == std::string::npos) continue;
    const std::string key = line.substr(0, colon), value = line.substr(colon + 1);
    if (value.find_first_not_of(' ') == std::string::npos) continue;
    const double v = std::stod(value);
    if (key == "width") c.width = static_cast<int>(v);
    if (key == "height") c.height = static_cast<int>(v);
    if (key == "fx") c.fx = v;
    if (key == "fy") c.fy = v;
    if (key == "cx") c.cx = v;
    if (key == "cy") c.cy = v;
    if (key == "depth_scale") c.depth_scale = v;
  }
  return c;
}

RosbagOptions topics(const char* depth, const char* info, const char* pose) {
  RosbagOptions o;
  o.depth_topic = depth;
  o.camera_info_topic = info ? info : "";
  o.pose_topic = pose ? pose : "";
  return o;
}

std::vector<DepthImage> readAll(DepthSource& source) {
  std::vector<DepthImage> frames;
  DepthImage image;
  while (source.next(&image)) frames.push_back(image);
  return frames;
}

std::string errorOf(const std::string& file, const RosbagOptions& options,
                    const core::PinholeCamera& camera) {
  try {
    RosbagSource source(file, options, camera);
    readAll(source);
  } catch (const DatasetError& e) {
    return e.what();
  }
  return "";
}

/// The first RACER_TEST_BAG_FRAMES frames of the sample through the TUM reader.
std::vector<DepthImage> tumFrames() {
  TumDepthSource tum(RACER_SAMPLE_DATASET_DIR, sampleCamera());
  std::vector<DepthImage> frames = readAll(tum);
  frames.resize(std::min<std::size_t>(frames.size(), RACER_TEST_BAG_FRAMES));
  return frames;
}

void expectSameFramesAndPoses(const std::string& file, const RosbagOptions& options) {
  SCOPED_TRACE(file);
  RosbagSource source(file, options, sampleCamera());
  const std::vector<DepthImage> bag_frames = readAll(source);
  const std::vector<DepthImage> tum = tumFrames();
  EXPECT_EQ(source.skipped().total(), 0);
  EXPECT_EQ(source.depthMessages(), static_cast<std::uint32_t>(RACER_TEST_BAG_FRAMES));
  ASSERT_EQ(bag_frames.size(), tum.size());
  for (std::size_t k = 0; k < tum.size(); ++k) {
    // sec + nsec / 1e9 can differ from strtod of the same decimal by 1 ulp (2e-16 s here).
    EXPECT_NEAR(bag_frames[k].t, tum[k].t, kTimeTolerance) << k;
    ASSERT_EQ(bag_frames[k].depth_m.type(), CV_32FC1);
    ASSERT_EQ(bag_frames[k].depth_m.size(), tum[k].depth_m.size());
    // Bit-identical metres: mm / 1000 and float32(units / scale) are the TUM reader's values.
    EXPECT_EQ(cv::norm(bag_frames[k].depth_m, tum[k].depth_m, cv::NORM_INF), 0.0) << k;
  }
  SkipLog gt_skips;
  const PoseHistory gt =
      readTumGroundTruth(std::string(RACER_SAMPLE_DATASET_DIR) + "/groundtruth.txt", &gt_skips);
  ASSERT_GT(source.poses().size(), 10u);
  EXPECT_EQ(source.poseSkips().total(), 0);
  for (const StampedPose& p : source.poses().poses()) {
    const auto truth = gt.at(p.t, 1.0);  // the same time (to 1 ulp) is in groundtruth.txt
    ASSERT_TRUE(truth) << p.t;
    // Same 17-digit numbers through the same normalisation; a 1-ulp time difference moves the
    // interpolated pose by ~1e-15 m at 10 m/s.
    EXPECT_LT((truth->matrix() - p.world_T_body.matrix()).cwiseAbs().maxCoeff(), kPoseTolerance)
        << p.t;
  }
}

TEST(RosbagSource, ListsTopicsWithTypesAndCounts) {
  const std::vector<BagTopic> list = listBagTopics(bag("depth16.bag"));
  ASSERT_EQ(list.size(), 4u);
  EXPECT_EQ(list[0].topic, kPose);
  EXPECT_EQ(list[0].datatype, "geometry_msgs/PoseStamped");
  EXPECT_EQ(list[1].topic, kInfo);
  EXPECT_EQ(list[1].messages, 1u);
  EXPECT_EQ(list[2].topic, kDepth16);
  EXPECT_EQ(list[2].datatype, "sensor_msgs/Image");
  EXPECT_EQ(list[2].messages, static_cast<std::uint32_t>(RACER_TEST_BAG_FRAMES));
  EXPECT_EQ(list[3].topic, "/diagnostics");
}

TEST(RosbagSource, Depth16PoseStampedMatchesTheTumDataset) {
  expectSameFramesAndPoses(bag("depth16.bag"), topics(kDepth16, kInfo, kPose));
}

TEST(RosbagSource, Depth32OdometryBz2MatchesTheTumDataset) {
  expectSameFramesAndPoses(bag("depth32_odom_bz2.bag"), topics(kDepth32, kInfo, kOdom));
}

TEST(RosbagSource, Lz4MatchesTheTumDataset) {
  expectSameFramesAndPoses(bag("depth16_lz4.bag"), topics(kDepth16, nullptr, kPose));
}

TEST(RosbagSource, CameraInfoOverridesTheCameraFileIntrinsics) {
  const core::PinholeCamera truth = sampleCamera();
  core::PinholeCamera wrong = truth;
  wrong.fx = wrong.fy = 100.0;
  wrong.cx = 10.0;
  wrong.min_range = 0.7;  // not in CameraInfo: kept from the camera file
  RosbagSource with_info(bag("depth16.bag"), topics(kDepth16, kInfo, kPose), wrong);
  EXPECT_TRUE(with_info.cameraFromInfo());
  EXPECT_EQ(with_info.camera().fx, truth.fx);
  EXPECT_EQ(with_info.camera().fy, truth.fy);
  EXPECT_EQ(with_info.camera().cx, truth.cx);
  EXPECT_EQ(with_info.camera().cy, truth.cy);
  EXPECT_EQ(with_info.camera().min_range, 0.7);
  RosbagSource without(bag("depth16.bag"), topics(kDepth16, nullptr, kPose), wrong);
  EXPECT_FALSE(without.cameraFromInfo());
  EXPECT_EQ(without.camera().fx, 100.0);
}

TEST(RosbagSource, BadMessagesAreSkippedAndCountedByReason) {
  RosbagSource source(bag("bad_frames.bag"), topics(kDepth16, kInfo, kPose), sampleCamera());
  const std::vector<DepthImage> frames = readAll(source);
  // make_bags.py: message 1 rgb8, message 2 half width, message 3 half the data.
  EXPECT_EQ(frames.size(), static_cast<std::size_t>(RACER_TEST_BAG_FRAMES - 3));
  EXPECT_EQ(source.skipped().count(skip::kWrongEncoding), 1);
  EXPECT_EQ(source.skipped().count(skip::kWrongSize), 2);
  ASSERT_EQ(source.skipped().examples().size(), 3u);
  EXPECT_NE(source.skipped().examples()[0].find("#1"), std::string::npos);
  EXPECT_NE(source.skipped().examples()[0].find("rgb8"), std::string::npos);
}

TEST(RosbagSource, FramesOfAnotherSizeThanTheCameraAreSkipped) {
  core::PinholeCamera small = sampleCamera();
  small.width /= 2;
  small.cx /= 2;
  RosbagSource source(bag("depth16.bag"), topics(kDepth16, nullptr, kPose), small);
  EXPECT_TRUE(readAll(source).empty());
  EXPECT_EQ(source.skipped().count(skip::kWrongSize), RACER_TEST_BAG_FRAMES);
}

TEST(RosbagSource, UnknownTopicNamesItAndListsTheAvailableOnes) {
  const std::string e =
      errorOf(bag("depth16.bag"), topics("/nope", nullptr, nullptr), sampleCamera());
  EXPECT_NE(e.find("'/nope' is not in the bag"), std::string::npos) << e;
  EXPECT_NE(e.find(std::string(kDepth16) + " (sensor_msgs/Image, "), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos);
  const std::string p =
      errorOf(bag("depth16.bag"), topics(kDepth16, nullptr, "/odometry"), sampleCamera());
  EXPECT_NE(p.find("pose topic '/odometry'"), std::string::npos) << p;
}

TEST(RosbagSource, WrongMessageTypeOfATopicIsAnError) {
  const std::string e =
      errorOf(bag("depth16.bag"), topics(kPose, nullptr, nullptr), sampleCamera());
  EXPECT_NE(e.find("carries geometry_msgs/PoseStamped, expected sensor_msgs/Image"),
            std::string::npos)
      << e;
  const std::string i =
      errorOf(bag("depth16.bag"), topics(kDepth16, kDepth16, nullptr), sampleCamera());
  EXPECT_NE(i.find("camera-info topic"), std::string::npos) << i;
  const std::string p =
      errorOf(bag("depth16.bag"), topics(kDepth16, nullptr, kInfo), sampleCamera());
  EXPECT_NE(p.find("expected geometry_msgs/PoseStamped or nav_msgs/Odometry"), std::string::npos)
      << p;
}

TEST(RosbagSource, TruncatedAndNonBagFilesAreOneLineErrors) {
  std::ifstream in(bag("depth16.bag"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  ASSERT_GT(bytes.size(), 1000u);
  // The index sits at the end of a bag: any truncation loses it. Cut inside the version line,
  // the file header, a chunk and the index.
  for (const double share : {0.0, 1e-6, 0.001, 0.5, 0.9, 0.999}) {
    const std::size_t n = static_cast<std::size_t>(share * bytes.size());
    const std::string file = ::testing::TempDir() + "/truncated_" + std::to_string(n) + ".bag";
    std::ofstream(file, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(n));
    const std::string e = errorOf(file, topics(kDepth16, kInfo, kPose), sampleCamera());
    EXPECT_NE(e.find(file + ": "), std::string::npos) << "cut at " << n << ": '" << e << "'";
    EXPECT_EQ(e.find('\n'), std::string::npos);
  }
  const std::string text = ::testing::TempDir() + "/not_a.bag";
  std::ofstream(text) << "this is not a bag\n";
  EXPECT_NE(errorOf(text, topics(kDepth16, nullptr, nullptr), sampleCamera())
                .find("not a readable ROS1 bag"),
            std::string::npos);
  EXPECT_NE(errorOf("/no/such.bag", topics(kDepth16, nullptr, nullptr), sampleCamera())
                .find("no such file"),
            std::string::npos);
}

// bag_reader_fuzz finding: a header field whose length runs past its record header overflowed a
// heap buffer inside rosbag_storage (ros::Header::parse). The top-level records are now checked
// first: one line naming the file, the record and the field.
TEST(RosbagSource, HeaderFieldLongerThanItsHeaderIsAnErrorNotAnOverflow) {
  const auto le32 = [](std::uint32_t v) {
    return std::string{static_cast<char>(v & 0xFF), static_cast<char>((v >> 8) & 0xFF),
                       static_cast<char>((v >> 16) & 0xFF), static_cast<char>(v >> 24)};
  };
  // File header record: header_len 12, field "op=\x03" (4 bytes), then a field claiming 1000.
  const std::string bytes = std::string("#ROSBAG V2.0\n") + le32(12) + le32(4) + "op=\x03" +
                            le32(1000) + le32(0) + std::string(64, ' ');
  const std::string file = ::testing::TempDir() + "/field_overflow.bag";
  std::ofstream(file, std::ios::binary) << bytes;
  try {
    listBagTopics(file);
    FAIL() << "no error for " << file;
  } catch (const DatasetError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(file + ": not a readable ROS1 bag (record at byte 13: header field of "
                               "1000 bytes beyond its header)"),
              std::string::npos)
        << what;
  }
  // rosbag also reads the records after a mangled version line (the fuzzer's later inputs:
  // "#ROSBAG\xff..." and "#ROSB\xb7G#ROSBAG V2.0").
  std::ofstream(file, std::ios::binary) << "#ROSB\xb7G#\n" + bytes.substr(13);
  try {
    listBagTopics(file);
    FAIL() << "no error for the mangled version line";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("record at byte 9: header field of 1000 bytes"),
              std::string::npos)
        << e.what();
  }
}

TEST(RosbagSource, CorruptCompressedChunksAreCountedNotFatal) {
  // Bytes flipped inside the compressed chunks (the index at the end stays intact): every
  // depth message is a frame or a counted skip; nothing crashes (ASan CI runs this too).
  for (const char* name : {"depth16_lz4.bag", "depth32_odom_bz2.bag"}) {
    SCOPED_TRACE(name);
    std::ifstream in(bag(name), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    for (std::size_t k = 1; k <= 4; ++k) bytes[bytes.size() * k / 5] ^= 0x5a;
    const std::string file = ::testing::TempDir() + "/corrupt_" + name;
    std::ofstream(file, std::ios::binary).write(bytes.data(), bytes.size());
    const bool bz2 = std::string(name).find("bz2") != std::string::npos;
    try {
      RosbagSource source(file, topics(bz2 ? kDepth32 : kDepth16, nullptr, bz2 ? kOdom : kPose),
                          sampleCamera());
      const std::size_t frames = readAll(source).size();
      EXPECT_EQ(frames + source.skipped().total(), source.depthMessages());
      EXPECT_GT(source.skipped().total() + source.poseSkips().total(), 0);
    } catch (const DatasetError& e) {
      EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    }
  }
}

#endif  // RACER_TEST_BAG_DIR

TEST(RosbagOptions, DepthTopicIsRequired) {
  RosbagOptions o;
  std::string why;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("depth_topic"), std::string::npos);
  o.depth_topic = "/d";
  EXPECT_TRUE(o.isValid(&why));
  o.depth_16u_per_metre = 0.0;
  EXPECT_FALSE(o.isValid(&why));
#ifndef RACER_TEST_BAG_DIR
  GTEST_SKIP() << "python3-rosbag not installed at configure time: bag fixtures not written "
                  "(scripts/install_deps.sh installs it)";
#endif
}
#else
TEST(RosbagSource, NotBuilt) {
  GTEST_SKIP() << "racer::datasets was built without librosbag-storage-dev";
}
#endif  // RACER_HAVE_ROSBAG

}  // namespace
}  // namespace racer::datasets
