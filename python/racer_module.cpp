// Python module `racer`: the planner, the detector, MINCO and motion models from Python, through
// the same code paths (and the same one-line error messages, raised as ValueError) as the
// `racer plan`, `racer detect` and `racer traj` commands.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <limits>
#include <string>

#include "racer/viz/figure.h"
#include "racer/apps/json_commands.h"
#include "racer/io/loaders.h"
#include "racer/io/planner_config.h"
#include "racer/viz/viewer.h"
#include "racer/io/yaml_field.h"
#include "racer/core/piecewise_polynomial.h"
#include "racer/core/time_function.h"

namespace py = pybind11;

namespace racer::python {
namespace {

using apps::InputError;
using apps::YamlField;

// ---------------------------------------------------------------------------------------------
// Python <-> YAML / JSON

/// A Python value (dict, list, tuple, numpy array, str, bool, int, float, None) as a YAML node,
/// so that dict input goes through the same validating parsers as files.
YAML::Node toYaml(const py::handle& value, const std::string& where) {
  if (value.is_none()) return YAML::Node(YAML::NodeType::Null);
  if (py::isinstance<py::bool_>(value)) return YAML::Node(value.cast<bool>());
  if (py::isinstance<py::int_>(value)) return YAML::Node(value.cast<long long>());
  if (py::isinstance<py::float_>(value)) return YAML::Node(value.cast<double>());
  if (py::isinstance<py::str>(value)) return YAML::Node(value.cast<std::string>());
  if (py::isinstance<py::array>(value)) return toYaml(value.attr("tolist")(), where);
  if (py::hasattr(value, "item") && py::hasattr(value, "dtype"))  // numpy scalar
    return toYaml(value.attr("item")(), where);
  if (py::isinstance<py::dict>(value)) {
    YAML::Node map(YAML::NodeType::Map);
    for (const auto& [key, item] : value.cast<py::dict>())
      map[py::str(key).cast<std::string>()] = toYaml(item, where);
    return map;
  }
  if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
    YAML::Node seq(YAML::NodeType::Sequence);
    for (const auto& item : value) seq.push_back(toYaml(item, where));
    return seq;
  }
  throw InputError(where + ": unsupported Python value of type " +
                   py::str(value.get_type().attr("__name__")).cast<std::string>());
}

/// A YAML map from a file path (str / os.PathLike) or a dict; `label` names a dict in messages
/// (its relative paths resolve against the working directory).
YamlField fieldFrom(const py::handle& value, const std::string& label) {
  if (py::isinstance<py::dict>(value)) return YamlField(toYaml(value, label), label, "");
  if (py::isinstance<py::str>(value) || py::hasattr(value, "__fspath__"))
    return YamlField::loadFile(py::str(value).cast<std::string>());
  throw InputError(label + ": expected a file path or a dict");
}

py::object toPython(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::null:
      return py::none();
    case nlohmann::json::value_t::boolean:
      return py::bool_(j.get<bool>());
    case nlohmann::json::value_t::number_integer:
    case nlohmann::json::value_t::number_unsigned:
      return py::int_(j.get<long long>());
    case nlohmann::json::value_t::number_float:
      return py::float_(j.get<double>());
    case nlohmann::json::value_t::string:
      return py::str(j.get<std::string>());
    case nlohmann::json::value_t::array: {
      py::list list;
      for (const auto& item : j) list.append(toPython(item));
      return std::move(list);
    }
    case nlohmann::json::value_t::object: {
      py::dict dict;
      for (const auto& [key, item] : j.items()) dict[py::str(key)] = toPython(item);
      return std::move(dict);
    }
    default:
      return py::none();
  }
}

/// A JSON array of numbers (nested, rectangular) as a float64 numpy array.
py::array_t<double> toArray(const nlohmann::json& j) {
  return py::array_t<double>(py::module_::import("numpy").attr("asarray")(toPython(j), "float64"));
}

py::array_t<double> rowsArray(const std::vector<Eigen::Vector3d>& rows) {
  py::array_t<double> out({static_cast<py::ssize_t>(rows.size()), py::ssize_t{3}});
  auto view = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (int a = 0; a < 3; ++a) view(i, a) = rows[i][a];
  return out;
}

// ---------------------------------------------------------------------------------------------
// plan

