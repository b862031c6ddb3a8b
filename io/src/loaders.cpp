#include "racer/io/loaders.h"

#include <fcntl.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/core/utils/logger.hpp>

#include "racer/datasets/tum.h"

namespace racer::io {
namespace {
// Bounds of track fields (bounded work, finite arithmetic downstream): far beyond any racing
// track, small enough that squares and sums of them stay finite.
constexpr double kMaxCoordinate = 1e5;   // m, positions and motion axes
constexpr double kMaxSpeed = 1e3;        // m/s, motion speeds and start velocity
constexpr double kMaxGateSize = 1e3;     // m, radius, sides, thickness, obstacle semi-axes
constexpr double kMaxAngleDeg = 3600.0;  // deg, yaw, roll/pitch/yaw
constexpr double kMinPeriod = 1e-3;      // s
constexpr double kMaxPeriod = 1e6;       // s, also |phase|
}  // namespace

// `motion_bound: {max_speed, max_excursion}`: what an organiser publishes about an object that
// moves with an unknown motion.
std::optional<core::MotionBound> parseMotionBound(const std::optional<YamlField>& field) {
  if (!field) return std::nullopt;
  core::MotionBound bound;
  bound.max_speed = (*field)["max_speed"].asDoubleIn(0.0, kMaxSpeed);
  bound.max_excursion = (*field)["max_excursion"].asDoubleIn(0.0, kMaxCoordinate);
  return bound;
}

core::TimeFunctionPtr parseMotion(const std::optional<YamlField>& motion,
                                  const Eigen::Vector3d& center) {
  if (!motion) return std::make_shared<core::StaticMotion>(center);
  const YamlField& m = *motion;
  // Either "motion: static" or "motion: {type: ..., ...}".
  const std::string type = m.node().IsScalar() ? m.asString() : m["type"].asString();
  if (type == "static") return std::make_shared<core::StaticMotion>(center);
  const double phase = m.has("phase") ? m["phase"].asDoubleIn(-kMaxPeriod, kMaxPeriod) : 0.0;
  auto axis = [&]() {
    // Bounded components: the norm of huge ones overflows and the direction is lost.
    const Eigen::Vector3d a = m["axis"].asVector3In(kMaxCoordinate);
    if (!(a.norm() > 1e-9)) m["axis"].fail("must be a non-zero vector");
    return a;
  };
  auto positive = [&](const char* key, double hi) {
    const double v = m[key].asDoubleIn(0.0, hi);
    if (!(v > 0.0)) m[key].fail("must be > 0");
    return v;
  };
  auto period = [&] { return m["period"].asDoubleIn(kMinPeriod, kMaxPeriod); };
  if (type == "linear") {
    return std::make_shared<core::LinearMotion>(center, m["velocity"].asVector3In(kMaxSpeed),
                                                phase);
  }
  if (type == "back_and_forth") {
    return std::make_shared<core::BackAndForthMotion>(
        center, axis(), positive("amplitude", kMaxCoordinate), positive("speed", kMaxSpeed), phase);
  }
  if (type == "sinusoid") {
    return std::make_shared<core::SinusoidMotion>(
        center, axis(), m["amplitude"].asDoubleIn(-kMaxCoordinate, kMaxCoordinate), period(),
        phase);
  }
  if (type == "circle") {
    return std::make_shared<core::CircleMotion>(
        center, axis(), positive("amplitude", kMaxCoordinate), period(), phase);
  }
  (m.node().IsScalar() ? m : m["type"])
      .fail("unknown motion type '" + type +
            "' (static, linear, back_and_forth, sinusoid, circle)");
}

core::Track parseTrack(const YamlField& root) {
  core::Track track;
  track.name = root.stringOr("name", "");
  const YamlField start = root["start"];
  track.start_position = start["position"].asVector3In(kMaxCoordinate);
  if (start.has("velocity")) track.start_velocity = start["velocity"].asVector3In(kMaxSpeed);
  if (auto finish = root.optional("finish"))
    track.finish_position = (*finish)["position"].asVector3In(kMaxCoordinate);

  std::map<std::string, int> index_of;
  for (const YamlField& g : root["gates"].asSequence()) {
    core::Gate gate;
    gate.id = g["id"].asString();
    if (gate.id.empty() || gate.id.size() > 256) g["id"].fail("must be 1..256 characters");
    if (index_of.count(gate.id)) g["id"].fail("duplicate gate id '" + gate.id + "'");
    const std::string shape = g["shape"].asString();
    if (shape == "ring") {
      gate.shape = core::GateShape::kRing;
      gate.radius = g["radius"].asPositive();
      if (gate.radius > kMaxGateSize) g["radius"].fail("must be <= " + formatNumber(kMaxGateSize));
      gate.thickness = g.has("thickness") ? g["thickness"].asPositive() : 0.05;
      if (gate.thickness >= 2.0 * gate.radius) g["thickness"].fail("must be < 2 * radius");
    } else if (shape == "rectangle") {
      gate.shape = core::GateShape::kRectangle;
      const Eigen::VectorXd size = g["size"].asVector(2);
      if (!(size.array() > 0.0).all() || !(size.array() <= kMaxGateSize).all())
        g["size"].fail("both sides must be in (0, " + formatNumber(kMaxGateSize) + "]");
      gate.size = size;
      gate.thickness = g.has("thickness") ? g["thickness"].asPositive() : 0.1;
      if (gate.thickness > kMaxGateSize)
        g["thickness"].fail("must be <= " + formatNumber(kMaxGateSize));
    } else {
      g["shape"].fail("unknown shape '" + shape + "' (ring, rectangle)");
    }
    gate.center = g["center"].asVector3In(kMaxCoordinate);
    gate.yaw_deg = g.has("yaw_deg") ? g["yaw_deg"].asDoubleIn(-kMaxAngleDeg, kMaxAngleDeg) : 0.0;
    gate.motion = parseMotion(g.optional("motion"), gate.center);
    gate.motion_bound = parseMotionBound(g.optional("motion_bound"));
    gate.prior_uncertainty =
        g.has("prior_uncertainty") ? g["prior_uncertainty"].asDoubleIn(0.0, kMaxGateSize) : 0.0;
    if (auto att = g.optional("attitude")) {
      core::GateAttitude a;
      const Eigen::Vector3d z = (*att)["z_des"].asVector3In(kMaxCoordinate);
      if (!(z.norm() > 1e-9)) (*att)["z_des"].fail("must be a non-zero vector");
      a.z_des = z.normalized();
      a.tolerance = (*att)["tolerance"].asDouble();
      if (!(a.tolerance > 0.0 && a.tolerance < 1.0)) (*att)["tolerance"].fail("must be in (0, 1)");
      gate.attitude = a;
    }
    index_of[gate.id] = static_cast<int>(track.gates.size());
    track.gates.push_back(std::move(gate));
  }
  if (track.gates.empty()) root["gates"].fail("at least one gate is needed");

  for (const YamlField& s : root["sequence"].asSequence()) {
    const std::string id = s.asString();
    auto it = index_of.find(id);
    if (it == index_of.end()) s.fail("unknown gate id '" + id + "'");
    track.sequence.push_back(it->second);
  }
  if (track.sequence.empty()) root["sequence"].fail("at least one gate is needed");

  if (auto obstacles = root.optional("obstacles")) {
    for (const YamlField& o : obstacles->asSequence()) {
      core::Obstacle obs;
      obs.id = o["id"].asString();
      if (obs.id.empty() || obs.id.size() > 256) o["id"].fail("must be 1..256 characters");
      const std::string shape = o.stringOr("shape", "ellipsoid");
      if (shape != "ellipsoid") o["shape"].fail("unknown shape '" + shape + "' (ellipsoid)");
      obs.center = o["center"].asVector3In(kMaxCoordinate);
      obs.semi_axes = o["semi_axes"].asVector3In(kMaxGateSize);
      if (!(obs.semi_axes.array() > 0.0).all()) o["semi_axes"].fail("all must be > 0");
      if (o.has("rpy_deg")) obs.rpy_deg = o["rpy_deg"].asVector3In(kMaxAngleDeg);
      obs.motion = parseMotion(o.optional("motion"), obs.center);
      obs.motion_bound = parseMotionBound(o.optional("motion_bound"));
      track.obstacles.push_back(std::move(obs));
    }
  }
  return track;
}

core::QuadrotorParams parseQuadrotor(const YamlField& root) {
  core::QuadrotorParams q;
  q.name = root.stringOr("name", "");
  q.mass = root["mass"].asPositive();
  q.gravity = root.doubleOr("gravity", core::kGravity);
  q.thrust_min = root["thrust_min"].asDouble();
  q.thrust_max = root["thrust_max"].asDouble();
  q.body_rate_max = root["body_rate_max"].asDouble();
  if (auto drag = root.optional("drag")) {
    q.drag.dh = drag->doubleOr("dh", 0.0);
    q.drag.dv = drag->doubleOr("dv", 0.0);
    q.drag.cp = drag->doubleOr("cp", 0.0);
  }
  if (root.has("inertia")) q.inertia = root["inertia"].asVector3();
  q.arm_length = root.doubleOr("arm_length", q.arm_length);
  q.motor_time_constant = root.doubleOr("motor_time_constant", q.motor_time_constant);
  std::string why;
  if (!q.isValid(&why)) {
    const std::string field = why.substr(0, why.find(':'));
    YamlField(root.node(), root.file(), field).fail(why.substr(why.find(':') + 2));
  }
  // Valid for the planners (which report it as infeasible), but as a file it is bad input.
  if (q.thrust_max <= q.mass * q.gravity)
    root["thrust_max"].fail("must exceed mass * gravity = " + formatNumber(q.mass * q.gravity) +
                            " N (the quadrotor cannot hover)");
  if (q.thrust_min >= q.mass * q.gravity)
    root["thrust_min"].fail("must be below mass * gravity = " + formatNumber(q.mass * q.gravity) +
                            " N (the quadrotor cannot hover)");
  return q;
}

core::PinholeCamera parseCamera(const YamlField& root) {
  core::PinholeCamera c;
  c.width = root["width"].asInt();
  c.height = root["height"].asInt();
  c.fx = root["fx"].asDouble();
  c.fy = root["fy"].asDouble();
  c.cx = root["cx"].asDouble();
  c.cy = root["cy"].asDouble();
  c.depth_scale = root.doubleOr("depth_scale", 1000.0);
  c.min_range = root.doubleOr("min_range", c.min_range);
  c.max_range = root.doubleOr("max_range", c.max_range);
  if (root.has("T_body_camera")) {
    const YamlField t = root["T_body_camera"];
    Eigen::Matrix4d m;
    // Accept 16 numbers row-major or 4 rows of 4.
    if (t.node().IsSequence() && t.node().size() == 4 && t.node()[0].IsSequence()) {
      m = t.asMatrix(4, 4);
    } else {
      const Eigen::VectorXd v = t.asVector(16);
      for (int r = 0; r < 4; ++r)
        for (int col = 0; col < 4; ++col) m(r, col) = v[4 * r + col];
    }
    if (!m.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1), 1e-9))
      t.fail("last row must be [0, 0, 0, 1]");
    c.body_T_camera.matrix() = m;
  }
  if (root.has("stereo")) {  // optional stereo depth model (off when absent)
    const YamlField st = root["stereo"];
    core::StereoDepthModel& s = c.stereo;
    s.baseline = st["baseline"].asDouble();
    s.subpixel = st.doubleOr("subpixel", s.subpixel);
    s.noise_k = st.doubleOr("noise_k", s.noise_k);
    s.correlation_px = st.doubleOr("correlation_px", s.correlation_px);
    s.correlated_share = st.doubleOr("correlated_share", s.correlated_share);
    s.disparity_step = st.doubleOr("disparity_step", s.disparity_step);
    s.hole_fraction = st.doubleOr("hole_fraction", s.hole_fraction);
    s.hole_size_px = st.doubleOr("hole_size_px", s.hole_size_px);
    s.flying_pixel_fraction = st.doubleOr("flying_pixel_fraction", s.flying_pixel_fraction);
    s.edge_jump = st.doubleOr("edge_jump", s.edge_jump);
  }
  std::string why;
  if (!c.isValid(&why)) {
    const std::string field = why.substr(0, why.find(':'));
    YamlField(root.node(), root.file(), field).fail(why.substr(why.find(':') + 2));
  }
  return c;
}

