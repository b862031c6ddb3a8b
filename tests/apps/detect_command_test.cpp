// End-to-end `racer detect`: renders a ring scene with racer::sim, writes it as a 16-bit PNG
// (and a 32-bit TIFF), runs the binary and checks the JSON and the exit codes.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "racer_process.h"
#include "racer/io/loaders.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/world.h"

namespace racer {
namespace {

constexpr double kCenterTolerance = 0.03;  // m
constexpr double kRadiusTolerance = 0.03;  // m

using racer::testing::CommandRun;
using racer::testing::runRacer;


class DetectCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("racer_detect_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    camera_file_ = std::string(RACER_CONFIG_DIR) + "/cameras/d435_640x480.yaml";
    camera_ = apps::loadCamera(camera_file_);
    core::Gate ring;
    ring.shape = core::GateShape::kRing;
    ring.radius = 0.8;
    ring.thickness = 0.05;
    ring.center = {5.0, 0.4, 1.6};
    ring.yaw_deg = 15.0;
    world_.addGate(ring);
    world_.addPole({3.0, -1.5}, 0.05, 2.5);
    world_T_body_.translation() = Eigen::Vector3d(0.0, 0.0, 1.4);
    sim::RenderOptions options;
    options.seed = 3;
    const sim::DepthImage image = sim::DepthCamera(camera_, options)
                                      .render(world_, 0.0, world_T_body_ * camera_.body_T_camera);
    std::vector<std::uint16_t> units = sim::toUint16(image, camera_.depth_scale);
    cv::Mat png(image.height, image.width, CV_16UC1, units.data());
    ASSERT_TRUE(cv::imwrite((dir_ / "depth.png").string(), png));
    cv::Mat tiff(image.height, image.width, CV_32FC1, const_cast<float*>(image.depth.data()));
    ASSERT_TRUE(cv::imwrite((dir_ / "depth.tiff").string(), tiff));
    cv::Mat small = png(cv::Rect(0, 0, 320, 240)).clone();
    ASSERT_TRUE(cv::imwrite((dir_ / "small.png").string(), small));
    std::ofstream((dir_ / "corrupt.png").string()) << "\x89PNG this is not an image";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path dir_;
  std::string camera_file_;
  core::PinholeCamera camera_;
  sim::World world_;
  Eigen::Isometry3d world_T_body_ = Eigen::Isometry3d::Identity();
};

TEST_F(DetectCommand, PngInCameraAndWorldFrames) {
  const CommandRun cam = runRacer("detect " + (dir_ / "depth.png").string() + " --camera " + camera_file_);
  ASSERT_EQ(cam.exit_code, 0) << cam.out;
  const nlohmann::json j = nlohmann::json::parse(cam.out);
  EXPECT_EQ(j["frame"], "camera");
  ASSERT_EQ(j["gates"].size(), 1u) << cam.out;
  const Eigen::Isometry3d world_T_camera = world_T_body_ * camera_.body_T_camera;
  const Eigen::Vector3d truth_camera = world_T_camera.inverse() * world_.gates()[0].center;
  const auto& g = j["gates"][0];
  const Eigen::Vector3d c(g["center"][0], g["center"][1], g["center"][2]);
  EXPECT_LT((c - truth_camera).norm(), kCenterTolerance);
  EXPECT_NEAR(g["radius"].get<double>(), 0.8, kRadiusTolerance);
  EXPECT_GT(g["inliers"].get<int>(), 100);
  EXPECT_GT(g["confidence"].get<double>(), 0.5);
  // The pole, wholly in view: an obstacle that is not cut by the image border.
  ASSERT_FALSE(j["obstacles"].empty()) << cam.out;
  for (const auto& o : j["obstacles"]) EXPECT_EQ(o["truncated"], false) << o.dump();
  EXPECT_TRUE(j["ms"].is_number());

  // Body at (0, 0, 1.4), identity attitude: outputs in the world frame.
  const CommandRun world = runRacer("detect " + (dir_ / "depth.png").string() + " --camera " + camera_file_ +
                           " --pose 0 0 1.4 1 0 0 0");
  ASSERT_EQ(world.exit_code, 0) << world.out;
  const nlohmann::json w = nlohmann::json::parse(world.out);
  EXPECT_EQ(w["frame"], "world");
  ASSERT_EQ(w["gates"].size(), 1u);
  const auto& gw = w["gates"][0];
  const Eigen::Vector3d cw(gw["center"][0], gw["center"][1], gw["center"][2]);
  EXPECT_LT((cw - world_.gates()[0].center).norm(), kCenterTolerance);
  const Eigen::Vector3d nw(gw["normal"][0], gw["normal"][1], gw["normal"][2]);
  EXPECT_GT(nw.dot(world_.gates()[0].normal()), std::cos(3.0 * M_PI / 180.0));
}

TEST_F(DetectCommand, FloatTiff) {
  const CommandRun r = runRacer("detect " + (dir_ / "depth.tiff").string() + " --camera " + camera_file_);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["gates"].size(), 1u);
}

TEST_F(DetectCommand, BadInputsExitTwo) {
  EXPECT_EQ(runRacer("detect " + (dir_ / "missing.png").string() + " --camera " + camera_file_).exit_code, 2);
  EXPECT_EQ(runRacer("detect " + (dir_ / "corrupt.png").string() + " --camera " + camera_file_).exit_code, 2);
  EXPECT_EQ(runRacer("detect " + (dir_ / "small.png").string() + " --camera " + camera_file_).exit_code, 2);
  EXPECT_EQ(
      runRacer("detect " + (dir_ / "depth.png").string() + " --camera " + (dir_ / "nope.yaml").string())
          .exit_code,
      2);
  EXPECT_EQ(runRacer("detect " + (dir_ / "depth.png").string() + " --camera " + camera_file_ +
                " --pose 0 0 1 0 0 0 0")
                .exit_code,
            2);
  // The one-line reason names the file.
  const CommandRun bad =
      runRacer("detect " + (dir_ / "small.png").string() + " --camera " + camera_file_);
  EXPECT_NE(bad.err.find("small.png"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace racer
