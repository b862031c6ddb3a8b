// `racer traj INPUT.yaml`: minimum-jerk MINCO through waypoints (docs/ARCHITECTURE.md, Interfaces).
#include <cmath>

#include "racer/apps/command.h"
#include "racer/apps/json_commands.h"
#include "racer/io/yaml_field.h"
#include "racer/planning/minco.h"

namespace racer::apps {
namespace {

nlohmann::json coeffsJson(const planning::CoefficientMatrix& C, int num_pieces) {
  nlohmann::json pieces = nlohmann::json::array();
  for (int i = 0; i < num_pieces; ++i) {
    nlohmann::json axes = nlohmann::json::array();
    for (int axis = 0; axis < 3; ++axis) {
      std::vector<double> c(6);
      for (int k = 0; k < 6; ++k) c[k] = C(6 * i + k, axis);
      axes.push_back(c);
    }
    pieces.push_back(axes);
  }
  return pieces;
}

nlohmann::json matrixRowsJson(const Eigen::Matrix3Xd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int c = 0; c < m.cols(); ++c) rows.push_back({m(0, c), m(1, c), m(2, c)});
  return rows;
}

// Input bounds: beyond them the minimum-jerk energy (~ x^2 / T^5) overflows double.
constexpr double kMaxAbsValue = 1e6;   // m, m/s, m/s^2 of head, tail and waypoints
constexpr double kMinDuration = 1e-3;  // s per piece
constexpr double kMaxDuration = 1e6;   // s per piece or in total
constexpr int kMaxPieces = 100000;

Eigen::MatrixXd boundedMatrix(const YamlField& f, int rows, int cols) {
  const Eigen::MatrixXd m = f.asMatrix(rows, cols);
  if (m.size() > 0 && !(m.cwiseAbs().maxCoeff() <= kMaxAbsValue))
    f.fail("values must be within +-" + formatNumber(kMaxAbsValue));
  return m;
}

// The result must be finite; otherwise the input is at fault (extreme but in-range values).
void requireFinite(const YamlField& root, const nlohmann::json& out) {
  nlohmann::json copy = out;
  if (!replaceNonFinite(&copy).empty())
    root.fail(
        "the trajectory is not finite for these values (energy overflow: waypoints too far "
        "apart for the durations)");
}

}  // namespace