core::Track loadTrack(const std::string& file) { return parseTrack(YamlField::loadFile(file)); }
core::QuadrotorParams loadQuadrotor(const std::string& file) {
  return parseQuadrotor(YamlField::loadFile(file));
}
core::PinholeCamera loadCamera(const std::string& file) {
  return parseCamera(YamlField::loadFile(file));
}

std::vector<float> loadDepthImage(const std::string& file, const core::PinholeCamera& camera,
                                  const std::string& camera_file) {
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);  // one-line errors
  // Regular file, size limit, and the header's width x height checked against the camera
  // before the decoder allocates anything (datasets::readDepthImageFile).
  cv::Mat image;
  std::string detail;
  // libpng and OpenCV print decoder complaints straight to stderr; the contract is one error
  // line, so stderr is closed while decoding (this command is single-threaded).
  std::fflush(stderr);
  const int saved_stderr = ::dup(STDERR_FILENO);
  const int null_fd = ::open("/dev/null", O_WRONLY);
  if (saved_stderr >= 0 && null_fd >= 0) ::dup2(null_fd, STDERR_FILENO);
  const std::string reason =
      datasets::readDepthImageFile(file, camera.width, camera.height, &image, &detail);
  std::fflush(stderr);
  if (saved_stderr >= 0 && null_fd >= 0) ::dup2(saved_stderr, STDERR_FILENO);
  if (null_fd >= 0) ::close(null_fd);
  if (saved_stderr >= 0) ::close(saved_stderr);
  if (reason == datasets::skip::kWrongSize)
    throw InputError(file + ": image is " + detail + " (" + camera_file + ")");
  if (reason == datasets::skip::kMissingFile)
    throw InputError(file + ": cannot read depth image (" + detail + ")");
  if (!reason.empty())
    throw InputError(file + ": cannot read depth image: " + reason + " (" + detail + ")");
  if (image.channels() != 1)
    throw InputError(file + ": expected a single-channel depth image, got " +
                     std::to_string(image.channels()) + " channels");
  std::vector<float> metres(static_cast<std::size_t>(image.cols) * image.rows);
  if (image.depth() == CV_16U) {
    cv::Mat f(image.rows, image.cols, CV_32F, metres.data());
    image.convertTo(f, CV_32F, 1.0 / camera.depth_scale);
  } else if (image.depth() == CV_32F) {
    cv::Mat f(image.rows, image.cols, CV_32F, metres.data());
    image.copyTo(f);
  } else {
    throw InputError(file +
                     ": expected 16-bit unsigned (PNG) or 32-bit float (TIFF/EXR) depth, "
                     "got OpenCV depth code " +
                     std::to_string(image.depth()));
  }
  return metres;
}

}  // namespace racer::io
