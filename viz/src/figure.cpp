#include "racer/viz/figure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace racer::viz::figure {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTickFontScale = 0.42;
constexpr double kLabelFontScale = 0.5;
constexpr double kTitleFontScale = 0.58;
constexpr int kTickLength = 5;  // px
constexpr int kDashLength = 8;  // px, dash and gap of dashed lines
constexpr int kDotLength = 2;   // px, dot of dotted lines (gap 4 px)

cv::Size textSize(const std::string& s, double scale, int* baseline = nullptr) {
  int b = 0;
  const cv::Size size = cv::getTextSize(s, kFont, scale, 1, &b);
  if (baseline) *baseline = b;
  return size;
}

void putText(cv::Mat& image, const std::string& s, cv::Point origin, const cv::Scalar& color,
             double scale) {
  cv::putText(image, s, origin, kFont, scale, color, 1, cv::LINE_AA);
}

/// Dashed / dotted polyline: walks the path and draws the "on" stretches.
void patternedPolyline(cv::Mat& image, const std::vector<cv::Point>& pts, const cv::Scalar& color,
                       int thickness, int on, int off) {
  double phase = 0.0;  // distance walked in the current on+off period
  for (std::size_t i = 1; i < pts.size(); ++i) {
    const cv::Point2d a = pts[i - 1], b = pts[i];
    const double length = cv::norm(b - a);
    double s = 0.0;
    while (s < length) {
      const double period_left = (phase < on ? on : on + off) - phase;
      const double step = std::min(period_left, length - s);
      if (phase < on) {
        const cv::Point2d p = a + (b - a) * (s / length), q = a + (b - a) * ((s + step) / length);
        cv::line(image, p, q, color, thickness, cv::LINE_AA);
      }
      s += step;
      phase += step;
      if (phase >= on + off) phase = 0.0;
    }
  }
}

std::vector<Eigen::Vector2d> xy(const std::vector<Eigen::Vector3d>& points) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(points.size());
  for (const auto& p : points) out.emplace_back(p.x(), p.y());
  return out;
}

}  // namespace

