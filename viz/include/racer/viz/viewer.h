#pragma once
// The run viewer: writeRunViewer() writes view.html, one self-contained page (three.js and the
// viewer script are embedded at build time, the run as JSON; no network at view time) showing
// the flown trajectory, gates and obstacles moving on the run's clock, the plan in flight at
// each replan and the detections, with a time slider and play/pause.

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace racer::viz::viewer {

/// Positions sampled on the run's clock (s, m); one sample means "does not move".
struct TimedPoints {
  std::vector<double> t;
  std::vector<Eigen::Vector3d> p;
};

struct ViewGate {
  std::string id;
  std::string shape = "ring";      ///< "ring" or "rectangle"
  double radius = 1.0;             ///< ring centre-line radius, m
  Eigen::Vector2d size{1.0, 1.0};  ///< rectangle opening [width, height], m
  double thickness = 0.1;          ///< tube / bar width, m
  double yaw_deg = 0.0;            ///< heading of the normal (flying direction) about z
  TimedPoints center;
};

struct ViewObstacle {
  std::string id;
  Eigen::Vector3d semi_axes{0.5, 0.5, 0.5};  ///< m (axis-aligned ellipsoid)
  TimedPoints center;
};

/// A replan: the trajectory handed on at time t, sampled (world, m).
struct ViewPlan {
  double t = 0.0;
  std::vector<Eigen::Vector3d> points;
};

struct ViewDetection {
  double t = 0.0;  ///< frame time, s
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.0;  ///< m, 0 when not a gate
};

struct RunViewData {
  std::string title;
  std::vector<double> time;               ///< s, increasing
  std::vector<Eigen::Vector3d> position;  ///< flown, world (m), one per time
  std::vector<double> speed;              ///< m/s, one per time (may be empty)
  std::vector<ViewGate> gates;
  std::vector<ViewObstacle> obstacles;
  std::vector<ViewPlan> plans;  ///< by increasing t
  std::vector<ViewDetection> detections;
  /// Empty when the data are consistent; otherwise why not (sizes, ordering, non-finite).
  std::string check() const;
};

/// The run as the page reads it (non-finite numbers become null).
nlohmann::json runViewJson(const RunViewData& data);
/// True when three.js was bundled into this build (npm package `three` at build time); without
/// it writeRunViewer() fails and says so.
bool viewerHasThree();
/// Writes the page; false with `error` set when the data are inconsistent, three.js is not
/// bundled or the file cannot be written.
bool writeRunViewer(const RunViewData& data, const std::string& path, std::string* error = nullptr);

}  // namespace racer::viz::viewer
