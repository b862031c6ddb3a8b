#include "racer/viz/viewer.h"

#include <cctype>
#include <cmath>
#include <fstream>


namespace racer::viz::viewer {
namespace {
// JSON has no Inf or NaN: such numbers become null (the page draws nothing for them).
nlohmann::json finiteOrNull(double value) {
  return std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr);
}
}  // namespace

namespace assets {
// Defined in the generated viewer_assets.cpp (cmake/ViewerAssets.cmake): null-terminated
// arrays of string pieces.
extern const char* const kThreeJs[];
extern const char* const kViewerJs[];
}  // namespace assets

namespace {

std::string joined(const char* const* pieces) {
  std::string out;
  for (; *pieces; ++pieces) out += *pieces;
  return out;
}

nlohmann::json point(const Eigen::Vector3d& p) {
  return {finiteOrNull(p.x()), finiteOrNull(p.y()), finiteOrNull(p.z())};
}

nlohmann::json points(const std::vector<Eigen::Vector3d>& ps) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& p : ps) out.push_back(point(p));
  return out;
}

nlohmann::json numbers(const std::vector<double>& vs) {
  nlohmann::json out = nlohmann::json::array();
  for (double v : vs) out.push_back(finiteOrNull(v));
  return out;
}

nlohmann::json timed(const TimedPoints& tp) { return {{"t", numbers(tp.t)}, {"p", points(tp.p)}}; }

bool allFinite(const std::vector<Eigen::Vector3d>& ps) {
  for (const auto& p : ps)
    if (!p.allFinite()) return false;
  return true;
}

std::string checkTimed(const TimedPoints& tp, const std::string& what) {
  if (tp.p.empty()) return what + ": no positions";
  if (tp.t.size() != tp.p.size()) return what + ": times and positions differ in number";
  for (std::size_t i = 1; i < tp.t.size(); ++i)
    if (!(tp.t[i] > tp.t[i - 1])) return what + ": times must increase";
  if (!allFinite(tp.p)) return what + ": non-finite position";
  return "";
}

/// Text safe inside a <script> element: "</script" (any case) would end the element early;
/// "<\/script" means the same inside JS strings, regular expressions and JSON.
std::string scriptSafe(const std::string& s) {
  static const std::string kEnd = "</script";
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    bool end = s.compare(i, 2, "</") == 0 && i + kEnd.size() <= s.size();
    for (std::size_t k = 2; end && k < kEnd.size(); ++k)
      end = std::tolower(static_cast<unsigned char>(s[i + k])) == kEnd[k];
    if (end) {
      out += "<\\/";
      ++i;
    } else {
      out += s[i];
    }
  }
  return out;
}

std::string htmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

constexpr const char* kStyle = R"css(
html, body { margin: 0; height: 100%; overflow: hidden; font: 13px sans-serif; background: #f2f4f7; }
#view { position: absolute; left: 0; top: 0; width: 100vw; height: 100vh; display: block; }
#hud { position: absolute; left: 0; right: 0; bottom: 0; padding: 6px 12px; display: flex;
       gap: 10px; align-items: center; background: rgba(255,255,255,0.85); }
#hud input[type=range] { flex: 1; }
#title { position: absolute; left: 12px; top: 8px; font-weight: bold; }
#legend { position: absolute; right: 12px; top: 8px; background: rgba(255,255,255,0.85);
          padding: 4px 8px; line-height: 1.5; }
#legend span { display: inline-block; width: 14px; height: 4px; margin-right: 6px;
               vertical-align: middle; }
#status { color: #666; min-width: 20px; }
)css";

}  // namespace