nlohmann::json trajJson(const YamlField& root) {
  const planning::BoundaryState head = boundedMatrix(root["head"], 3, 3).transpose();
  const planning::BoundaryState tail = boundedMatrix(root["tail"], 3, 3).transpose();
  if (root["waypoints"].node().IsSequence() && root["waypoints"].node().size() > kMaxPieces)
    root["waypoints"].fail("at most " + std::to_string(kMaxPieces - 1) + " waypoints");
  const Eigen::MatrixXd waypoint_rows = boundedMatrix(root["waypoints"], -1, 3);
  const Eigen::Matrix3Xd waypoints = waypoint_rows.transpose();
  const bool uniform = root.has("total_time") || root.has("pieces");
  if (uniform && root.has("durations"))
    root["durations"].fail("give either durations or total_time with pieces, not both");

  nlohmann::json out;
  if (uniform) {
    const int pieces = root["pieces"].asInt();
    if (pieces < 1 || pieces > kMaxPieces) root["pieces"].fail("must be in 1..100000");
    const double total_time = root["total_time"].asDoubleIn(kMinDuration * pieces, kMaxDuration);
    if (waypoints.cols() != pieces - 1)
      root["waypoints"].fail("expected " + std::to_string(pieces - 1) + " rows (pieces - 1), got " +
                             std::to_string(waypoints.cols()));
    planning::UniformMinco minco;
    minco.reset(pieces);
    if (!minco.setParameters(head, tail, waypoints, total_time))
      root.fail("the trajectory could not be computed (non-finite result)");
    planning::CoefficientMatrix gc = planning::CoefficientMatrix::Zero(6 * pieces, 3);
    double gt = 0.0;
    minco.addEnergyPartials(&gc, &gt);
    planning::MincoGradient grad;
    minco.propagateGradient(gc, gt, &grad);
    out["coeffs"] = coeffsJson(minco.coefficients(), pieces);
    out["durations"] = std::vector<double>(pieces, minco.pieceDuration());
    out["energy"] = minco.energy();
    out["grad_waypoints"] = matrixRowsJson(grad.waypoints);
    // Per-piece gradients dE/dT_i at the equal durations (general MINCO, same trajectory);
    // grad_total_time = sum_i dE/dT_i / M from the time-uniform propagation.
    planning::Minco general;
    general.reset(pieces);
    const Eigen::VectorXd equal = Eigen::VectorXd::Constant(pieces, minco.pieceDuration());
    general.setParameters(head, tail, waypoints, equal);
    planning::CoefficientMatrix gc_general = planning::CoefficientMatrix::Zero(6 * pieces, 3);
    Eigen::VectorXd gt_general = Eigen::VectorXd::Zero(pieces);
    general.addEnergyPartials(&gc_general, &gt_general);
    planning::MincoGradient grad_general;
    general.propagateGradient(gc_general, gt_general, &grad_general);
    out["grad_durations"] =
        std::vector<double>(grad_general.durations.data(), grad_general.durations.data() + pieces);
    out["grad_total_time"] = grad.durations[0];
  } else {
    if (root["durations"].node().IsSequence() && root["durations"].node().size() > kMaxPieces)
      root["durations"].fail("at most " + std::to_string(kMaxPieces) + " durations");
    const Eigen::VectorXd durations = root["durations"].asVector();
    const int pieces = static_cast<int>(durations.size());
    if (pieces < 1) root["durations"].fail("at least one duration is needed");
    for (int i = 0; i < pieces; ++i)
      if (!(durations[i] >= kMinDuration && durations[i] <= kMaxDuration))
        YamlField(root.node(), root.file(), "durations[" + std::to_string(i) + "]")
            .fail("must be in [" + formatNumber(kMinDuration) + ", " + formatNumber(kMaxDuration) +
                  "] s");
    if (waypoints.cols() != pieces - 1)
      root["waypoints"].fail("expected " + std::to_string(pieces - 1) +
                             " rows (durations - 1), got " + std::to_string(waypoints.cols()));
    planning::Minco minco;
    minco.reset(pieces);
    if (!minco.setParameters(head, tail, waypoints, durations))
      root.fail("the trajectory could not be computed (non-finite result)");
    planning::CoefficientMatrix gc = planning::CoefficientMatrix::Zero(6 * pieces, 3);
    Eigen::VectorXd gt = Eigen::VectorXd::Zero(pieces);
    minco.addEnergyPartials(&gc, &gt);
    planning::MincoGradient grad;
    minco.propagateGradient(gc, gt, &grad);
    out["coeffs"] = coeffsJson(minco.coefficients(), pieces);
    out["durations"] = std::vector<double>(durations.data(), durations.data() + pieces);
    out["energy"] = minco.energy();
    out["grad_waypoints"] = matrixRowsJson(grad.waypoints);
    out["grad_durations"] =
        std::vector<double>(grad.durations.data(), grad.durations.data() + pieces);
  }
  requireFinite(root, out);
  return out;
}

void registerTrajCommand(CLI::App& app) {
  auto* sub = app.add_subcommand("traj", "minimum-jerk MINCO trajectory through waypoints");
  auto file = std::make_shared<std::string>();
  sub->add_option("INPUT", *file,
                  "YAML with head, tail, waypoints and durations or "
                  "total_time + pieces")
      ->required();
  sub->callback(
      [file] { runJsonCommand([file] { return trajJson(YamlField::loadFile(*file)); }); });
}

}  // namespace racer::apps