/// The `trajectory` JSON of `racer plan` back as a polynomial.
core::PiecewisePolynomial polynomialFromJson(const nlohmann::json& trajectory) {
  std::vector<core::PolynomialPiece> pieces;
  for (const auto& piece : trajectory["pieces"]) {
    const auto& axes = piece["coeffs"];
    core::PolynomialPiece p;
    p.duration = piece["duration"].get<double>();
    p.coeffs.resize(3, static_cast<Eigen::Index>(axes[0].size()));
    for (int a = 0; a < 3; ++a)
      for (std::size_t k = 0; k < axes[a].size(); ++k) p.coeffs(a, k) = axes[a][k].get<double>();
    pieces.push_back(std::move(p));
  }
  return core::PiecewisePolynomial(trajectory["start_time"].get<double>(), std::move(pieces));
}

py::dict plan(const py::object& problem, double sample_dt, const std::string& config_dir) {
  if (!(sample_dt > 0.0) || !std::isfinite(sample_dt)) throw InputError("sample_dt: must be > 0");
  const YamlField root = fieldFrom(problem, "problem");
  const nlohmann::json out =
      apps::planJson(root, config_dir.empty() ? apps::defaultConfigDir() : config_dir);
  py::dict result = toPython(out);
  if (!out["trajectory"].is_null()) {
    const core::PiecewisePolynomial trajectory = polynomialFromJson(out["trajectory"]);
    const int n = static_cast<int>(std::floor(trajectory.totalDuration() / sample_dt)) + 1;
    std::vector<double> t(n + 1);
    std::vector<Eigen::Vector3d> p(n + 1), v(n + 1), a(n + 1);
    for (int i = 0; i <= n; ++i) {
      // The last sample sits exactly at the end of the trajectory.
      t[i] = i < n ? trajectory.startTime() + i * sample_dt : trajectory.endTime();
      p[i] = trajectory.position(t[i]);
      v[i] = trajectory.velocity(t[i]);
      a[i] = trajectory.acceleration(t[i]);
    }
    py::dict samples;
    samples["t"] = py::array_t<double>(static_cast<py::ssize_t>(t.size()), t.data());
    samples["position"] = rowsArray(p);
    samples["velocity"] = rowsArray(v);
    samples["acceleration"] = rowsArray(a);
    result["samples"] = samples;
  } else {
    result["samples"] = py::none();
  }
  return result;
}

// ---------------------------------------------------------------------------------------------
// detect

using DepthArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

py::dict detect(const py::array& depth_any, const py::object& camera_in, const py::object& pose,
                bool allow_nan) {
  core::PinholeCamera camera;
  std::string camera_label = "camera";
  if (py::isinstance<py::dict>(camera_in)) {
    camera = apps::parseCamera(fieldFrom(camera_in, camera_label));
  } else {
    camera_label = py::str(camera_in).cast<std::string>();
    camera = apps::loadCamera(camera_label);
  }
  std::vector<double> pose_values;
  if (!pose.is_none()) {
    const py::array_t<double, py::array::c_style | py::array::forcecast> p(pose);
    if (p.ndim() != 1) throw InputError("pose: expected 7 numbers px py pz qw qx qy qz");
    pose_values.assign(p.data(), p.data() + p.size());
  }
  const std::optional<Eigen::Isometry3d> world_T_camera =
      apps::worldTCameraFromPose(pose_values, camera, "pose");
  if (depth_any.ndim() != 2)
    throw InputError("depth: expected an H x W array of metres, got " +
                     std::to_string(depth_any.ndim()) + " dimensions");
  const DepthArray depth(depth_any);
  if (depth.shape(0) != camera.height || depth.shape(1) != camera.width)
    throw InputError("depth: array is " + std::to_string(depth.shape(0)) + " x " +
                     std::to_string(depth.shape(1)) + " (H x W) but " + camera_label + " says " +
                     std::to_string(camera.height) + " x " + std::to_string(camera.width));
  nlohmann::json out;
  {
    py::gil_scoped_release release;  // detection is pure C++
    out = apps::detectJson(camera, depth.data(), world_T_camera ? &*world_T_camera : nullptr,
                           allow_nan, "depth");
  }
  return toPython(out);
}

// ---------------------------------------------------------------------------------------------
// minco

