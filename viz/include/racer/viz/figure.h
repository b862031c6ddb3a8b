#pragma once
// A small plotting toolkit on OpenCV images: axes with metric ticks and labels, line / coloured
// line / scatter series, horizontal and vertical reference lines, legends and colour bars; and
// writeRunPlot(), the run figure of `racer simulate` / `racer replay` (top view plus time
// panels) from plain data.

#include <Eigen/Core>
#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace racer::viz::figure {

/// Colours (OpenCV order: blue, green, red).
namespace colors {
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrey(150, 150, 150);
const cv::Scalar kLightGrey(225, 225, 225);
const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBlue(180, 110, 30);
const cv::Scalar kOrange(20, 130, 245);
const cv::Scalar kGreen(60, 160, 40);
const cv::Scalar kRed(40, 40, 215);
const cv::Scalar kPurple(160, 60, 130);
const cv::Scalar kMagenta(200, 40, 200);
}  // namespace colors

enum class LineStyle { kSolid, kDashed, kDotted };
enum class Marker { kCircle, kCross, kSquare };
enum class Corner { kTopLeft, kTopRight, kBottomLeft, kBottomRight };

/// Closed interval of data values.
struct Range {
  double min = 0.0;
  double max = 1.0;
  /// Smallest range holding all values (with `margin` of the span added on both sides); a
  /// degenerate span becomes +-0.5.
  static Range of(const std::vector<double>& values, double margin = 0.05);
  Range united(const Range& other) const {
    return {std::min(min, other.min), std::max(max, other.max)};
  }
  double span() const { return max - min; }
};

/// "Nice" tick positions (1, 2 or 5 times a power of ten) inside `range`, about `target` of them.
std::vector<double> niceTicks(const Range& range, int target = 6);
/// Tick label: as few decimals as the tick step needs.
std::string tickLabel(double value, double step);

/// Colour of `value` on a perceptual map (viridis) between vmin (dark blue) and vmax (yellow).
cv::Scalar colormap(double value, double vmin, double vmax);

/// One plotting area of a Figure's image. Data are drawn clipped to the area.
class Axes {
 public:
  /// `area`: pixel rectangle of the data area (ticks and labels go outside it). A null image
  /// gives a mapping-only Axes (toPixel).
  Axes(cv::Mat* image, cv::Rect area, Range x, Range y);
  /// Widens x or y so that one metre spans the same number of pixels on both axes.
  void setEqualAspect();

  const cv::Rect& area() const { return area_; }
  const Range& xRange() const { return x_; }
  const Range& yRange() const { return y_; }
  /// Pixel of a data point (may lie outside the area).
  cv::Point2d toPixel(double x, double y) const;

  /// Frame, grid, ticks and tick labels, axis labels and a title. Call before the data.
  void drawFrame(const std::string& x_label, const std::string& y_label,
                 const std::string& title = "");

  void line(const std::vector<Eigen::Vector2d>& points, const cv::Scalar& color, int thickness = 2,
            LineStyle style = LineStyle::kSolid, const std::string& label = "");
  /// A line whose colour follows `values` on colormap(vmin, vmax).
  void coloredLine(const std::vector<Eigen::Vector2d>& points, const std::vector<double>& values,
                   double vmin, double vmax, int thickness = 3, const std::string& label = "");
  void scatter(const std::vector<Eigen::Vector2d>& points, const cv::Scalar& color,
               Marker marker = Marker::kCircle, int size = 4, const std::string& label = "");
  /// Horizontal / vertical reference lines across the area (limits, events).
  void hline(double y, const cv::Scalar& color, LineStyle style = LineStyle::kDashed,
             const std::string& label = "");
  void vline(double x, const cv::Scalar& color, LineStyle style = LineStyle::kDotted,
             const std::string& label = "");
  /// Text at a data point (pixel offset dx, dy), clipped to the area.
  void text(double x, double y, const std::string& s, const cv::Scalar& color, int dx = 0,
            int dy = 0);

