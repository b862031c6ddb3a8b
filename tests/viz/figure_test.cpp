// Plot toolkit: ticks, pixel mapping, and rendered pixels (frame, ticks, series, legend
// swatches, colour bar) at positions the API reports.
#include "racer/viz/figure.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

namespace {

using namespace racer::viz::figure;

// Anti-aliased drawing blends edges; a pixel at the centre of a 2-3 px wide stroke keeps its
// colour to within this many levels per channel.
constexpr int kColorTolerance = 40;

bool near(const cv::Vec3b& pixel, const cv::Scalar& color, int tol = kColorTolerance) {
  for (int c = 0; c < 3; ++c)
    if (std::abs(pixel[c] - static_cast<int>(color[c])) > tol) return false;
  return true;
}

cv::Vec3b at(const cv::Mat& image, cv::Point2d p) {
  return image.at<cv::Vec3b>(static_cast<int>(std::lround(p.y)),
                             static_cast<int>(std::lround(p.x)));
}

TEST(Figure, NiceTicksAreRoundAndInside) {
  const std::vector<double> t = niceTicks({-0.3, 9.7}, 5);
  ASSERT_EQ(t.size(), 5u);  // step 2: 0, 2, 4, 6, 8
  EXPECT_DOUBLE_EQ(t.front(), 0.0);
  EXPECT_DOUBLE_EQ(t[1] - t[0], 2.0);
  EXPECT_EQ(tickLabel(2.5, 0.5), "2.5");
  EXPECT_EQ(tickLabel(20.0, 10.0), "20");
  EXPECT_EQ(niceTicks({0.0, 0.07}, 7)[1], 0.01);
}

TEST(Figure, ColormapRunsFromDarkBlueToYellow) {
  const cv::Scalar low = colormap(0.0, 0.0, 1.0), high = colormap(1.0, 0.0, 1.0);
  EXPECT_GT(low[0], low[1]);                 // blue > green at the low end (BGR)
  EXPECT_GT(high[2], high[0]);               // red > blue at the high end (yellow)
  EXPECT_EQ(colormap(-5.0, 0.0, 1.0), low);  // clamped
  EXPECT_EQ(colormap(7.0, 0.0, 1.0), high);
}

TEST(Figure, EqualAspectGivesSquareMetres) {
  cv::Mat image(300, 500, CV_8UC3, colors::kWhite);
  Axes axes(&image, {50, 20, 401, 201}, {0.0, 10.0}, {0.0, 10.0});
  axes.setEqualAspect();
  const cv::Point2d o = axes.toPixel(0.0, 0.0), x = axes.toPixel(1.0, 0.0),
                    y = axes.toPixel(0.0, 1.0);
  EXPECT_NEAR(x.x - o.x, o.y - y.y, 1e-9);     // px per metre equal on both axes
  EXPECT_NEAR(axes.yRange().min, 0.0, 1e-12);  // y was the tighter axis: unchanged
}

TEST(Figure, RendersFrameTicksSeriesLegendAndColorBar) {
  cv::Mat image(400, 640, CV_8UC3, colors::kWhite);
  const cv::Rect area(80, 40, 400, 300);
  Axes axes(&image, area, {0.0, 10.0}, {0.0, 5.0});
  axes.drawFrame("x [m]", "y [m]", "test");
  axes.line({{0.0, 0.0}, {10.0, 5.0}}, colors::kRed, 3, LineStyle::kSolid, "red line");
  axes.scatter({{2.0, 4.0}}, colors::kBlue, Marker::kSquare, 5, "blue squares");
  axes.hline(1.0, colors::kGreen, LineStyle::kDashed, "limit");
  const std::vector<cv::Point> swatches = axes.drawLegend(Corner::kBottomRight);
  const cv::Rect bar = axes.drawColorBar(0.0, 20.0, "speed [m/s]");

  // Frame: black at the left edge away from ticks; tick mark below the x axis at x = 5.
  EXPECT_TRUE(near(image.at<cv::Vec3b>(area.y + 150, area.x), colors::kBlack, 0));
  const cv::Point2d tick = axes.toPixel(5.0, 0.0);
  EXPECT_TRUE(near(at(image, tick + cv::Point2d(0, 3)), colors::kBlack, 0));
  EXPECT_TRUE(near(at(image, tick + cv::Point2d(3, 3)), colors::kWhite, 0));  // beside the tick
  // The red diagonal passes through its data midpoint; the square sits at (2, 4).
  EXPECT_TRUE(near(at(image, axes.toPixel(5.0, 2.5)), colors::kRed));
  EXPECT_TRUE(near(at(image, axes.toPixel(2.0, 4.0)), colors::kBlue, 0));
  // Background inside the area, away from grid lines, stays white.
  EXPECT_TRUE(near(at(image, axes.toPixel(9.5, 0.5)), colors::kWhite, 0));
  // Legend swatches carry the series colours.
  ASSERT_EQ(swatches.size(), 3u);
  EXPECT_TRUE(near(image.at<cv::Vec3b>(swatches[0]), colors::kRed));
  EXPECT_TRUE(near(image.at<cv::Vec3b>(swatches[1]), colors::kBlue, 0));
  // Colour bar: row r (from the top) shows colormap(max - (max - min) r / (height - 1)), to one
  // level of rounding.
  for (int row : {2, bar.height / 2, bar.height - 3}) {
    const double v = 20.0 - 20.0 * row / (bar.height - 1);
    EXPECT_TRUE(
        near(image.at<cv::Vec3b>(bar.y + row, bar.x + bar.width / 2), colormap(v, 0.0, 20.0), 1))
        << "colour bar row " << row;
  }
  EXPECT_GT(colormap(20.0, 0.0, 20.0)[2], 240);  // the top end is yellow
  // Data outside the area are clipped: nothing drawn left of the frame by the line.
  EXPECT_TRUE(near(at(image, axes.toPixel(-1.0, -0.5)), colors::kWhite, 0));
}

racer::viz::figure::RunPlotData syntheticRun() {
  RunPlotData d;
  d.title = "synthetic";
  for (int k = 0; k <= 200; ++k) {
    const double t = 0.05 * k, a = 2.0 * M_PI * t / 10.0;
    d.flown_position.emplace_back(10.0 * std::cos(a), 6.0 * std::sin(a), 1.5);
    d.flown_speed.push_back(2.0 + 0.8 * t);
    d.time.push_back(t);
    d.speed.push_back(2.0 + 0.8 * t);
    d.thrust.push_back(8.0 + std::sin(t));
    d.body_rate.push_back(1.0 + 0.5 * std::cos(t));
    d.global_reference.emplace_back(10.5 * std::cos(a), 6.5 * std::sin(a), 1.5);
  }
  for (int k = 0; k <= 20; ++k) d.planned_path.emplace_back(10.0 - 0.2 * k, 0.3 * k, 1.5);
  d.true_gates.push_back({"g0", {10.0, 0.0, 1.5}, 90.0, 1.0});
  d.prior_gates.push_back({"g0", {10.4, 0.2, 1.5}, 90.0, 1.0});
  d.obstacle_paths.push_back({{0.0, -1.0, 1.5}, {0.0, 1.0, 1.5}});
  d.obstacle_radii.push_back(0.5);
  d.detections.emplace_back(10.1, 0.05, 1.5);
  d.speed_limit = 12.0;
  d.thrust_max = 10.0;
  d.thrust_min = 1.0;
  d.body_rate_max = 3.0;
  d.gate_crossing_times = {2.5, 7.5};
  return d;
}

TEST(Figure, RunPlotDrawsFlownPathBySpeedAndPanelsWithLimits) {
  const RunPlotData d = syntheticRun();
  RunPlotLayout layout;
  const cv::Mat image = renderRunPlot(d, &layout);
  ASSERT_EQ(layout.panels.size(), 3u);
  EXPECT_EQ(image.size(), layout.size);
  // The flown path at t = 5 s is at (-10, 0) m flying 6 m/s: its pixel has that speed's colour.
  Axes top(nullptr, layout.top_view, layout.top_x, layout.top_y);
  EXPECT_DOUBLE_EQ(layout.speed_max, 10.0);
  EXPECT_TRUE(near(at(image, top.toPixel(-10.0, 0.0)), colormap(6.0, 0.0, 10.0), 12));
  // The true gate g0 at (10, 0) faces +y (yaw 90 deg): its bar runs along x, black; 0.6 m
  // from the centre it is clear of the flown path and the detection cross.
  EXPECT_TRUE(near(at(image, top.toPixel(9.4, 0.0)), colors::kBlack, 60));
  EXPECT_FALSE(layout.color_bar.empty());
  const cv::Vec3b bar_top = image.at<cv::Vec3b>(layout.color_bar.y + 2, layout.color_bar.x + 5);
  EXPECT_TRUE(near(bar_top, colormap(1e9, 0.0, 1.0), 3));  // top of the bar is the map's max
  // Panels: the speed limit (12 m/s, dashed red) appears in the first panel.
  const cv::Rect speed = layout.panels[0];
  int red = 0;
  for (int y = speed.y; y < speed.y + speed.height; ++y)
    for (int x = speed.x; x < speed.x + speed.width; ++x)
      if (near(image.at<cv::Vec3b>(y, x), colors::kRed, 20)) ++red;
  EXPECT_GT(red, speed.width / 4);  // a dashed line across (half on), minus the legend box
  const std::string file =
      (std::filesystem::temp_directory_path() / "racer_figure_test_run.png").string();
  ASSERT_TRUE(writeRunPlot(d, file));
  const cv::Mat read = cv::imread(file);
  EXPECT_EQ(read.size(), image.size());
  std::filesystem::remove(file);
}

TEST(Figure, RunPlotWithoutTimeSeriesHasOnlyTheTopView) {
  RunPlotData d = syntheticRun();
  d.time.clear();
  d.speed.clear();
  d.thrust.clear();
  d.body_rate.clear();
  RunPlotLayout layout;
  renderRunPlot(d, &layout);
  EXPECT_TRUE(layout.panels.empty());
}

}  // namespace