py::dict minco(const py::object& head, const py::object& tail, const py::object& waypoints,
               const py::object& durations, const py::object& total_time,
               const py::object& pieces) {
  py::dict input;
  input["head"] = head;
  input["tail"] = tail;
  input["waypoints"] = waypoints;
  if (!durations.is_none()) input["durations"] = durations;
  if (!total_time.is_none()) input["total_time"] = total_time;
  if (!pieces.is_none()) input["pieces"] = pieces;
  const nlohmann::json out = apps::trajJson(fieldFrom(input, "minco"));
  py::dict result;
  for (const auto& [key, value] : out.items())
    result[py::str(key)] = value.is_array() ? py::object(toArray(value)) : toPython(value);
  // waypoints gradient keeps its (M - 1) x 3 shape for a single piece too.
  if (out["grad_waypoints"].empty())
    result["grad_waypoints"] = py::array_t<double>(std::vector<py::ssize_t>{0, 3});
  return result;
}

// ---------------------------------------------------------------------------------------------
// TimeFunction

class PyTimeFunction {
 public:
  PyTimeFunction(const py::object& motion, const Eigen::Vector3d& center) {
    if (!center.allFinite()) throw InputError("center: must be finite");
    std::optional<YamlField> field;
    if (py::isinstance<py::str>(motion))  // "static", as in a track file
      field = YamlField(toYaml(motion, "motion"), "motion", "");
    else if (!motion.is_none())
      field = fieldFrom(motion, "motion");
    function_ = apps::parseMotion(field, center);
  }

  /// Order 0..2 at scalar t (shape (3,)) or at an array of times (shape (N, 3)).
  py::array_t<double> at(const py::object& t, int order) const {
    const py::array_t<double, py::array::c_style | py::array::forcecast> times(t);
    std::vector<Eigen::Vector3d> rows;
    for (py::ssize_t i = 0; i < times.size(); ++i) {
      const core::KinematicState s = function_->evaluate(times.data()[i]);
      rows.push_back(order == 0 ? s.position : order == 1 ? s.velocity : s.acceleration);
    }
    py::array_t<double> out = rowsArray(rows);
    if (times.ndim() == 0) return py::array_t<double>(out.attr("reshape")(3));
    return out;
  }

  py::tuple evaluate(const py::object& t) const {
    return py::make_tuple(at(t, 0), at(t, 1), at(t, 2));
  }

 private:
  core::TimeFunctionPtr function_;
};

// ---------------------------------------------------------------------------------------------
// Run figure and run viewer from Python data (dicts of numpy arrays / lists)

std::vector<double> vectorOf(const py::dict& d, const char* key) {
  if (!d.contains(key) || d[key].is_none()) return {};
  const py::array_t<double, py::array::c_style | py::array::forcecast> a(d[key]);
  if (a.ndim() != 1) throw InputError(std::string(key) + ": expected a 1-D array");
  return std::vector<double>(a.data(), a.data() + a.size());
}

std::vector<Eigen::Vector3d> arrayPoints(const py::handle& value, const std::string& key) {
  if (value.is_none()) return {};
  const py::array_t<double, py::array::c_style | py::array::forcecast> a(
      py::reinterpret_borrow<py::object>(value));
  if (a.size() == 0) return {};
  if (a.ndim() != 2 || a.shape(1) != 3) throw InputError(key + ": expected an N x 3 array");
  std::vector<Eigen::Vector3d> out;
  for (py::ssize_t i = 0; i < a.shape(0); ++i) out.emplace_back(a.at(i, 0), a.at(i, 1), a.at(i, 2));
  return out;
}

std::vector<Eigen::Vector3d> pointsOf(const py::dict& d, const char* key) {
  return d.contains(key) ? arrayPoints(d[key], key) : std::vector<Eigen::Vector3d>{};
}

double doubleOr(const py::dict& d, const char* key, double fallback) {
  return d.contains(key) && !d[key].is_none() ? d[key].cast<double>() : fallback;
}

std::vector<viz::figure::GateMark> gateMarks(const py::dict& d, const char* key) {
  std::vector<viz::figure::GateMark> out;
  if (!d.contains(key)) return out;
  for (const auto& item : d[key]) {
    const py::dict g = item.cast<py::dict>();
    viz::figure::GateMark mark;
    mark.id = g.contains("id") ? py::str(g["id"]).cast<std::string>() : "";
    const auto c = arrayPoints(py::array_t<double>(g["center"]).attr("reshape")(1, 3), key);
    mark.center = c.at(0);
    mark.yaw_deg = doubleOr(g, "yaw_deg", 0.0);
    mark.extent = doubleOr(g, "extent", 1.0);
    out.push_back(mark);
  }
  return out;
}

