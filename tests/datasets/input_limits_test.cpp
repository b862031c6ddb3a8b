// Bounded reads of dataset inputs (datasets/src/dataset.cpp readRegularFile, UTF-8 checks) and
// header-first image decoding (datasets/src/tum.cpp decodeDepthImage), plus the TUM list
// findings of the mutated-input campaign: huge or non-finite timestamps, invalid UTF-8 lines,
// huge quaternion components, FIFOs and devices named as frames or lists.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "racer/datasets/tum.h"

namespace racer::datasets {
namespace {

namespace fs = std::filesystem;
constexpr double kRotationTolerance = 1e-12;

class InputLimitsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("racer_limits_" + std::to_string(::getpid()));
    fs::create_directories(dir_ / "depth");
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name, std::ios::binary) << text;
    return (dir_ / name).string();
  }
  core::PinholeCamera smallCamera() const {
    core::PinholeCamera c;
    c.width = 16;
    c.height = 12;
    c.fx = c.fy = 20.0;
    c.cx = 7.5;
    c.cy = 5.5;
    return c;
  }
  fs::path dir_;
};

TEST_F(InputLimitsTest, ReadRegularFileRejectsFifoDeviceDirectoryAndOversize) {
  std::string text, why;
  const std::string fifo = (dir_ / "list.fifo").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_FALSE(readRegularFile(fifo, 1000, &text, &why));  // returns: no open(), no hang
  EXPECT_NE(why.find("not a regular file"), std::string::npos) << why;
  EXPECT_FALSE(readRegularFile("/dev/zero", 1000, &text, &why));
  EXPECT_NE(why.find("not a regular file"), std::string::npos) << why;
  EXPECT_FALSE(readRegularFile(dir_.string(), 1000, &text, &why));
  EXPECT_NE(why.find("directory"), std::string::npos) << why;
  EXPECT_FALSE(readRegularFile((dir_ / "none").string(), 1000, &text, &why));
  EXPECT_NE(why.find("no such file"), std::string::npos) << why;
  const std::string big = write("big.txt", std::string(1001, 'x'));
  EXPECT_FALSE(readRegularFile(big, 1000, &text, &why));
  EXPECT_NE(why.find("1001 bytes"), std::string::npos) << why;
  EXPECT_TRUE(readRegularFile(big, 1001, &text, &why)) << why;
  EXPECT_EQ(text.size(), 1001u);
}

TEST(Utf8, ValidationAndSanitising) {
  EXPECT_TRUE(isValidUtf8("gate \xc3\xa9 \xe2\x82\xac \xf0\x9f\x9a\x81"));
  std::size_t bad = 0;
  EXPECT_FALSE(isValidUtf8("ab\xff", &bad));
  EXPECT_EQ(bad, 2u);
  EXPECT_FALSE(isValidUtf8("\xc0\xaf"));          // overlong '/'
  EXPECT_FALSE(isValidUtf8("\xed\xa0\x80"));      // UTF-16 surrogate
  EXPECT_FALSE(isValidUtf8("\xf4\x90\x80\x80"));  // above U+10FFFF
  EXPECT_FALSE(isValidUtf8("\xe2\x82"));          // truncated
  EXPECT_EQ(sanitizeUtf8("a\xffz\xe2\x82"), "a?z??");
  EXPECT_EQ(sanitizeUtf8("\xc3\xa9"), "\xc3\xa9");
}

std::string pngHeader(std::uint32_t w, std::uint32_t h) {
  std::string s = "\x89PNG\r\n\x1a\n";
  auto be32 = [&](std::uint32_t v) {
    for (int i = 3; i >= 0; --i) s += static_cast<char>((v >> (8 * i)) & 0xFF);
  };
  be32(13);
  s += "IHDR";
  be32(w);
  be32(h);
  s += std::string("\x10\x00\x00\x00\x00", 5);
  be32(0);
  return s;
}