Range Range::of(const std::vector<double>& values, double margin) {
  Range r{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (double v : values)
    if (std::isfinite(v)) r = {std::min(r.min, v), std::max(r.max, v)};
  if (!(r.max >= r.min)) return {0.0, 1.0};
  if (r.span() < 1e-9) return {r.min - 0.5, r.max + 0.5};
  const double pad = margin * r.span();
  return {r.min - pad, r.max + pad};
}

std::vector<double> niceTicks(const Range& range, int target) {
  const double raw = range.span() / std::max(target, 1);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  std::vector<double> ticks;
  for (double t = std::ceil(range.min / step) * step; t <= range.max + 1e-9 * step; t += step)
    ticks.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  return ticks;
}

std::string tickLabel(double value, double step) {
  const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
  return buffer;
}

cv::Scalar colormap(double value, double vmin, double vmax) {
  // Viridis at 5 control points (matplotlib), linearly interpolated; RGB in 0..1.
  static const double kStops[5][3] = {{0.267, 0.005, 0.329},
                                      {0.229, 0.322, 0.546},
                                      {0.128, 0.567, 0.551},
                                      {0.369, 0.789, 0.383},
                                      {0.993, 0.906, 0.144}};
  double u = vmax > vmin ? (value - vmin) / (vmax - vmin) : 0.0;
  u = std::clamp(std::isfinite(u) ? u : 0.0, 0.0, 1.0) * 4.0;
  const int i = std::min(static_cast<int>(u), 3);
  const double f = u - i;
  double rgb[3];
  for (int c = 0; c < 3; ++c) rgb[c] = 255.0 * ((1.0 - f) * kStops[i][c] + f * kStops[i + 1][c]);
  return cv::Scalar(std::round(rgb[2]), std::round(rgb[1]), std::round(rgb[0]));
}

void drawMarker(cv::Mat& image, cv::Point c, const cv::Scalar& color, Marker marker, int size) {
  switch (marker) {
    case Marker::kCircle:
      cv::circle(image, c, size, color, cv::FILLED, cv::LINE_AA);
      break;
    case Marker::kCross:
      cv::line(image, c + cv::Point(-size, -size), c + cv::Point(size, size), color, 2,
               cv::LINE_AA);
      cv::line(image, c + cv::Point(-size, size), c + cv::Point(size, -size), color, 2,
               cv::LINE_AA);
      break;
    case Marker::kSquare:
      cv::rectangle(image, c - cv::Point(size, size), c + cv::Point(size, size), color, cv::FILLED);
      break;
  }
}

void putVerticalText(cv::Mat& image, const std::string& s, cv::Point center,
                     const cv::Scalar& color, double scale) {
  int baseline = 0;
  const cv::Size size = textSize(s, scale, &baseline);
  cv::Mat patch(size.height + baseline + 2, size.width + 2, image.type(), cv::Scalar::all(255));
  putText(patch, s, cv::Point(1, size.height + 1), color, scale);
  cv::Mat rotated;
  cv::rotate(patch, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  cv::Rect target(center.x - rotated.cols / 2, center.y - rotated.rows / 2, rotated.cols,
                  rotated.rows);
  target &= cv::Rect(0, 0, image.cols, image.rows);
  if (target.area() == 0) return;
  // Only the ink: keep what is already drawn under the white of the patch.
  cv::Mat mask;
  cv::Mat patch_roi = rotated(cv::Rect(0, 0, target.width, target.height));
  cv::inRange(patch_roi, cv::Scalar::all(255), cv::Scalar::all(255), mask);
  cv::bitwise_not(mask, mask);
  patch_roi.copyTo(image(target), mask);
}

// ---------------------------------------------------------------------------------------------

Axes::Axes(cv::Mat* image, cv::Rect area, Range x, Range y)
    : image_(image),
      area_(image ? area & cv::Rect(0, 0, image->cols, image->rows) : area),
      x_(x),
      y_(y) {}

void Axes::setEqualAspect() {
  // Same pixel spacing as toPixel: the span maps onto (size - 1) pixels.
  const double w = std::max(area_.width - 1, 1), h = std::max(area_.height - 1, 1);
  const double sx = x_.span() / w, sy = y_.span() / h;  // m per px
  if (sx > sy) {
    const double grow = (sx * h - y_.span()) / 2.0;
    y_ = {y_.min - grow, y_.max + grow};
  } else {
    const double grow = (sy * w - x_.span()) / 2.0;
    x_ = {x_.min - grow, x_.max + grow};
  }
}

cv::Point2d Axes::toPixel(double x, double y) const {
  return {area_.x + (x - x_.min) / x_.span() * (area_.width - 1),
          area_.y + (y_.max - y) / y_.span() * (area_.height - 1)};
}

cv::Point Axes::roiPixel(double x, double y) const {
  const cv::Point2d p = toPixel(x, y);
  return cv::Point(static_cast<int>(std::lround(p.x)) - area_.x,
                   static_cast<int>(std::lround(p.y)) - area_.y);
}

void Axes::drawFrame(const std::string& x_label, const std::string& y_label,
                     const std::string& title) {
  cv::Mat& image = *image_;
  const std::vector<double> xt = niceTicks(x_, std::max(3, area_.width / 90));
  const std::vector<double> yt = niceTicks(y_, std::max(3, area_.height / 60));
  const double x_step = xt.size() > 1 ? xt[1] - xt[0] : x_.span();
  const double y_step = yt.size() > 1 ? yt[1] - yt[0] : y_.span();
  const int bottom = area_.y + area_.height - 1, right = area_.x + area_.width - 1;
  int widest_y_label = 0;
  for (double t : xt) {
    const int px = static_cast<int>(std::lround(toPixel(t, 0.0).x));
    cv::line(image, {px, area_.y}, {px, bottom}, colors::kLightGrey, 1);
    cv::line(image, {px, bottom}, {px, bottom + kTickLength}, colors::kBlack, 1);
    const std::string s = tickLabel(t, x_step);
    const cv::Size size = textSize(s, kTickFontScale);
    putText(image, s, {px - size.width / 2, bottom + kTickLength + 4 + size.height}, colors::kBlack,
            kTickFontScale);
  }
  for (double t : yt) {
    const int py = static_cast<int>(std::lround(toPixel(0.0, t).y));
    cv::line(image, {area_.x, py}, {right, py}, colors::kLightGrey, 1);
    cv::line(image, {area_.x - kTickLength, py}, {area_.x, py}, colors::kBlack, 1);
    const std::string s = tickLabel(t, y_step);
    const cv::Size size = textSize(s, kTickFontScale);
    widest_y_label = std::max(widest_y_label, size.width);
    putText(image, s, {area_.x - kTickLength - 4 - size.width, py + size.height / 2},
            colors::kBlack, kTickFontScale);
  }
  cv::rectangle(image, area_, colors::kBlack, 1);
  if (!x_label.empty()) {
    const cv::Size size = textSize(x_label, kLabelFontScale);
    putText(
        image, x_label,
        {area_.x + area_.width / 2 - size.width / 2, bottom + kTickLength + 2 * size.height + 14},
        colors::kBlack, kLabelFontScale);
  }
  if (!y_label.empty())
    putVerticalText(image, y_label,
                    {area_.x - kTickLength - widest_y_label - 18, area_.y + area_.height / 2},
                    colors::kBlack, kLabelFontScale);
  if (!title.empty())
    putText(image, title, {area_.x, area_.y - 8}, colors::kBlack, kTitleFontScale);
}

void Axes::polyline(cv::Mat& roi, const std::vector<cv::Point>& pts, const cv::Scalar& color,
                    int thickness, LineStyle style) const {
  if (pts.size() < 2) return;
  switch (style) {
    case LineStyle::kSolid:
      cv::polylines(roi, pts, false, color, thickness, cv::LINE_AA);
      break;
    case LineStyle::kDashed:
      patternedPolyline(roi, pts, color, thickness, kDashLength, kDashLength);
      break;
    case LineStyle::kDotted:
      patternedPolyline(roi, pts, color, thickness, kDotLength, 2 * kDotLength);
      break;
  }
}

void Axes::line(const std::vector<Eigen::Vector2d>& points, const cv::Scalar& color, int thickness,
                LineStyle style, const std::string& label) {
  cv::Mat roi = (*image_)(area_);
  std::vector<cv::Point> pts;
  for (const auto& p : points) pts.push_back(roiPixel(p.x(), p.y()));
  polyline(roi, pts, color, thickness, style);
  if (!label.empty()) legend_.push_back({label, color, LegendEntry::kLine, style, {}, 0, 0});
}

void Axes::coloredLine(const std::vector<Eigen::Vector2d>& points,
                       const std::vector<double>& values, double vmin, double vmax, int thickness,
                       const std::string& label) {
  cv::Mat roi = (*image_)(area_);
  const std::size_t n = std::min(points.size(), values.size());
  for (std::size_t i = 1; i < n; ++i)
    cv::line(roi, roiPixel(points[i - 1].x(), points[i - 1].y()),
             roiPixel(points[i].x(), points[i].y()),
             colormap(0.5 * (values[i - 1] + values[i]), vmin, vmax), thickness, cv::LINE_AA);
  if (!label.empty())
    legend_.push_back({label, {}, LegendEntry::kColoredLine, LineStyle::kSolid, {}, vmin, vmax});
}

void Axes::scatter(const std::vector<Eigen::Vector2d>& points, const cv::Scalar& color,
                   Marker marker, int size, const std::string& label) {
  cv::Mat roi = (*image_)(area_);
  for (const auto& p : points) drawMarker(roi, roiPixel(p.x(), p.y()), color, marker, size);
  if (!label.empty())
    legend_.push_back({label, color, LegendEntry::kScatter, LineStyle::kSolid, marker, 0, 0});
}

void Axes::hline(double y, const cv::Scalar& color, LineStyle style, const std::string& label) {
  line({{x_.min, y}, {x_.max, y}}, color, 1, style, label);
}

void Axes::vline(double x, const cv::Scalar& color, LineStyle style, const std::string& label) {
  line({{x, y_.min}, {x, y_.max}}, color, 1, style, label);
}

void Axes::text(double x, double y, const std::string& s, const cv::Scalar& color, int dx, int dy) {
  cv::Mat roi = (*image_)(area_);
  putText(roi, s, roiPixel(x, y) + cv::Point(dx, dy), color, kTickFontScale);
}

std::vector<cv::Point> Axes::drawLegend(Corner corner) {
  constexpr int kPad = 6, kSwatch = 26, kRow = 18;
  std::vector<cv::Point> swatches;
  if (legend_.empty()) return swatches;
  int text_width = 0;
  for (const auto& e : legend_)
    text_width = std::max(text_width, textSize(e.label, kTickFontScale).width);
  const int w = kPad * 3 + kSwatch + text_width,
            h = kPad * 2 + kRow * static_cast<int>(legend_.size());
  const bool left = corner == Corner::kTopLeft || corner == Corner::kBottomLeft;
  const bool top = corner == Corner::kTopLeft || corner == Corner::kTopRight;
  const cv::Rect box(left ? area_.x + 8 : area_.x + area_.width - 8 - w,
                     top ? area_.y + 8 : area_.y + area_.height - 8 - h, w, h);
  cv::Mat& image = *image_;
  cv::rectangle(image, box, colors::kWhite, cv::FILLED);
  cv::rectangle(image, box, colors::kGrey, 1);
  for (std::size_t i = 0; i < legend_.size(); ++i) {
    const LegendEntry& e = legend_[i];
    const int cy = box.y + kPad + kRow * static_cast<int>(i) + kRow / 2;
    const cv::Point a(box.x + kPad, cy), b(box.x + kPad + kSwatch, cy);
    const cv::Point center((a.x + b.x) / 2, cy);
    switch (e.kind) {
      case LegendEntry::kLine: {
        const std::vector<cv::Point> pts{a, b};
        polyline(image, pts, e.color, 2, e.style);
        break;
      }
      case LegendEntry::kColoredLine:
        for (int x = a.x; x < b.x; ++x)
          cv::line(
              image, {x, cy - 1}, {x, cy + 1},
              colormap(e.vmin + (e.vmax - e.vmin) * (x - a.x) / (b.x - a.x - 1), e.vmin, e.vmax),
              1);
        break;
      case LegendEntry::kScatter:
        drawMarker(image, center, e.color, e.marker, 4);
        break;
    }
    putText(image, e.label, {b.x + kPad, cy + 5}, colors::kBlack, kTickFontScale);
    swatches.push_back(center);
  }
  return swatches;
}

cv::Rect Axes::drawColorBar(double vmin, double vmax, const std::string& label, int width) {
  cv::Mat& image = *image_;
  const cv::Rect bar(area_.x + area_.width + 12, area_.y, width, area_.height);
  for (int y = 0; y < bar.height; ++y) {
    const double v = vmax - (vmax - vmin) * y / std::max(bar.height - 1, 1);
    cv::line(image, {bar.x, bar.y + y}, {bar.x + bar.width - 1, bar.y + y}, colormap(v, vmin, vmax),
             1);
  }
  cv::rectangle(image, bar, colors::kBlack, 1);
  const Range r{vmin, vmax};
  const std::vector<double> ticks = niceTicks(r, 5);
  const double step = ticks.size() > 1 ? ticks[1] - ticks[0] : r.span();
  int widest = 0;
  for (double t : ticks) {
    const int y =
        bar.y + static_cast<int>(std::lround((vmax - t) / (vmax - vmin) * (bar.height - 1)));
    cv::line(image, {bar.x + bar.width, y}, {bar.x + bar.width + kTickLength, y}, colors::kBlack,
             1);
    const std::string s = tickLabel(t, step);
    const cv::Size size = textSize(s, kTickFontScale);
    widest = std::max(widest, size.width);
    putText(image, s, {bar.x + bar.width + kTickLength + 3, y + size.height / 2}, colors::kBlack,
            kTickFontScale);
  }
  putVerticalText(image, label,
                  {bar.x + bar.width + kTickLength + widest + 16, bar.y + bar.height / 2},
                  colors::kBlack, kLabelFontScale);
  return bar;
}

// ---------------------------------------------------------------------------------------------
// Run figure

namespace {

constexpr int kWidth = 1200;
constexpr int kTopViewHeight = 640;
constexpr int kPanelHeight = 150;
constexpr int kMarginLeft = 80, kMarginRight = 190, kMarginTop = 50, kGap = 70;

void drawGate(Axes& axes, cv::Mat& image, const GateMark& gate, const cv::Scalar& color,
              int thickness, bool with_label) {
  const double yaw = gate.yaw_deg * M_PI / 180.0;
  const Eigen::Vector2d n(std::cos(yaw), std::sin(yaw));
  const Eigen::Vector2d h(-n.y(), n.x());
  const Eigen::Vector2d c = gate.center.head<2>();
  axes.line({c - gate.extent * h, c + gate.extent * h}, color, thickness);
  constexpr double kNormalLength = 1.2;  // m
  const cv::Point2d a = axes.toPixel(c.x(), c.y());
  const cv::Point2d b = axes.toPixel(c.x() + kNormalLength * n.x(), c.y() + kNormalLength * n.y());
  cv::Mat roi = image(axes.area());
  const cv::Point2d o(axes.area().x, axes.area().y);
  cv::arrowedLine(roi, a - o, b - o, color, 1, cv::LINE_AA, 0, 0.3);
  if (with_label)
    axes.text(c.x() + 1.4 * gate.extent * h.x(), c.y() + 1.4 * gate.extent * h.y(), gate.id, color,
              -4, 4);
}

}  // namespace

cv::Mat renderRunPlot(const RunPlotData& data, RunPlotLayout* layout) {
  struct Panel {
    const std::vector<double>* values;
    std::string label, title;
    cv::Scalar color;
    std::vector<std::pair<double, std::string>> limits;
  };
  std::vector<Panel> panels;
  auto add_panel = [&](const std::vector<double>& v, const std::string& label,
                       const std::string& title, const cv::Scalar& color,
                       std::vector<std::pair<double, std::string>> limits) {
    if (v.empty() || data.time.size() != v.size()) return;
    std::vector<std::pair<double, std::string>> finite;
    for (auto& l : limits)
      if (std::isfinite(l.first)) finite.push_back(l);
    panels.push_back({&v, label, title, color, finite});
  };
  char buf[64];
  std::snprintf(buf, sizeof buf, "limit %.1f m/s", data.speed_limit);
  add_panel(data.speed, "speed [m/s]", "Speed", colors::kBlue, {{data.speed_limit, buf}});
  std::snprintf(buf, sizeof buf, "max %.1f N", data.thrust_max);
  const std::string thrust_max_label = buf;
  std::snprintf(buf, sizeof buf, "min %.1f N", data.thrust_min);
  add_panel(data.thrust, "thrust [N]", "Collective thrust", colors::kPurple,
            {{data.thrust_max, thrust_max_label}, {data.thrust_min, buf}});
  std::snprintf(buf, sizeof buf, "limit %.1f rad/s", data.body_rate_max);
  add_panel(data.body_rate, "rate [rad/s]", "Body rate", colors::kGreen,
            {{data.body_rate_max, buf}});

  const int height = kMarginTop + kTopViewHeight + 60 +
                     static_cast<int>(panels.size()) * (kPanelHeight + kGap) + 10;
  cv::Mat image(height, kWidth, CV_8UC3, colors::kWhite);
  RunPlotLayout out;
  out.size = image.size();

  // Top view: every point shown decides the extent.
  std::vector<double> xs, ys;
  auto collect = [&](const std::vector<Eigen::Vector3d>& pts, double pad) {
    for (const auto& p : pts) {
      xs.push_back(p.x() - pad), xs.push_back(p.x() + pad);
      ys.push_back(p.y() - pad), ys.push_back(p.y() + pad);
    }
  };
  collect(data.flown_position, 0.0);
  collect(data.planned_path, 0.0);
  collect(data.global_reference, 0.0);
  collect(data.detections, 0.0);
  for (const auto* gates : {&data.prior_gates, &data.true_gates})
    for (const auto& g : *gates) collect({g.center}, g.extent + 1.0);
  for (const auto& path : data.obstacle_paths) collect(path, 0.5);
  const cv::Rect top_area(kMarginLeft, kMarginTop, kWidth - kMarginLeft - kMarginRight,
                          kTopViewHeight);
  Axes top(&image, top_area, Range::of(xs), Range::of(ys));
  top.setEqualAspect();
  top.drawFrame("x [m]", "y [m]", data.title.empty() ? "Top view" : "Top view: " + data.title);
  out.top_view = top.area();
  out.top_x = top.xRange();
  out.top_y = top.yRange();

  for (std::size_t i = 0; i < data.obstacle_paths.size(); ++i) {
    const auto& path = data.obstacle_paths[i];
    top.line(xy(path), colors::kOrange, 2, LineStyle::kSolid, i == 0 ? "obstacle swept path" : "");
    if (i < data.obstacle_radii.size() && !path.empty()) {
      const double r = data.obstacle_radii[i];
      for (const auto& end : {path.front(), path.back()}) {
        std::vector<Eigen::Vector2d> circle;
        for (int k = 0; k <= 36; ++k)
          circle.emplace_back(end.x() + r * std::cos(k * M_PI / 18),
                              end.y() + r * std::sin(k * M_PI / 18));
        top.line(circle, colors::kOrange, 1);
      }
    }
  }
  if (!data.global_reference.empty())
    top.line(xy(data.global_reference), colors::kGrey, 2, LineStyle::kDashed, "global reference");
  if (!data.planned_path.empty())
    top.line(xy(data.planned_path), colors::kMagenta, 2, LineStyle::kSolid, "planned path");
  double vmin = 0.0, vmax = 1.0;
  const bool have_flown =
      !data.flown_position.empty() && data.flown_speed.size() == data.flown_position.size();
  if (have_flown) {
    const Range r = Range::of(data.flown_speed, 0.0);
    vmin = 0.0;
    vmax = std::max(r.max, 1.0);
    top.coloredLine(xy(data.flown_position), data.flown_speed, vmin, vmax, 3,
                    "flown path (colour: speed)");
  }
  for (std::size_t i = 0; i < data.prior_gates.size(); ++i)
    drawGate(top, image, data.prior_gates[i], colors::kGrey, 2, false);
  if (!data.prior_gates.empty()) top.line({}, colors::kGrey, 2, LineStyle::kSolid, "prior gate");
  for (const auto& g : data.true_gates) drawGate(top, image, g, colors::kBlack, 3, true);
  if (!data.true_gates.empty()) top.line({}, colors::kBlack, 3, LineStyle::kSolid, "true gate");
  if (!data.detections.empty())
    top.scatter(xy(data.detections), colors::kRed, Marker::kCross, 4, "gate detection");
  top.drawLegend(Corner::kTopLeft);
  if (have_flown) {
    out.color_bar = top.drawColorBar(vmin, vmax, "speed [m/s]");
    out.speed_max = vmax;
  }

  // Time panels, sharing the time axis.
  const Range t_range = Range::of(data.time, 0.0);
  int y = kMarginTop + kTopViewHeight + 60;
  for (std::size_t i = 0; i < panels.size(); ++i) {
    const Panel& p = panels[i];
    std::vector<double> values = *p.values;
    for (const auto& l : p.limits) values.push_back(l.first);
    Range vr = Range::of(values, 0.08);
    if (vr.min > 0.0 && vr.min < 0.3 * vr.max) vr.min = 0.0;  // show zero when it is close
    Axes axes(&image, cv::Rect(kMarginLeft, y, kWidth - kMarginLeft - kMarginRight, kPanelHeight),
              t_range, vr);
    const bool last = i + 1 == panels.size();
    axes.drawFrame(last ? "time [s]" : "", p.label, p.title);
    for (std::size_t k = 0; k < data.gate_crossing_times.size(); ++k)
      axes.vline(data.gate_crossing_times[k], colors::kGrey, LineStyle::kDotted,
                 k == 0 ? "gate crossing" : "");
    for (const auto& l : p.limits) axes.hline(l.first, colors::kRed, LineStyle::kDashed, l.second);
    std::vector<Eigen::Vector2d> pts;
    for (std::size_t k = 0; k < data.time.size(); ++k)
      pts.emplace_back(data.time[k], (*p.values)[k]);
    axes.line(pts, p.color, 2);
    axes.drawLegend(Corner::kTopRight);
    out.panels.push_back(axes.area());
    y += kPanelHeight + kGap;
  }
  if (layout) *layout = out;
  return image;
}

bool writeRunPlot(const RunPlotData& data, const std::string& path) {
  try {
    return cv::imwrite(path, renderRunPlot(data));
  } catch (const cv::Exception&) {
    return false;
  }
}

}  // namespace racer::viz::figure