  /// Box listing every labelled series; returns the centre pixel of each entry's swatch.
  std::vector<cv::Point> drawLegend(Corner corner = Corner::kTopRight);
  /// Vertical colour bar right of the area, with ticks and a label; returns its rectangle.
  cv::Rect drawColorBar(double vmin, double vmax, const std::string& label, int width = 14);

 private:
  struct LegendEntry {
    std::string label;
    cv::Scalar color;
    enum Kind { kLine, kColoredLine, kScatter } kind;
    LineStyle style;
    Marker marker;
    double vmin, vmax;
  };
  void polyline(cv::Mat& roi, const std::vector<cv::Point>& pts, const cv::Scalar& color,
                int thickness, LineStyle style) const;
  cv::Point roiPixel(double x, double y) const;

  cv::Mat* image_;
  cv::Rect area_;
  Range x_, y_;
  std::vector<LegendEntry> legend_;
};

/// Draws `marker` of the given size centred at `center` (image pixels).
void drawMarker(cv::Mat& image, cv::Point center, const cv::Scalar& color, Marker marker, int size);
/// Text rotated by 90 degrees counter-clockwise (for y labels), centred at `center`.
void putVerticalText(cv::Mat& image, const std::string& s, cv::Point center,
                     const cv::Scalar& color, double scale = 0.5);

/// A gate seen from above, as data (no track types): bar across the opening of half width
/// `extent`, normal pointing along yaw.
struct GateMark {
  std::string id;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double yaw_deg = 0.0;
  double extent = 1.0;  ///< m
};

/// Everything the run figure shows, in the world frame (m, s). Empty vectors are skipped; a
/// time panel is drawn only when its series is non-empty; NaN limits are not drawn.
struct RunPlotData {
  std::string title;
  // Top view.
  std::vector<Eigen::Vector3d> flown_position;  ///< flown path ...
  std::vector<double> flown_speed;              ///< ... and its speed (m/s), same length
  std::vector<Eigen::Vector3d> planned_path;    ///< e.g. the last plan in flight
  std::vector<Eigen::Vector3d> global_reference;
  std::vector<GateMark> prior_gates;  ///< the map the run started from
  std::vector<GateMark> true_gates;   ///< where the gates really were (at rest / motion centre)
  std::vector<std::vector<Eigen::Vector3d>> obstacle_paths;  ///< swept centres per obstacle
  std::vector<double> obstacle_radii;       ///< m, horizontal size drawn at the path's ends
  std::vector<Eigen::Vector3d> detections;  ///< detected gate centres (world)
  // Time panels.
  std::vector<double> time;       ///< s
  std::vector<double> speed;      ///< m/s
  std::vector<double> thrust;     ///< N (collective)
  std::vector<double> body_rate;  ///< rad/s (norm)
  double speed_limit = std::numeric_limits<double>::quiet_NaN();
  double thrust_max = std::numeric_limits<double>::quiet_NaN();
  double thrust_min = std::numeric_limits<double>::quiet_NaN();
  double body_rate_max = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> gate_crossing_times;  ///< s, drawn as vertical lines on every panel
};

/// Layout of the run figure (pixels), exposed so tests can find things.
struct RunPlotLayout {
  cv::Size size;
  cv::Rect top_view;             ///< data area of the top view ...
  Range top_x, top_y;            ///< ... and its data ranges (m), equal aspect
  double speed_max = 0.0;        ///< m/s, top of the colour bar
  std::vector<cv::Rect> panels;  ///< data areas of the time panels, top to bottom
  cv::Rect color_bar;            ///< empty when no flown speed
};

/// Renders the run figure; `layout` (optional) receives where things went.
cv::Mat renderRunPlot(const RunPlotData& data, RunPlotLayout* layout = nullptr);
/// renderRunPlot() written as PNG; false when the file cannot be written.
bool writeRunPlot(const RunPlotData& data, const std::string& path);

}  // namespace racer::viz::figure