// Little-endian TIFF with one IFD holding the given (tag, SHORT value) entries and no data.
std::string tiffHeader(const std::vector<std::pair<int, int>>& tags) {
  std::string s = "II*";
  s += '\0';
  auto le = [&](std::uint32_t v, int n) {
    for (int i = 0; i < n; ++i) s += static_cast<char>((v >> (8 * i)) & 0xFF);
  };
  le(8, 4);
  le(static_cast<std::uint32_t>(tags.size()), 2);
  for (const auto& [tag, value] : tags) {
    le(tag, 2);
    le(3, 2);  // SHORT
    le(1, 4);
    le(value, 2);
    le(0, 2);
  }
  le(0, 4);
  return s;
}

TEST(DepthImageHeader, SizesAreReadWithoutDecoding) {
  int w = 0, h = 0;
  std::string format, why;
  ASSERT_TRUE(depthImageHeader(pngHeader(640, 480), &w, &h, &format, &why)) << why;
  EXPECT_EQ(format, "png");
  EXPECT_EQ(w, 640);
  EXPECT_EQ(h, 480);
  ASSERT_TRUE(depthImageHeader(tiffHeader({{256, 320}, {257, 240}}), &w, &h, &format, &why)) << why;
  EXPECT_EQ(format, "tiff");
  EXPECT_EQ(w, 320);
  EXPECT_EQ(h, 240);
  EXPECT_FALSE(depthImageHeader(pngHeader(8193, 10), &w, &h, &format, &why));
  EXPECT_NE(why.find("larger than 8192"), std::string::npos) << why;
  EXPECT_FALSE(depthImageHeader(tiffHeader({{256, 60000}, {257, 2}}), &w, &h, &format, &why));
  EXPECT_FALSE(depthImageHeader(tiffHeader({{256, 64}, {257, 64}, {322, 30000}, {323, 16}}), &w, &h,
                                &format, &why));
  EXPECT_NE(why.find("tiles"), std::string::npos) << why;
  EXPECT_FALSE(depthImageHeader(tiffHeader({{256, 64}}), &w, &h, &format, &why));
  EXPECT_FALSE(depthImageHeader("GIF89a....", &w, &h, &format, &why));
  EXPECT_FALSE(depthImageHeader(pngHeader(640, 480).substr(0, 20), &w, &h, &format, &why));
}

TEST(DepthImageHeader, PngChunksMustLieInsideTheFile) {
  // Campaign finding: a tEXt chunk claiming 2 GiB in a small file made `racer detect` and
  // `racer replay` spin in the decoder until killed.
  std::string png = pngHeader(16, 12);
  png += std::string("\x7f\xff\xff\xf0", 4) + "tEXt" + std::string(64, 'x');
  int w = 0, h = 0;
  std::string format, why;
  EXPECT_FALSE(depthImageHeader(png, &w, &h, &format, &why));
  EXPECT_NE(why.find("'tEXt'"), std::string::npos) << why;
  EXPECT_NE(why.find("beyond the end of the file"), std::string::npos) << why;
  cv::Mat raw;
  std::string detail;
  EXPECT_EQ(decodeDepthImage(png, 16, 12, &raw, &detail), skip::kTruncatedPng);  // no IEND
  png += std::string("\0\0\0\0IEND\xae\x42\x60\x82", 12);
  EXPECT_EQ(decodeDepthImage(png, 16, 12, &raw, &detail), skip::kUnreadableImage);
  EXPECT_NE(detail.find("beyond the end"), std::string::npos) << detail;
}