std::string RunViewData::check() const {
  if (time.size() != position.size()) return "flown path: times and positions differ in number";
  if (!speed.empty() && speed.size() != time.size())
    return "flown path: speeds and times differ in number";
  for (std::size_t i = 1; i < time.size(); ++i)
    if (!(time[i] > time[i - 1])) return "flown path: times must increase";
  if (!allFinite(position)) return "flown path: non-finite position";
  for (const auto& g : gates) {
    if (g.shape != "ring" && g.shape != "rectangle")
      return "gate " + g.id + ": shape must be ring or rectangle";
    if (const std::string why = checkTimed(g.center, "gate " + g.id); !why.empty()) return why;
  }
  for (const auto& o : obstacles)
    if (const std::string why = checkTimed(o.center, "obstacle " + o.id); !why.empty()) return why;
  for (std::size_t i = 1; i < plans.size(); ++i)
    if (plans[i].t < plans[i - 1].t) return "plans: times must not decrease";
  return "";
}

nlohmann::json runViewJson(const RunViewData& d) {
  nlohmann::json gates = nlohmann::json::array();
  for (const auto& g : d.gates)
    gates.push_back({{"id", g.id},
                     {"shape", g.shape},
                     {"radius", finiteOrNull(g.radius)},
                     {"size", {finiteOrNull(g.size.x()), finiteOrNull(g.size.y())}},
                     {"thickness", finiteOrNull(g.thickness)},
                     {"yaw_deg", finiteOrNull(g.yaw_deg)},
                     {"center", timed(g.center)}});
  nlohmann::json obstacles = nlohmann::json::array();
  for (const auto& o : d.obstacles)
    obstacles.push_back(
        {{"id", o.id}, {"semi_axes", point(o.semi_axes)}, {"center", timed(o.center)}});
  nlohmann::json plans = nlohmann::json::array();
  for (const auto& p : d.plans)
    plans.push_back({{"t", finiteOrNull(p.t)}, {"points", points(p.points)}});
  nlohmann::json detections = nlohmann::json::array();
  for (const auto& det : d.detections)
    detections.push_back({{"t", finiteOrNull(det.t)},
                          {"center", point(det.center)},
                          {"radius", finiteOrNull(det.radius)}});
  return {{"title", d.title},
          {"time", numbers(d.time)},
          {"position", points(d.position)},
          {"speed", numbers(d.speed)},
          {"gates", gates},
          {"obstacles", obstacles},
          {"plans", plans},
          {"detections", detections}};
}

bool viewerHasThree() { return assets::kThreeJs[0] != nullptr; }

bool writeRunViewer(const RunViewData& data, const std::string& path, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (const std::string why = data.check(); !why.empty()) return fail(why);
  if (!viewerHasThree())
    return fail("three.js was not bundled into this build (npm package three; see viewer/)");
  std::ofstream out(path, std::ios::binary);
  if (!out) return fail(path + ": cannot write");
  const std::string title = data.title.empty() ? "racer run" : data.title;
  out << "<!doctype html>\n<html><head><meta charset=\"utf-8\">\n<title>" << htmlEscape(title)
      << "</title>\n<style>" << kStyle << "</style></head>\n<body>\n"
      << "<canvas id=\"view\"></canvas>\n<div id=\"title\"></div>\n"
      << "<div id=\"legend\">"
         "<div><span style=\"background:#1a1a1a\"></span>flown (faint: still to fly)</div>"
         "<div><span style=\"background:#e01010\"></span>drone</div>"
         "<div><span style=\"background:#c026d3\"></span>plan in flight</div>"
         "<div><span style=\"background:#1d4ed8\"></span>gate</div>"
         "<div><span style=\"background:#f07f1a\"></span>obstacle</div>"
         "<div><span style=\"background:#16a34a\"></span>detection (last 0.5 s)</div>"
         "</div>\n"
      << "<div id=\"hud\"><button id=\"play\">pause</button><span id=\"clock\"></span>"
         "<input id=\"time\" type=\"range\"><span id=\"status\"></span></div>\n"
      << "<script>\n"
      << scriptSafe(joined(assets::kThreeJs)) << "\n</script>\n"
      << "<script id=\"run-data\" type=\"application/json\">"
      << scriptSafe(runViewJson(data).dump()) << "</script>\n"
      << "<script>\n"
      << scriptSafe(joined(assets::kViewerJs)) << "\n</script>\n"
      << "</body></html>\n";
  out.close();
  if (!out) return fail(path + ": write failed");
  return true;
}

}  // namespace racer::viz::viewer
