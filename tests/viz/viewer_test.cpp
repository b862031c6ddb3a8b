// Run viewer: the page data (JSON, consistency checks) and, with Debian's chromium, a headless
// render of a synthetic run: no errors on the page, and screenshot colours at the pixels the
// page reports for the drone, a gate and an obstacle at two times of the run's clock.
#include "racer/viz/viewer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <sstream>

namespace {

using namespace racer::viz::viewer;
namespace fs = std::filesystem;

constexpr int kWidth = 800, kHeight = 600;  // px, browser window
// sRGB <-> linear round trips in the renderer and PNG encoding move unlit colours by a level
// or two; anti-aliasing does not reach the probed centre pixels.
constexpr int kUnlitTolerance = 6;

RunViewData syntheticRun() {
  RunViewData d;
  d.title = "synthetic run";
  for (int k = 0; k <= 40; ++k) {  // 4 s along x at 3 m/s, through the gate at x = 6
    const double t = 0.1 * k;
    d.time.push_back(t);
    d.position.emplace_back(3.0 * t, 0.0, 1.5);
    d.speed.push_back(3.0);
  }
  ViewGate gate;
  gate.id = "g0";
  gate.radius = 1.0;
  gate.thickness = 0.2;
  gate.center = {{0.0}, {Eigen::Vector3d(6.0, 0.0, 1.5)}};
  d.gates.push_back(gate);
  ViewObstacle obstacle;
  obstacle.id = "o0";
  obstacle.semi_axes = Eigen::Vector3d(0.9, 0.9, 0.9);
  for (int k = 0; k <= 8; ++k)  // sliding along -y at 1 m/s
    obstacle.center.t.push_back(0.5 * k), obstacle.center.p.emplace_back(8.0, 4.0 - 0.5 * k, 1.5);
  d.obstacles.push_back(obstacle);
  for (int r = 0; r < 4; ++r) {
    ViewPlan plan;
    plan.t = r;
    for (int k = 0; k <= 10; ++k) plan.points.emplace_back(3.0 * r + 0.6 * k, 0.1 * k, 1.5);
    d.plans.push_back(plan);
  }
  for (int k = 0; k < 20; ++k) d.detections.push_back({0.2 * k, {6.0, 0.05, 1.5}, 1.0});
  return d;
}

TEST(Viewer, JsonHasTheRunAndNoNonFiniteNumbers) {
  RunViewData d = syntheticRun();
  d.speed[3] = std::nan("");
  const nlohmann::json j = runViewJson(d);
  EXPECT_EQ(j["time"].size(), 41u);
  EXPECT_TRUE(j["speed"][3].is_null());
  EXPECT_EQ(j["gates"][0]["center"]["p"][0][0].get<double>(), 6.0);
  EXPECT_EQ(j["obstacles"][0]["center"]["t"].size(), 9u);
  EXPECT_EQ(j["plans"].size(), 4u);
  EXPECT_TRUE(d.check().empty());
}

TEST(Viewer, InconsistentDataAreRefusedWithAReason) {
  RunViewData d = syntheticRun();
  d.position.pop_back();
  EXPECT_EQ(d.check(), "flown path: times and positions differ in number");
  d = syntheticRun();
  d.obstacles[0].center.t[2] = 0.0;
  EXPECT_EQ(d.check(), "obstacle o0: times must increase");
  std::string error;
  EXPECT_FALSE(writeRunViewer(d, (fs::temp_directory_path() / "never.html").string(), &error));
  EXPECT_EQ(error, "obstacle o0: times must increase");
}

std::string chromium() {
  if (const char* env = std::getenv("RACER_CHROMIUM")) return env;
  for (const char* candidate : {"/usr/bin/chromium", "/usr/bin/chromium-browser"})
    if (fs::exists(candidate)) return candidate;
  return "";
}

/// Runs headless chromium on `url` with extra arguments; returns stdout.
std::string runChromium(const std::string& url, const std::string& extra, const fs::path& dir) {
  const fs::path profile = dir / "profile";
  fs::create_directories(profile);
  const std::string command =
      chromium() +
      " --headless --no-sandbox --disable-gpu --disable-background-networking"
      " --disable-component-update --no-first-run --user-data-dir=" +
      profile.string() +
      " --use-angle=swiftshader --enable-unsafe-swiftshader --hide-scrollbars"
      " --window-size=" +
      std::to_string(kWidth) + "," + std::to_string(kHeight) + " --virtual-time-budget=1000 " +
      extra + " '" + url + "' 2>" + (dir / "stderr.txt").string();
  std::string out;
  if (FILE* pipe = popen(command.c_str(), "r")) {
    char buffer[4096];
    std::size_t n;
    while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) out.append(buffer, n);
    pclose(pipe);
  }
  return out;
}

struct Probe {
  cv::Point drone, gate_top, obstacle;
};

