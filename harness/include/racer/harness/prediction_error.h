#pragma once
// Scoring of the flight software's motion predictions against what then happens: a prediction
// made at t is compared, h seconds later, with where the object really was at t + h. The
// reference is the truth seen from the odometry frame (where the tracks live), so the score
// measures prediction, not the odometry's drift.

#include <Eigen/Core>
#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "racer/core/status.h"
#include "racer/core/time_function.h"

namespace racer::harness {

/// Errors of one object's predictions at one horizon.
struct PredictionErrors {
  std::string id;              ///< gate or obstacle id
  double horizon = 0.0;        ///< s ahead
  std::vector<double> errors;  ///< m, one per scored prediction
};

class PredictionScorer {
 public:
  /// ids: the scored objects (index = object); horizons (s, > 0); at most one prediction per
  /// object every sample_period s is kept. Throws std::invalid_argument on bad arguments.
  PredictionScorer(std::vector<std::string> ids, std::vector<double> horizons,
                   double sample_period = 0.1);

  /// The prediction of `object` available at time t (kept when sample_period has passed since
  /// the object's last kept prediction).
  void record(double t, int object, core::TimeFunctionPtr prediction);
  /// Scores every kept prediction whose horizon has come by t: truth(object) is the object's
  /// true position at t in the prediction's frame. Call with non-decreasing t.
  void score(double t, const std::function<Eigen::Vector3d(int)>& truth);

  /// Per object and horizon, in that order (object-major).
  std::vector<PredictionErrors> results() const;

 private:
  struct Pending {
    double due = 0.0;
    int object = 0;
    core::TimeFunctionPtr prediction;
  };
  std::vector<std::string> ids_;
  std::vector<double> horizons_;
  double sample_period_;
  std::vector<double> last_kept_;
  std::vector<std::deque<Pending>> pending_;  // per horizon, in due order
  std::vector<std::vector<double>> errors_;   // [object * horizons + h]
};

}  // namespace racer::harness
