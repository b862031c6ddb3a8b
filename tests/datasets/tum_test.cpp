// TUM layout: writer -> reader round trip, a dataset as other tools write it (depth_scale 5000,
// comments, unsorted and duplicate lines, poses faster than frames), corrupt inputs.
#include "racer/datasets/tum.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <random>

namespace racer::datasets {
namespace {
namespace fs = std::filesystem;

constexpr double kPoseTolerance = 1e-12;  // m / rad: poses are written with 17 digits
constexpr double kFloatSlack = 1e-6;      // m: float storage of depths up to 10 m (~1 ulp)

core::PinholeCamera smallCamera(double depth_scale) {
  core::PinholeCamera c;
  c.width = 64;
  c.height = 48;
  c.fx = c.fy = 40.0;
  c.cx = 31.5;
  c.cy = 23.5;
  c.depth_scale = depth_scale;
  return c;
}

// Random depths in [0.3, 9.5] m with about 10 % holes (0), seeded.
cv::Mat randomDepth(const core::PinholeCamera& c, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> z(0.3f, 9.5f);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  cv::Mat d(c.height, c.width, CV_32FC1);
  for (int v = 0; v < d.rows; ++v)
    for (int u = 0; u < d.cols; ++u) d.at<float>(v, u) = unit(rng) < 0.1f ? 0.0f : z(rng);
  return d;
}

StampedPose helixPose(double t) {
  StampedPose p;
  p.t = t;
  p.world_T_body.translation() = Eigen::Vector3d(3 * std::cos(t), 3 * std::sin(t), 1 + 0.1 * t);
  p.world_T_body.linear() = (Eigen::AngleAxisd(t + M_PI / 2, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(0.2 * std::sin(3 * t), Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  return p;
}

class TumTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("racer_tum_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "depth");
  }
  void TearDown() override { fs::remove_all(dir_); }
  void writeText(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
  }
  fs::path dir_;
};

TEST_F(TumTest, WriterReaderRoundTripWithinQuantisation) {
  const core::PinholeCamera camera = smallCamera(1000.0);
  std::vector<cv::Mat> written;
  {
    TumWriter writer(dir_.string(), camera);
    for (int k = 0; k < 5; ++k) {
      DepthImage image;
      image.t = 0.1 + k / 30.0;
      image.depth_m = randomDepth(camera, 17 + k);
      written.push_back(image.depth_m);
      writer.addFrame(image);
      writer.addPose(helixPose(image.t));  // exact frame poses first ...
    }
    for (int i = 0; i <= 30; ++i) writer.addPose(helixPose(0.1 + 0.01 * i));  // ... then 100 Hz
    writer.finish();
    EXPECT_EQ(writer.frames(), 5);
    EXPECT_GT(writer.pngBytes(), 0u);
  }
  TumDepthSource source(dir_.string(), camera);
  EXPECT_EQ(source.listedLines(), 5);
  SkipLog pose_skips;
  const PoseHistory poses = readTumGroundTruth((dir_ / "groundtruth.txt").string(), &pose_skips);
  EXPECT_EQ(pose_skips.total(), 0);
  // 31 rows at 100 Hz; frames 0 and 3 (t = 0.1, 0.2) share their written time with a row.
  EXPECT_EQ(poses.size(), 31u + 5u - 2u);
  DepthImage image;
  int k = 0;
  const double quantum = 0.5 / camera.depth_scale;
  while (source.next(&image)) {
    ASSERT_LT(k, 5);
    EXPECT_NEAR(image.t, 0.1 + k / 30.0, 0.5e-6);  // 6 decimals
    ASSERT_EQ(image.depth_m.type(), CV_32FC1);
    double worst = 0.0;
    for (int v = 0; v < image.depth_m.rows; ++v)
      for (int u = 0; u < image.depth_m.cols; ++u) {
        const float a = written[k].at<float>(v, u), b = image.depth_m.at<float>(v, u);
        if (a == 0.0f) {
          EXPECT_EQ(b, 0.0f);
        }
        worst = std::max(worst, std::abs(double(a) - b));
      }
    EXPECT_LE(worst, quantum + kFloatSlack);
    const auto world_T_body = poses.at(image.t, 0.0);  // exact sample: no gap allowed
    ASSERT_TRUE(world_T_body.has_value()) << image.t;
    const StampedPose truth = helixPose(image.t);
    EXPECT_NEAR((world_T_body->translation() - truth.world_T_body.translation()).norm(), 0.0,
                1e-6 * 3.0);  // time rounded to 1 us, speed ~3 m/s
    ++k;
  }
  EXPECT_EQ(k, 5);
  EXPECT_EQ(source.skipped().total(), 0);
  // Poses at written times round-trip to 17 digits.
  for (int i = 0; i <= 30; ++i) {
    const double t = 0.1 + 0.01 * i;
    char written_time[32];
    std::snprintf(written_time, sizeof written_time, "%.6f", t);  // the writer's 6 decimals
    const auto p = poses.at(std::stod(written_time), 0.0);
    ASSERT_TRUE(p.has_value());
    const StampedPose truth = helixPose(t);
    EXPECT_NEAR((p->translation() - truth.world_T_body.translation()).norm(), 0.0, 1e-5);
    EXPECT_NEAR(
        Eigen::AngleAxisd(p->rotation().transpose() * truth.world_T_body.rotation()).angle(), 0.0,
        1e-5);
  }
}

TEST_F(TumTest, ExactPoseValuesSurviveTheTextFormat) {
  const core::PinholeCamera camera = smallCamera(1000.0);
  StampedPose p = helixPose(0.123);
  p.t = 0.123;
  {
    TumWriter writer(dir_.string(), camera);
    writer.addPose(p);
  }
  SkipLog skips;
  const PoseHistory poses = readTumGroundTruth((dir_ / "groundtruth.txt").string(), &skips);
  ASSERT_EQ(poses.size(), 1u);
  EXPECT_LE(
      (poses.poses()[0].world_T_body.matrix() - p.world_T_body.matrix()).cwiseAbs().maxCoeff(),
      kPoseTolerance);
}

// A dataset as another tool writes it: depth_scale 5000, comment lines, one unsorted pair, one
// duplicated line, poses at 100 Hz against frames at 30 Hz.
TEST_F(TumTest, OtherToolsDatasetEveryLineAccountedFor) {
  const core::PinholeCamera camera = smallCamera(5000.0);
  const int frames = 12;
  std::ostringstream list;
  list << "# depth maps\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp filename\n";
  std::vector<std::string> lines;
  std::vector<cv::Mat> truth;
  for (int k = 0; k < frames; ++k) {
    const double t = 1305031102.160407 + k / 30.0;
    char name[64];
    std::snprintf(name, sizeof name, "depth/%.6f.png", t);
    cv::Mat depth = randomDepth(camera, 100 + k);
    truth.push_back(depth);
    ASSERT_TRUE(cv::imwrite((dir_ / name).string(), metresToUnits(depth, 5000.0)));
    char line[128];
    std::snprintf(line, sizeof line, "%.6f %s", t, name);
    lines.push_back(line);
  }
  std::swap(lines[4], lines[5]);              // unsorted pair
  lines.insert(lines.begin() + 8, lines[7]);  // duplicate line
  for (const std::string& l : lines) list << l << "\n";
  writeText("depth.txt", list.str());
  std::ostringstream gt;
  gt << "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n";
  for (int i = 0; i < 50; ++i) {
    const double t = 1305031102.15 + 0.01 * i;
    gt << std::fixed << std::setprecision(4) << t << " " << 0.1 * i << " 0 1.5 0 0 0 1\n";
  }
  writeText("groundtruth.txt", gt.str());

  TumDepthSource source(dir_.string(), camera);
  SkipLog pose_skips;
  const PoseHistory poses = readTumGroundTruth((dir_ / "groundtruth.txt").string(), &pose_skips);
  EXPECT_EQ(pose_skips.total(), 0);
  EXPECT_EQ(poses.size(), 50u);
  int read = 0;
  DepthImage image;
  double last_t = -1.0;
  while (source.next(&image)) {
    EXPECT_GT(image.t, last_t);
    last_t = image.t;
    // Each frame is the one its name says, to within 1 / 5000 m.
    double worst = 0.0;
    for (int v = 0; v < image.depth_m.rows; ++v)
      for (int u = 0; u < image.depth_m.cols; ++u)
        worst = std::max(
            worst, std::abs(double(truth[read].at<float>(v, u)) - image.depth_m.at<float>(v, u)));
    EXPECT_LE(worst, 0.5 / 5000.0 + kFloatSlack);
    // Interpolated pose: x = 10 (t - t0) m, frames between 100 Hz poses.
    const auto world_T_body = poses.at(image.t, 0.02);
    ASSERT_TRUE(world_T_body.has_value());
    // Epoch times near 1.3e9 s resolve to 2.4e-7 s in a double: at 10 m/s a few ulps are
    // several micrometres.
    constexpr double kEpochSlack = 1e-5;  // m
    EXPECT_NEAR(world_T_body->translation().x(), 10.0 * (image.t - 1305031102.15), kEpochSlack);
    ++read;
  }
  EXPECT_EQ(source.listedLines(), frames + 1);
  EXPECT_EQ(read, frames);
  EXPECT_EQ(source.outOfOrderLines(), 1);
  EXPECT_EQ(source.skipped().count(skip::kDuplicateTimestamp), 1);
  EXPECT_EQ(read + source.skipped().total(), source.listedLines());
}

TEST_F(TumTest, CorruptInputsAreSkippedWithReasons) {
  const core::PinholeCamera camera = smallCamera(1000.0);
  const cv::Mat good = metresToUnits(randomDepth(camera, 5), 1000.0);
  ASSERT_TRUE(cv::imwrite((dir_ / "depth/good.png").string(), good));
  // Truncated: the first half of a valid PNG.
  std::vector<unsigned char> bytes;
  cv::imencode(".png", good, bytes);
  std::ofstream((dir_ / "depth/truncated.png").string(), std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), bytes.size() / 2);
  std::ofstream((dir_ / "depth/garbage.png").string()) << "\x89PNG not really";
  const cv::Mat small = good(cv::Rect(0, 0, 32, 24)).clone();
  ASSERT_TRUE(cv::imwrite((dir_ / "depth/small.png").string(), small));
  cv::Mat eight(camera.height, camera.width, CV_8UC1, cv::Scalar(100));
  ASSERT_TRUE(cv::imwrite((dir_ / "depth/eight.png").string(), eight));
  writeText("depth.txt",
            "# timestamp filename\n"
            "1.000 depth/good.png\n"
            "1.033 depth/truncated.png\n"
            "1.066 depth/missing.png\n"
            "1.100 depth/small.png\n"
            "1.133 depth/eight.png\n"
            "nan depth/good.png\n"
            "abc depth/good.png\n"
            "-1.0 depth/good.png\n"
            "1.166\n"
            "1.200 depth/garbage.png\n"
            "\n"
            "1.233 depth/good.png extra\n");
  TumDepthSource source(dir_.string(), camera);
  DepthImage image;
  int read = 0;
  while (source.next(&image)) {
    EXPECT_EQ(image.origin, "depth/good.png");
    ++read;
  }
  const SkipLog& s = source.skipped();
  EXPECT_EQ(read, 1);
  EXPECT_EQ(s.count(skip::kTruncatedPng), 1);
  EXPECT_EQ(s.count(skip::kUnreadableImage), 1);  // not a PNG at all
  EXPECT_EQ(s.count(skip::kMissingFile), 1);
  EXPECT_EQ(s.count(skip::kWrongSize), 1);
  EXPECT_EQ(s.count(skip::kWrongDepth), 1);
  EXPECT_EQ(s.count(skip::kBadTimestamp), 3);
  EXPECT_EQ(s.count(skip::kMalformedLine), 2);
  EXPECT_EQ(source.listedLines(), 11);
  EXPECT_EQ(read + s.total(), source.listedLines());
}

TEST_F(TumTest, BadGroundTruthLinesAreCounted) {
  writeText("groundtruth.txt",
            "# timestamp tx ty tz qx qy qz qw\n"
            "0.00 0 0 1 0 0 0 1\n"
            "0.01 1 0 1 0 0 0 1\n"
            "0.01 5 0 1 0 0 0 1\n"    // duplicate time
            "0.02 1 0 1 0 0 0 0\n"    // zero quaternion
            "0.03 1 nan 1 0 0 0 1\n"  // non-finite
            "x 1 0 1 0 0 0 1\n"       // bad time
            "0.04 1 0 1 0 0 1\n");    // 7 fields
  SkipLog skips;
  const PoseHistory poses = readTumGroundTruth((dir_ / "groundtruth.txt").string(), &skips);
  EXPECT_EQ(poses.size(), 2u);
  EXPECT_EQ(skips.count(skip::kDuplicateTimestamp), 1);
  EXPECT_EQ(skips.count(skip::kBadPose), 2);
  EXPECT_EQ(skips.count(skip::kBadTimestamp), 1);
  EXPECT_EQ(skips.count(skip::kMalformedLine), 1);
  EXPECT_NEAR(poses.at(0.01, 0.1)->translation().x(), 1.0, kPoseTolerance);  // first one kept
}

TEST_F(TumTest, MissingListThrowsNamingTheFile) {
  try {
    TumDepthSource source(dir_.string(), smallCamera(1000.0));
    FAIL() << "no exception";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("depth.txt"), std::string::npos) << e.what();
  }
  SkipLog skips;
  EXPECT_THROW(readTumGroundTruth((dir_ / "groundtruth.txt").string(), &skips), DatasetError);
}

TEST(TumOptions, ValidityChecks) {
  TumWriterOptions w;
  std::string why;
  EXPECT_TRUE(w.isValid(&why));
  w.png_compression = 10;
  EXPECT_FALSE(w.isValid(&why));
  EXPECT_NE(why.find("png_compression"), std::string::npos);
  w = {};
  w.time_decimals = 1;
  EXPECT_FALSE(w.isValid(&why));
  EXPECT_TRUE(TumReaderOptions{}.isValid(&why));
}

}  // namespace
}  // namespace racer::datasets