/// The #status element of the dumped DOM: its text and the probes (one per probed time).
bool parseStatus(const std::string& dom, std::string* text, std::vector<Probe>* probes) {
  const std::regex status_re(R"re(<span id="status"([^>]*)>([^<]*)</span>)re");
  std::smatch m;
  if (!std::regex_search(dom, m, status_re)) return false;
  *text = m[2];
  const std::string attributes = std::regex_replace(std::string(m[1]), std::regex("&quot;"), "\"");
  const std::regex probe_re(
      R"re(\{"time":[-0-9.e]+,"drone":\[(-?\d+),(-?\d+)\],"gate_top":\[(-?\d+),(-?\d+)\],"obstacle":\[(-?\d+),(-?\d+)\]\})re");
  for (auto it = std::sregex_iterator(attributes.begin(), attributes.end(), probe_re);
       it != std::sregex_iterator(); ++it) {
    const std::smatch& pm = *it;
    auto px = [&](int i) { return cv::Point(std::stoi(pm[i]), std::stoi(pm[i + 1])); };
    probes->push_back({px(1), px(3), px(5)});
  }
  return !probes->empty();
}

bool inside(const cv::Point& p) {
  return p.x >= 2 && p.y >= 2 && p.x < kWidth - 2 && p.y < kHeight - 60;
}

TEST(Viewer, HeadlessChromiumRendersTheRunWithoutErrors) {
  if (chromium().empty()) GTEST_SKIP() << "chromium not installed (scripts/install_deps.sh)";
  if (!viewerHasThree())
    GTEST_SKIP() << "three.js not bundled into this build (npm unavailable at build time)";
  const fs::path dir =
      fs::temp_directory_path() / ("racer_viewer_test_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path page = dir / "view.html";
  std::string error;
  ASSERT_TRUE(writeRunViewer(syntheticRun(), page.string(), &error)) << error;

  // One page load reports where the drone, the gate's top and the obstacle are on screen at
  // both times (fixed canvas size, so the screenshots below match); one screenshot per time.
  const double times[2] = {1.0, 3.0};
  const std::string base =
      "file://" + page.string() + "#w=" + std::to_string(kWidth) + "&h=" + std::to_string(kHeight);
  const std::string dom = runChromium(base + "&t=1&probes=1,3", "--dump-dom", dir);
  std::string text;
  std::vector<Probe> probes;
  ASSERT_TRUE(parseStatus(dom, &text, &probes))
      << "no #status with probes in the page; chromium stderr in " << dir;
  EXPECT_EQ(text, "ok") << "errors on the page";
  ASSERT_EQ(probes.size(), 3u);  // t = 1, t = 3, then the opening time t = 1 again
  for (int i = 0; i < 2; ++i) {
    const fs::path shot = dir / ("shot" + std::to_string(i) + ".png");
    runChromium(base + "&t=" + std::to_string(times[i]), "--screenshot=" + shot.string(), dir);
    const cv::Mat image = cv::imread(shot.string());
    ASSERT_FALSE(image.empty()) << "no screenshot " << shot;
    ASSERT_EQ(image.cols, kWidth);
    const Probe& p = probes[i];
    ASSERT_TRUE(inside(p.drone) && inside(p.gate_top) && inside(p.obstacle));
    // Background (scene clear colour #f2f4f7) in the top-left corner.
    const cv::Vec3b bg = image.at<cv::Vec3b>(2, 2);
    EXPECT_NEAR(bg[2], 0xf2, kUnlitTolerance);
    EXPECT_NEAR(bg[1], 0xf4, kUnlitTolerance);
    EXPECT_NEAR(bg[0], 0xf7, kUnlitTolerance);
    // Drone: unlit #e01010.
    const cv::Vec3b drone = image.at<cv::Vec3b>(p.drone);
    EXPECT_NEAR(drone[2], 0xe0, kUnlitTolerance) << "drone pixel at t = " << times[i];
    EXPECT_NEAR(drone[1], 0x10, kUnlitTolerance);
    EXPECT_NEAR(drone[0], 0x10, kUnlitTolerance);
    // Gate (lit blue #1d4ed8) and obstacle (lit orange #f07f1a): shading scales the channels,
    // the dominant channel stays.
    const cv::Vec3b gate = image.at<cv::Vec3b>(p.gate_top);
    EXPECT_GT(gate[0], gate[2] + 60) << "gate pixel is not blue at t = " << times[i];
    EXPECT_GT(gate[0], gate[1] + 20);
    const cv::Vec3b obstacle = image.at<cv::Vec3b>(p.obstacle);
    EXPECT_GT(obstacle[2], obstacle[1] + 30) << "obstacle pixel is not orange at t = " << times[i];
    EXPECT_GT(obstacle[1], obstacle[0] + 30);
  }
  EXPECT_EQ(probes[2].drone, probes[0].drone);  // same time, same pixel
  // The run's clock moves the drone (6 m along x) and the obstacle (2 m along -y) on screen;
  // the static gate stays.
  EXPECT_GT(cv::norm(probes[1].drone - probes[0].drone), 50.0);
  EXPECT_GT(cv::norm(probes[1].obstacle - probes[0].obstacle), 20.0);
  EXPECT_LE(cv::norm(probes[1].gate_top - probes[0].gate_top), 1.0);
  fs::remove_all(dir);
}

}  // namespace
