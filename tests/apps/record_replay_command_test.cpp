// End-to-end `racer record` and `racer replay`: a recording of the sample track replays to the
// recording's own detection metrics; the committed sample dataset replays; a TUM dataset as
// other tools write it (depth_scale 5000, comments, unsorted / duplicate lines, poses at 100 Hz)
// has every listed frame accounted for; corrupt frames are skipped with reasons; malformed
// inputs exit with code 2 and a one-line reason naming the file and the field.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "racer/datasets/tum.h"
#include "racer/io/loaders.h"
#include "racer/viz/viewer.h"
#include "racer/sim/depth_camera.h"
#include "racer/sim/world.h"
#include "racer_process.h"

namespace racer {
namespace {
namespace fs = std::filesystem;
using racer::testing::CommandRun;
using racer::testing::runRacer;

// The committed sample (34 frames of the sample track, seed 1, every 4th frame): its own
// record.json says recall 10/15 = 0.67, precision 10/10 (see datasets/README.md). Floors, not
// equalities, so that detector changes that keep it working (two visible gates fewer found)
// do not break the test.
constexpr double kSampleMinRecall = 0.5;
constexpr double kSampleMinPrecision = 0.9;
// Synthetic ring at 5.3-5.7 m straight ahead, fully in view: the detector's measured centre
// error there is ~1 cm (docs/ARCHITECTURE.md reference detector: median 0.1 cm, p95 0.8 cm at 2-8
// m).
constexpr double kSyntheticCenterTolerance = 0.05;  // m

std::string readFile(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int countLines(const fs::path& p) {
  std::ifstream in(p);
  int n = 0;
  for (std::string line; std::getline(in, line);) n += !line.empty();
  return n;
}

bool oneLine(const std::string& s) {
  const std::string t = s.substr(0, s.find_last_not_of('\n') + 1);
  return !t.empty() && t.find('\n') == std::string::npos;
}

class RecordReplay : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("racer_record_replay_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A TUM dataset as other tools write it: one ring gate, a camera moving towards it at 1 m/s,
  // frames at 30 Hz with epoch timestamps, depth_scale 5000, poses at 100 Hz (4 decimals),
  // comment lines, one unsorted pair and one duplicated line in depth.txt. Returns the number
  // of non-comment lines of depth.txt.
  int writeOtherToolsDataset(const fs::path& d, int frames) {
    fs::create_directories(d / "depth");
    core::PinholeCamera camera =
        apps::loadCamera(std::string(RACER_CONFIG_DIR) + "/cameras/d435_640x480.yaml");
    camera.depth_scale = 5000.0;
    std::ofstream(d / "camera.yaml") << "# other tool's camera, TUM depth scale\n"
                                        "width: 640\nheight: 480\nfx: 337.2\nfy: 337.2\n"
                                        "cx: 319.5\ncy: 239.5\ndepth_scale: 5000\n"
                                        "min_range: 0.3\nmax_range: 10.0\n"
                                        "T_body_camera: [0, 0, 1, 0.08, -1, 0, 0, 0, "
                                        "0, -1, 0, 0.02, 0, 0, 0, 1]\n";
    std::ofstream(d / "track.yaml")
        << "name: one_ring\nstart: {position: [0, 0, 1.5]}\n"
           "gates:\n  - {id: R1, shape: ring, radius: 0.8, thickness: 0.05, "
           "center: [6.0, 0.3, 1.7], yaw_deg: 0}\nsequence: [R1]\n";
    const core::Track track = apps::loadTrack((d / "track.yaml").string());
    sim::World world(track);
    sim::RenderOptions render;
    render.seed = 11;
    const sim::DepthCamera depth_camera(camera, render);
    const double t0 = 1305031102.10;  // first pose
    auto bodyAt = [&](double t) {
      Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
      world_T_body.translation() = Eigen::Vector3d(1.0 * (t - t0), 0.0, 1.5);
      return world_T_body;
    };
    std::vector<std::string> lines;
    for (int k = 0; k < frames; ++k) {
      char stamp[32];
      std::snprintf(stamp, sizeof stamp, "%.6f", t0 + 0.0123 + k / 30.0);
      const double t = std::stod(stamp);
      const sim::DepthImage image =
          depth_camera.render(world, 0.0, bodyAt(t) * camera.body_T_camera);
      std::vector<std::uint16_t> units = sim::toUint16(image, camera.depth_scale);
      const std::string name = std::string("depth/") + stamp + ".png";
      EXPECT_TRUE(cv::imwrite((d / name).string(),
                              cv::Mat(image.height, image.width, CV_16UC1, units.data())));
      lines.push_back(std::string(stamp) + " " + name);
    }
    std::swap(lines[3], lines[4]);              // unsorted pair
    lines.insert(lines.begin() + 6, lines[5]);  // duplicated line
    std::ofstream list(d / "depth.txt");
    list << "# depth maps\n# file: 'rgbd_dataset_other_tool.bag'\n# timestamp filename\n";
    for (const std::string& l : lines) list << l << "\n";
    std::ofstream gt(d / "groundtruth.txt");
    gt << "# ground truth trajectory\n# file: 'other_tool.bag'\n# timestamp tx ty tz qx qy qz qw\n";
    for (int i = 0; i <= 100; ++i) {
      char row[128];
      const double t = t0 + 0.01 * i;
      std::snprintf(row, sizeof row, "%.4f %.4f 0.0000 1.5000 0.0000 0.0000 0.0000 1.0000\n", t,
                    1.0 * (t - t0));
      gt << row;
    }
    return static_cast<int>(lines.size());
  }

  fs::path dir_;
};

// The flight and the replay of its recording run the same pipeline: with every frame written,
// the flight's prior map (--prior-seed) and the flight on the poses the dataset records
// (--true-odometry: a drifting flight sees its gates in its odometry frame, the dataset records
// true poses), the replay's gate tracks end where the flight's did. They differ only by the recording's quantisation (1 mm depth, 17-digit poses) and by
// when the detections were integrated (after the 30 ms latency in flight, at once in replay).
constexpr double kSameTracksTolerance = 0.02;  // m

TEST_F(RecordReplay, ReplayOfAFlightEndsWithTheFlightsGateTracks) {
  const fs::path data = dir_ / "data", out = dir_ / "out";
  const CommandRun rec = runRacer("record " + std::string(RACER_CONFIG_DIR) +
                                  "/tracks/sample.yaml --out " + data.string() +
                                  " --seed 3 --true-odometry");
  ASSERT_EQ(rec.exit_code, 0) << rec.err;
  const nlohmann::json r = nlohmann::json::parse(rec.out);
  ASSERT_EQ(r["frames_written"], r["frames_rendered"]);
  const CommandRun rep = runRacer("replay " + data.string() + " --prior-seed 3 --no-replan");
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  const nlohmann::json j = nlohmann::json::parse(rep.out);
  const nlohmann::json& flight = r["gate_tracks"];
  const nlohmann::json& replay = j["gate_tracks"];
  ASSERT_EQ(flight.size(), replay.size());
  ASSERT_GT(flight.size(), 0u);
  for (std::size_t g = 0; g < flight.size(); ++g) {
    EXPECT_EQ(flight[g]["id"], replay[g]["id"]);
    EXPECT_NEAR(flight[g]["t"].get<double>(), replay[g]["t"].get<double>(), 1e-6);
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(flight[g]["estimate"][k].get<double>(), replay[g]["estimate"][k].get<double>(),
                  kSameTracksTolerance)
          << flight[g]["id"] << " axis " << k;
  }
}

TEST_F(RecordReplay, ReplayReproducesTheRecordingsDetectionMetrics) {
  const fs::path data = dir_ / "data", out = dir_ / "out";
  const CommandRun rec =
      runRacer("record " + std::string(RACER_CONFIG_DIR) + "/tracks/sample.yaml --out " +
               data.string() + " --seed 3 --every 2");
  ASSERT_EQ(rec.exit_code, 0) << rec.err;
  const nlohmann::json r = nlohmann::json::parse(rec.out);
  const int written = r["frames_written"];
  EXPECT_EQ(written, (r["frames_rendered"].get<int>() + 1) / 2);
  EXPECT_GT(written, 20);
  EXPECT_EQ(countLines(data / "depth.txt") - 3, written);  // 3 comment lines
  EXPECT_GE(countLines(data / "groundtruth.txt") - 3,
            r["closed_loop"]["sim_time"].get<double>() * 100);
  for (const char* f : {"camera.yaml", "track.yaml", "quadrotor.yaml", "record.json"})
    EXPECT_TRUE(fs::exists(data / f)) << f;
  EXPECT_EQ(nlohmann::json::parse(readFile(data / "record.json")), r);
  // A non-degenerate recording: gates were in view and found.
  ASSERT_GT(r["detection"]["visible"].get<int>(), 10);
  EXPECT_GT(r["detection"]["recall"].get<double>(), 0.5);

  const CommandRun rep = runRacer("replay " + data.string() + " --out " + out.string());
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  const nlohmann::json j = nlohmann::json::parse(rep.out);
  EXPECT_EQ(j["frames"].get<int>(), written);
  EXPECT_EQ(j["frames_listed"].get<int>(), written);
  EXPECT_EQ(j["frames_skipped"]["total"].get<int>(), 0);
  // PNG at depth_scale 1000 (the renderer's quantum) and 17-digit poses: the replay sees what
  // the recording process saw up to the last float bit of a depth value, which can flip a fit
  // at the margin of the detector's tests. The visible gates agree exactly; the detections of
  // the ~30 frames within kDetectionSlack.
  constexpr int kDetectionSlack = 3;  // detections (of ~30)
  constexpr double kRateSlack = 0.1;  // recall, precision
  EXPECT_EQ(j["detection"]["visible"], r["detection"]["visible"]);
  for (const char* key : {"visible_detected", "detections", "true_positives"})
    EXPECT_NEAR(j["detection"][key].get<int>(), r["detection"][key].get<int>(), kDetectionSlack)
        << key;
  for (const char* key : {"recall", "precision"})
    EXPECT_NEAR(j["detection"][key].get<double>(), r["detection"][key].get<double>(), kRateSlack)
        << key;
  EXPECT_EQ(j["detect_ms"]["count"].get<int>(), written);
  EXPECT_GT(j["replans"].get<int>(), 0);
  EXPECT_EQ(j["replans"].get<int>(), j["replan_ms"]["count"].get<int>());
  EXPECT_EQ(j["gates_crossed"].get<int>(), 3);  // the recorded flight passed all three
  EXPECT_GT(j["tracker_prediction_error"]["count"].get<int>(), 0);
  EXPECT_EQ(nlohmann::json::parse(readFile(out / "summary.json")), j);
  EXPECT_EQ(countLines(out / "detections.jsonl"), written);
  EXPECT_GT(fs::file_size(out / "detections.png"), 1000u);
  if (viz::viewer::viewerHasThree()) {
    EXPECT_GT(fs::file_size(out / "view.html"), 100000u);
  }
  std::ifstream jsonl(out / "detections.jsonl");
  std::string first;
  std::getline(jsonl, first);
  const nlohmann::json line = nlohmann::json::parse(first);
  EXPECT_TRUE(line["t"].is_number());
  EXPECT_TRUE(line["gates"].is_array());
  EXPECT_TRUE(line["obstacles"].is_array());
}

TEST_F(RecordReplay, CommittedSampleDatasetReplays) {
  const fs::path sample = RACER_SAMPLE_DATASET_DIR;
  const CommandRun rep =
      runRacer("replay " + sample.string() + " --out " + (dir_ / "out").string());
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  const nlohmann::json j = nlohmann::json::parse(rep.out);
  EXPECT_EQ(j["frames"].get<int>(), j["frames_listed"].get<int>());
  EXPECT_EQ(j["frames_skipped"]["total"].get<int>(), 0);
  EXPECT_GE(j["detection"]["recall"].get<double>(), kSampleMinRecall);
  EXPECT_GE(j["detection"]["precision"].get<double>(), kSampleMinPrecision);
  EXPECT_GT(j["detection"]["visible"].get<int>(), 5);
  const nlohmann::json recorded = nlohmann::json::parse(readFile(sample / "record.json"));
  EXPECT_EQ(j["frames"], recorded["frames_written"]);
}

TEST_F(RecordReplay, OtherToolsDatasetEveryFrameAccountedFor) {
  const fs::path data = dir_ / "tum";
  const int frames = 12;
  const int listed = writeOtherToolsDataset(data, frames);
  const CommandRun rep = runRacer("replay " + data.string() + " --out " + (dir_ / "out").string());
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  const nlohmann::json j = nlohmann::json::parse(rep.out);
  EXPECT_EQ(j["frames_listed"].get<int>(), listed);
  EXPECT_EQ(j["frames"].get<int>() + j["frames_skipped"]["total"].get<int>(), listed);
  EXPECT_EQ(j["frames"].get<int>(), frames);
  EXPECT_EQ(j["frames_skipped"]["reasons"]["duplicate timestamp"].get<int>(), 1);
  EXPECT_EQ(j["frames_out_of_order"].get<int>(), 1);
  EXPECT_EQ(j["pose_lines"].get<int>(), 101);
  // The ring is in full view in every frame: found in every one, within a few cm.
  EXPECT_EQ(j["detection"]["visible"].get<int>(), frames);
  EXPECT_DOUBLE_EQ(j["detection"]["recall"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(j["detection"]["precision"].get<double>(), 1.0);
  EXPECT_LT(j["detection"]["center_error"]["max"].get<double>(), kSyntheticCenterTolerance);
  // Open-loop replanning through the one gate from the recorded state.
  EXPECT_GT(j["replans"].get<int>(), 0);
}

TEST_F(RecordReplay, CorruptFramesAreSkippedWithReasons) {
  const fs::path data = dir_ / "tum";
  const int frames = 10;
  writeOtherToolsDataset(data, frames);
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(data / "depth")) names.push_back(e.path().string());
  std::sort(names.begin(), names.end());
  ASSERT_EQ(names.size(), std::size_t(frames));
  // Truncate frame 1, delete frame 2, shrink frame 3, make frame 4 an 8-bit PNG.
  const auto size = fs::file_size(names[1]);
  fs::resize_file(names[1], size / 2);
  fs::remove(names[2]);
  ASSERT_TRUE(cv::imwrite(names[3], cv::Mat(240, 320, CV_16UC1, cv::Scalar(5000))));
  ASSERT_TRUE(cv::imwrite(names[4], cv::Mat(480, 640, CV_8UC1, cv::Scalar(50))));
  // Bad timestamps, a malformed line and a frame after the last pose.
  std::ofstream(data / "depth.txt", std::ios::app)
      << "nan " << fs::path(names[0]).lexically_relative(data).string() << "\n"
      << "-3.0 depth/x.png\n"
      << "1305031102.05x depth/x.png\n"
      << "1305031102.3\n"
      << "1305031109.000000 " << fs::path(names[0]).lexically_relative(data).string() << "\n";
  const int listed = frames + 1 /* duplicate */ + 5;
  const CommandRun rep = runRacer("replay " + data.string() + " --no-replan");
  ASSERT_EQ(rep.exit_code, 0) << rep.err;
  const nlohmann::json j = nlohmann::json::parse(rep.out);
  const nlohmann::json& reasons = j["frames_skipped"]["reasons"];
  EXPECT_EQ(reasons["truncated PNG"].get<int>(), 1);
  EXPECT_EQ(reasons["missing file"].get<int>(), 1);
  EXPECT_EQ(reasons["wrong size"].get<int>(), 1);
  EXPECT_EQ(reasons["wrong pixel type"].get<int>(), 1);
  EXPECT_EQ(reasons["bad timestamp"].get<int>(), 3);
  EXPECT_EQ(reasons["malformed line"].get<int>(), 1);
  EXPECT_EQ(reasons["no pose"].get<int>(), 1);
  EXPECT_EQ(reasons["duplicate timestamp"].get<int>(), 1);
  EXPECT_EQ(j["frames"].get<int>(), frames - 4);
  EXPECT_EQ(j["frames_listed"].get<int>(), listed);
  EXPECT_EQ(j["frames"].get<int>() + j["frames_skipped"]["total"].get<int>(), listed);
  EXPECT_EQ(j["replans"].get<int>(), 0);
}

TEST_F(RecordReplay, UnusableInputsExitTwoNamingFileAndField) {
  const fs::path data = dir_ / "tum";
  writeOtherToolsDataset(data, 6);
  {
    std::string camera = readFile(data / "camera.yaml");
    camera.replace(camera.find("fx: 337.2"), 9, "fx: abc");
    std::ofstream(data / "camera.yaml") << camera;
  }
  CommandRun r = runRacer("replay " + data.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(oneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("camera.yaml"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("fx"), std::string::npos) << r.err;

  writeOtherToolsDataset(data, 6);  // good camera again
  fs::remove(data / "depth.txt");
  r = runRacer("replay " + data.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(oneLine(r.err)) << r.err;
  EXPECT_NE(r.err.find("depth.txt"), std::string::npos) << r.err;

  writeOtherToolsDataset(data, 6);
  fs::remove(data / "groundtruth.txt");
  r = runRacer("replay " + data.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("groundtruth.txt"), std::string::npos) << r.err;

  r = runRacer("replay " + (dir_ / "nope").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("nope"), std::string::npos) << r.err;

  r = runRacer("record " + (dir_ / "missing_track.yaml").string() + " --out " +
               (dir_ / "rec").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("missing_track.yaml"), std::string::npos) << r.err;
  r = runRacer("record " + std::string(RACER_CONFIG_DIR) + "/tracks/sample.yaml --every 0 --out " +
               (dir_ / "rec").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--every"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace racer