void writeRunPlot(const py::dict& d, const std::string& path) {
  viz::figure::RunPlotData data;
  if (d.contains("title")) data.title = py::str(d["title"]).cast<std::string>();
  data.flown_position = pointsOf(d, "flown_position");
  data.flown_speed = vectorOf(d, "flown_speed");
  data.planned_path = pointsOf(d, "planned_path");
  data.global_reference = pointsOf(d, "global_reference");
  data.prior_gates = gateMarks(d, "prior_gates");
  data.true_gates = gateMarks(d, "true_gates");
  if (d.contains("obstacle_paths"))
    for (const auto& path_points : d["obstacle_paths"])
      data.obstacle_paths.push_back(arrayPoints(path_points, "obstacle_paths"));
  data.obstacle_radii = vectorOf(d, "obstacle_radii");
  data.detections = pointsOf(d, "detections");
  data.time = vectorOf(d, "time");
  data.speed = vectorOf(d, "speed");
  data.thrust = vectorOf(d, "thrust");
  data.body_rate = vectorOf(d, "body_rate");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  data.speed_limit = doubleOr(d, "speed_limit", nan);
  data.thrust_max = doubleOr(d, "thrust_max", nan);
  data.thrust_min = doubleOr(d, "thrust_min", nan);
  data.body_rate_max = doubleOr(d, "body_rate_max", nan);
  data.gate_crossing_times = vectorOf(d, "gate_crossing_times");
  if (!viz::figure::writeRunPlot(data, path)) throw InputError(path + ": cannot write the plot");
}

viz::viewer::TimedPoints timedOf(const py::dict& d, const std::string& what) {
  viz::viewer::TimedPoints tp;
  tp.t = vectorOf(d, "t");
  tp.p = pointsOf(d, "p");
  if (tp.t.empty() && tp.p.size() == 1) tp.t = {0.0};
  return tp;
}

void writeRunViewer(const py::dict& d, const std::string& path) {
  viz::viewer::RunViewData data;
  if (d.contains("title")) data.title = py::str(d["title"]).cast<std::string>();
  data.time = vectorOf(d, "time");
  data.position = pointsOf(d, "position");
  data.speed = vectorOf(d, "speed");
  if (d.contains("gates"))
    for (const auto& item : d["gates"]) {
      const py::dict g = item.cast<py::dict>();
      viz::viewer::ViewGate gate;
      gate.id = g.contains("id") ? py::str(g["id"]).cast<std::string>() : "";
      if (g.contains("shape")) gate.shape = py::str(g["shape"]).cast<std::string>();
      gate.radius = doubleOr(g, "radius", gate.radius);
      gate.thickness = doubleOr(g, "thickness", gate.thickness);
      gate.yaw_deg = doubleOr(g, "yaw_deg", 0.0);
      const std::vector<double> size = vectorOf(g, "size");
      if (size.size() == 2) gate.size = Eigen::Vector2d(size[0], size[1]);
      gate.center = timedOf(g["center"].cast<py::dict>(), "gate");
      data.gates.push_back(gate);
    }
  if (d.contains("obstacles"))
    for (const auto& item : d["obstacles"]) {
      const py::dict o = item.cast<py::dict>();
      viz::viewer::ViewObstacle obstacle;
      obstacle.id = o.contains("id") ? py::str(o["id"]).cast<std::string>() : "";
      const auto axes =
          arrayPoints(py::array_t<double>(o["semi_axes"]).attr("reshape")(1, 3), "semi_axes");
      obstacle.semi_axes = axes.at(0);
      obstacle.center = timedOf(o["center"].cast<py::dict>(), "obstacle");
      data.obstacles.push_back(obstacle);
    }
  if (d.contains("plans"))
    for (const auto& item : d["plans"]) {
      const py::dict p = item.cast<py::dict>();
      data.plans.push_back({p["t"].cast<double>(), pointsOf(p, "points")});
    }
  if (d.contains("detections"))
    for (const auto& item : d["detections"]) {
      const py::dict det = item.cast<py::dict>();
      const auto c =
          arrayPoints(py::array_t<double>(det["center"]).attr("reshape")(1, 3), "center");
      data.detections.push_back({det["t"].cast<double>(), c.at(0), doubleOr(det, "radius", 0.0)});
    }
  std::string error;
  if (!viz::viewer::writeRunViewer(data, path, &error)) throw InputError("run viewer: " + error);
}

}  // namespace
}  // namespace racer::python