TEST(DepthImageHeader, DecodeChecksTheCameraSizeFirst) {
  cv::Mat raw;
  std::string detail;
  // 8192 x 8192 claimed by 33 bytes: rejected as the wrong size before any allocation.
  EXPECT_EQ(decodeDepthImage(pngHeader(8192, 8192), 640, 480, &raw, &detail), skip::kWrongSize);
  EXPECT_NE(detail.find("8192x8192"), std::string::npos) << detail;
  EXPECT_TRUE(raw.empty());
  // A real 16-bit PNG and a float TIFF decode to the header's size.
  const cv::Mat units(12, 16, CV_16UC1, cv::Scalar(1234));
  std::vector<unsigned char> png, tiff;
  ASSERT_TRUE(cv::imencode(".png", units, png));
  const cv::Mat metres(12, 16, CV_32FC1, cv::Scalar(1.5f));
  ASSERT_TRUE(cv::imencode(".tiff", metres, tiff));
  EXPECT_EQ(decodeDepthImage(std::string(png.begin(), png.end()), 16, 12, &raw, &detail), "");
  EXPECT_EQ(raw.type(), CV_16UC1);
  EXPECT_EQ(raw.at<std::uint16_t>(3, 4), 1234);
  EXPECT_EQ(decodeDepthImage(std::string(tiff.begin(), tiff.end()), 16, 12, &raw, &detail), "")
      << detail;
  EXPECT_EQ(raw.type(), CV_32FC1);
  EXPECT_EQ(raw.at<float>(3, 4), 1.5f);
}

TEST_F(InputLimitsTest, ListsThatAreFifosOrDevicesThrowNamingTheFile) {
  ASSERT_EQ(::mkfifo((dir_ / "depth.txt").c_str(), 0600), 0);
  try {
    TumDepthSource source(dir_.string(), smallCamera());
    FAIL() << "no exception";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("depth.txt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not a regular file"), std::string::npos) << e.what();
  }
  SkipLog skips;
  EXPECT_THROW(readTumGroundTruth("/dev/zero", &skips), DatasetError);
}

TEST_F(InputLimitsTest, BadListLinesAreSkippedWithReasons) {
  const cv::Mat good(12, 16, CV_16UC1, cv::Scalar(1000));
  ASSERT_TRUE(cv::imwrite((dir_ / "depth/good.png").string(), good));
  write("depth.txt",
        "1.0 depth/good.png\n"
        "1e300 depth/good.png\n"     // beyond kMaxTimestamp
        "inf depth/good.png\n"       // non-finite
        "2.0 depth/g\xff\xfe.png\n"  // invalid UTF-8 (would break the JSON summary)
        "3.0 /dev/zero\n"            // a device, not a frame file
        "4.0 " +
            std::string(5000, 'a') + "\n");  // longer than kMaxLineBytes
  TumDepthSource source(dir_.string(), smallCamera());
  DepthImage image;
  int frames = 0;
  while (source.next(&image)) ++frames;
  EXPECT_EQ(frames, 1);
  const SkipLog& s = source.skipped();
  EXPECT_EQ(s.count(skip::kBadTimestamp), 2);
  EXPECT_EQ(s.count(skip::kMalformedLine), 2);
  EXPECT_EQ(s.count(skip::kMissingFile), 1);
  for (const std::string& e : s.examples()) EXPECT_TRUE(isValidUtf8(e)) << e;
}

TEST_F(InputLimitsTest, HugeQuaternionComponentsAreNormalisedNotIdentity) {
  // 90 deg about z with components of 1e300: the plain norm overflows to Inf.
  const std::string gt = write("groundtruth.txt",
                               "0.0 1 2 3 0 0 1e300 1e300\n"
                               "0.1 1 2 3 0 0 1e308 1e308\n"
                               "0.2 1 2 3 0 0 1e-300 1e-300\n");  // near zero: a bad pose
  SkipLog skips;
  const PoseHistory poses = readTumGroundTruth(gt, &skips);
  ASSERT_EQ(poses.size(), 2u) << (skips.examples().empty() ? "" : skips.examples()[0]);
  EXPECT_EQ(skips.count(skip::kBadPose), 1);
  for (const StampedPose& p : poses.poses()) {
    const Eigen::Matrix3d r = p.world_T_body.rotation();
    EXPECT_NEAR(r(0, 1), -1.0, kRotationTolerance);
    EXPECT_NEAR(r(1, 0), 1.0, kRotationTolerance);
  }
}

}  // namespace
}  // namespace racer::datasets