PYBIND11_MODULE(racer, m) {
  using namespace racer::python;
  m.doc() =
      "racer: gate-constrained MINCO planning, depth gate/obstacle detection and motion models "
      "(same inputs, outputs and messages as the racer command line).";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const racer::apps::InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  m.def("plan", &plan, py::arg("problem"), py::arg("sample_dt") = 0.01,
        py::arg("config_dir") = std::string(),
        "Plans like `racer plan PROBLEM.yaml`. problem: a problem file path or a dict with the "
        "same keys (relative paths from the working directory). Returns the same fields as the "
        "command plus samples = {t, position, velocity, acceleration} (numpy, every sample_dt "
        "seconds and at the end) or None when there is no trajectory. config_dir: directory of "
        "planner.yaml (default: RACER_CONFIG_DIR or the source tree's config/).");
  m.def("detect", &detect, py::arg("depth"), py::arg("camera"), py::arg("pose") = py::none(),
        py::arg("allow_nan") = false,
        "Detects gates and obstacles like `racer detect`. depth: H x W float32 z-depth in "
        "metres (0 = no return); camera: camera file path or dict; pose: optional body pose "
        "[px, py, pz, qw, qx, qy, qz] in the world (outputs then in the world frame).");
  m.def("minco", &minco, py::arg("head"), py::arg("tail"), py::arg("waypoints"),
        py::arg("durations") = py::none(), py::arg("total_time") = py::none(),
        py::arg("pieces") = py::none(),
        "Minimum-jerk MINCO like `racer traj`. head, tail: 3 x 3 rows [p, v, a]; waypoints: "
        "(M - 1) x 3; either durations (M,) or total_time with pieces M. Returns numpy arrays "
        "coeffs (M, 3, 6; ascending powers, local time), durations, grad_waypoints, "
        "grad_durations, and floats energy (and grad_total_time for the uniform form).");
  m.def("write_run_plot", &writeRunPlot, py::arg("data"), py::arg("path"),
        "Writes the run figure (PNG): data holds the fields of racer::viz::figure::RunPlotData "
        "(flown_position N x 3, flown_speed, planned_path, global_reference, prior_gates / "
        "true_gates as [{id, center, yaw_deg, extent}], obstacle_paths, obstacle_radii, "
        "detections, time, speed, thrust, body_rate, speed_limit, thrust_max, thrust_min, "
        "body_rate_max, gate_crossing_times); missing fields are not drawn.");
  m.def("write_run_viewer", &writeRunViewer, py::arg("data"), py::arg("path"),
        "Writes the self-contained 3-D run viewer (view.html): data holds time, position "
        "(N x 3), speed, gates [{id, shape, radius, size, thickness, yaw_deg, center: {t, p}}], "
        "obstacles [{id, semi_axes, center: {t, p}}], plans [{t, points}], detections [{t, "
        "center, radius}].");
  m.attr("viewer_has_three") = racer::viz::viewer::viewerHasThree();
  py::class_<PyTimeFunction>(m, "TimeFunction",
                             "A motion model of a track file (`motion:` map) about a centre.")
      .def(py::init<const py::object&, const Eigen::Vector3d&>(), py::arg("motion"),
           py::arg("center"),
           "motion: dict like a track file's motion map (type: static, linear, back_and_forth, "
           "sinusoid, circle), 'static' or None; center: 3 numbers (m).")
      .def(
          "position", [](const PyTimeFunction& f, const py::object& t) { return f.at(t, 0); },
          py::arg("t"), "Position (m) at time t (s): shape (3,) or (N, 3) for N times.")
      .def(
          "velocity", [](const PyTimeFunction& f, const py::object& t) { return f.at(t, 1); },
          py::arg("t"))
      .def(
          "acceleration", [](const PyTimeFunction& f, const py::object& t) { return f.at(t, 2); },
          py::arg("t"))
      .def("evaluate", &PyTimeFunction::evaluate, py::arg("t"),
           "(position, velocity, acceleration) at t.");
}
