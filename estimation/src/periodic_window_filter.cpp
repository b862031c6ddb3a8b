#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>
#include <vector>

#include "motion_models_internal.h"
#include "racer/estimation/motion_models.h"

namespace racer::estimation {
using namespace internal;  // NOLINT: the shared constants of the motion models

// ---------------------------------------------------------------------------------------------
// PeriodicWindowFilter.

PeriodicWindowFilter::PeriodicWindowFilter(PeriodicShape shape, double t0,
                                           const Eigen::Vector3d& prior_center_world,
                                           double prior_std, const MotionTrackerOptions& options)
    : options_(options), prior_center_(prior_center_world), prior_std_(prior_std) {
  std::string why;
  if (!options.isValid(&why)) throw std::invalid_argument("MotionTrackerOptions." + why);
  if (!(prior_std > 0.0)) throw std::invalid_argument("PeriodicWindowFilter: prior_std <= 0");
  t_ = t0;
  omega_min_ = kTwoPi / options.max_period;
  omega_max_ = kTwoPi / options.min_period;
  parameters_.shape = shape;
  parameters_.t_ref = t0;
  parameters_.theta.head<3>() = prior_center_world;
  parameters_.theta(shape == PeriodicShape::kCircle ? 4 : 6) = std::sqrt(omega_min_ * omega_max_);
}

MotionModel PeriodicWindowFilter::model() const {
  switch (parameters_.shape) {
    case PeriodicShape::kBackAndForth:
      return MotionModel::kBackAndForth;
    case PeriodicShape::kSinusoid:
      return MotionModel::kSinusoid;
    case PeriodicShape::kCircle:
      return MotionModel::kCircle;
  }
  return MotionModel::kSinusoid;
}

std::unique_ptr<MotionFilter> PeriodicWindowFilter::clone() const {
  return std::make_unique<PeriodicWindowFilter>(*this);
}

UncertainPredictionPtr PeriodicWindowFilter::uncertainPrediction() const {
  if (fitted_)
    return std::make_shared<PeriodicPrediction>(parameters_, covariance_, t_,
                                                options_.model_drift_speed);
  // Before a fit: the map's centre with the prior and the motion's range as its uncertainty.
  const double amplitude_std = options_.bounds.max_excursion > 0.0 ? options_.bounds.max_excursion
                                                                   : options_.initial_motion_std;
  const double s2 = prior_std_ * prior_std_ + amplitude_std * amplitude_std;
  return std::make_shared<StaticPrediction>(t_, prior_center_, Eigen::Matrix3d::Identity() * s2,
                                            0.0);
}

bool PeriodicWindowFilter::selectable() const {
  if (!fitted_ || window_.empty()) return false;
  const double omega = parameters_.theta(parameters_.shape == PeriodicShape::kCircle ? 4 : 6);
  const double span = window_.back().t - window_.front().t;
  return span * omega >= kTwoPi * options_.min_selectable_cycles;
}

bool PeriodicWindowFilter::turningPointObserved() const {
  if (!fitted_ || window_.size() < 2) return false;
  // s, of the detections before and after the turning point: the fit's turning point is seen
  // in the data.
  constexpr double kTurningMargin = 0.1;
  const PeriodicVector& th = parameters_.theta;
  if (parameters_.shape == PeriodicShape::kCircle)
    return th(4) * (window_.back().t - window_.front().t) >= 0.5 * M_PI;
  auto turn = [&](double t) {
    return std::floor((th(6) * (t - parameters_.t_ref) + th(7) - 0.5 * M_PI) / M_PI);
  };
  // Detections on both sides: a fit at the published bounds can put its kink at the window's
  // first detection and explain a straight look (0.7 s and longer at 2 m/s) without one. And
  // close on both sides: a turning point that fell in a gap of the detections (the object out
  // of view) is placed by the fit anywhere in the gap; at 2 m/s each 0.1 s of that puts the
  // prediction 0.4 m off after the turn.
  constexpr double kMaxTurningGap = 0.5;  // s between the detections around the turning point
  const double first = turn(window_.front().t + kTurningMargin);
  const double last = turn(window_.back().t - kTurningMargin);
  for (double m = first + 1.0; m <= last; m += 1.0) {
    // turn() steps to m at the turning point tau: th(6) (t - t_ref) + th(7) - pi / 2 = m pi.
    const double tau = parameters_.t_ref + (m * M_PI + 0.5 * M_PI - th(7)) / th(6);
    const auto after =
        std::lower_bound(window_.begin(), window_.end(), tau + kTurningMargin,
                         [](const Sample& sample, double t) { return sample.t < t; });
    auto before = std::upper_bound(window_.begin(), window_.end(), tau - kTurningMargin,
                                   [](double t, const Sample& sample) { return t < sample.t; });
    if (after == window_.end() || before == window_.begin()) continue;
    --before;  // the last detection at or before tau - kTurningMargin
    if (after->t - before->t <= kMaxTurningGap) return true;
  }
  return false;
}

void PeriodicWindowFilter::predictTo(double t) { t_ = std::max(t_, t); }

void PeriodicWindowFilter::predictPosition(double t, Eigen::Vector3d* mean,
                                           Eigen::Matrix3d* covariance) const {
  const UncertainPredictionPtr p = uncertainPrediction();
  if (mean) *mean = p->position(t);
  if (covariance) *covariance = p->positionCovariance(t);
}

PeriodicEstimate PeriodicWindowFilter::estimate() const {
  PeriodicEstimate e;
  const PeriodicVector& th = parameters_.theta;
  e.center = th.head<3>();
  double omega, phi;
  if (parameters_.shape == PeriodicShape::kCircle) {
    omega = th(4);
    const Eigen::Matrix3d R = parameters_.frame * expSo3(Eigen::Vector3d(th(6), th(7), 0.0));
    e.axis = R.col(2);
    e.amplitude = th(3);
    // CircleMotion's in-plane axes u = normalise(n x e_z) (e_x when n is parallel to e_z),
    // w = n x u; R's first column is at angle alpha from u, so th = s + alpha.
    const Eigen::Vector3d cross = e.axis.cross(Eigen::Vector3d::UnitZ());
    const Eigen::Vector3d u =
        cross.norm() > 1e-9 ? Eigen::Vector3d(cross.normalized()) : Eigen::Vector3d::UnitX();
    const Eigen::Vector3d w = e.axis.cross(u);
    phi = th(5) + std::atan2(R.col(0).dot(w), R.col(0).dot(u));
  } else {
    omega = th(6);
    e.amplitude = th.segment<3>(3).norm();
    e.axis = e.amplitude > 0.0 ? Eigen::Vector3d(th.segment<3>(3) / e.amplitude)
                               : Eigen::Vector3d::UnitX();
    phi = th(7);
  }
  e.period = kTwoPi / omega;
  // s = omega (t - t_ref) + phi = omega (t + phase)  ->  phase = phi / omega - t_ref.
  e.phase = std::fmod(phi / omega - parameters_.t_ref, e.period);
  if (e.phase < 0.0) e.phase += e.period;
  return e;
}

double PeriodicWindowFilter::cost(const PeriodicParameters& p, PeriodicMatrix* normal,
                                  PeriodicVector* gradient, double* data_cost) const {
  const double k = options_.robust_threshold;
  double total = 0.0;
  if (normal) normal->setZero();
  if (gradient) gradient->setZero();
  PeriodicJacobian J;
  for (const Sample& s : window_) {
    const Eigen::Vector3d e = s.z - periodicPosition(p, s.t, normal ? &J : nullptr);
    const Eigen::Vector3d We = s.information * e;
    const double m2 = e.dot(We), m = std::sqrt(m2);
    // Huber: quadratic within k sigma, linear beyond (IRLS weight k / m).
    const double weight = m <= k ? 1.0 : k / m;
    total += m <= k ? m2 : 2.0 * k * m - k * k;
    if (normal) {
      const Eigen::Matrix<double, kPeriodicParameters, 3> JtW = J.transpose() * s.information;
      normal->noalias() += weight * JtW * J;
      gradient->noalias() += weight * J.transpose() * We;
    }
  }
  if (data_cost) *data_cost = total;
  // Priors: centre ~ N(map centre, prior_std^2), amplitude ~ N(0, motion std^2), omega ~
  // N(bank centre, half the bank range^2); phase and orientation unconstrained.
  const double amplitude_std = options_.bounds.max_excursion > 0.0 ? options_.bounds.max_excursion
                                                                   : options_.initial_motion_std;
  const double omega0 = std::sqrt(omega_min_ * omega_max_);
  const double omega_std = 0.5 * (omega_max_ - omega_min_);
  PeriodicVector mean = PeriodicVector::Zero(), information;
  information.setConstant(kWeakInformation);
  mean.head<3>() = prior_center_;
  information.head<3>().setConstant(1.0 / (prior_std_ * prior_std_));
  // With the bound-saturation prior (below) the amplitude has no prior towards 0.
  const bool saturate = options_.bound_saturation_std > 0.0 &&
                        (options_.bounds.max_excursion > 0.0 || options_.bounds.max_speed > 0.0);
  const double amplitude_information = saturate && options_.bounds.max_excursion > 0.0
                                           ? kWeakInformation
                                           : 1.0 / std::max(amplitude_std * amplitude_std, 1e-6);
  if (p.shape == PeriodicShape::kCircle) {
    information(3) = amplitude_information;
    mean(4) = omega0;
    information(4) = 1.0 / (omega_std * omega_std);
    mean(6) = p.theta(6);  // the orientation's prior is about the current frame: damping
    mean(7) = p.theta(7);
  } else {
    information.segment<3>(3).setConstant(amplitude_information);
    mean(6) = omega0;
    information(6) = 1.0 / (omega_std * omega_std);
    mean(7) = p.theta(7);
  }
  const PeriodicVector r = p.theta - mean;
  total += r.dot(information.cwiseProduct(r));
  if (normal) {
    normal->diagonal() += information;
    *gradient -= information.cwiseProduct(r);
  }
  if (saturate) {  // Gauss-Newton terms of the bound-saturation residuals
    Eigen::Matrix<double, 2, kPeriodicParameters> G;
    const Eigen::Vector2d rb =
        boundSaturationResiduals(p, options_.bounds, options_.bound_saturation_std, &G);
    total += rb.squaredNorm();
    if (normal) {
      normal->noalias() += G.transpose() * G;
      gradient->noalias() -= G.transpose() * rb;
    }
  }
  return total;
}

void PeriodicWindowFilter::applyBounds(PeriodicParameters* p) const {
  PeriodicVector& th = p->theta;
  const bool circle = p->shape == PeriodicShape::kCircle;
  const int io = circle ? 4 : 6, iphi = circle ? 5 : 7;
  if (circle) {
    // Orientation increment into the frame; r < 0 is r > 0 half a turn later; omega < 0 is the
    // same circle with the normal flipped.
    p->frame = p->frame * expSo3(Eigen::Vector3d(th(6), th(7), 0.0));
    th(6) = th(7) = 0.0;
    if (th(3) < 0.0) {
      th(3) = -th(3);
      th(5) += M_PI;
    }
    if (th(4) < 0.0) {
      p->frame.col(1) = -p->frame.col(1);
      p->frame.col(2) = -p->frame.col(2);
      th(4) = -th(4);
      th(5) = -th(5);
    }
    // Re-orthonormalise against round-off.
    const Eigen::Quaterniond q(p->frame);
    p->frame = q.normalized().toRotationMatrix();
  } else if (th(6) < 0.0) {  // both waves are odd: w(-s) = -w(s)
    th.segment<3>(3) = -th.segment<3>(3);
    th(6) = -th(6);
    th(7) = -th(7);
  }
  const double max_excursion = options_.bounds.max_excursion;
  double amplitude = circle ? th(3) : th.segment<3>(3).norm();
  if (max_excursion > 0.0 && amplitude > max_excursion) {
    if (circle)
      th(3) = max_excursion;
    else
      th.segment<3>(3) *= max_excursion / amplitude;
    amplitude = max_excursion;
  }
  const double speed_factor = p->shape == PeriodicShape::kBackAndForth ? kTriangleSpeedFactor : 1.0;
  const double max_speed = options_.bounds.max_speed;
  if (max_speed > 0.0 && amplitude > 0.0)
    th(io) = std::min(th(io), max_speed / (speed_factor * amplitude));
  // Outside the period range the model is unidentifiable (omega -> 0: a drifting centre).
  th(io) = std::clamp(th(io), 0.5 * omega_min_, 2.0 * omega_max_);
  th(iphi) = wrapAngle(th(iphi));
}

double PeriodicWindowFilter::refine(PeriodicParameters* p, int max_iterations) const {
  PeriodicMatrix normal;
  PeriodicVector gradient;
  double current = cost(*p, &normal, &gradient, nullptr);
  double damping = kInitialDamping;
  for (int it = 0; it < max_iterations; ++it) {
    PeriodicMatrix A = normal;
    A.diagonal() += damping * normal.diagonal();
    const Eigen::LDLT<PeriodicMatrix> ldlt(A);
    if (ldlt.info() != Eigen::Success) break;
    PeriodicParameters trial = *p;
    trial.theta += ldlt.solve(gradient);
    applyBounds(&trial);
    PeriodicMatrix trial_normal;
    PeriodicVector trial_gradient;
    const double c = cost(trial, &trial_normal, &trial_gradient, nullptr);
    if (c < current) {
      const bool converged = current - c < 1e-9 * current;
      *p = trial;
      current = c;
      normal = trial_normal;
      gradient = trial_gradient;
      damping = std::max(damping / 3.0, 1e-9);
      if (converged) break;
    } else {
      damping *= 4.0;
      if (damping > 1e6) break;
    }
  }
  return current;
}

void PeriodicWindowFilter::initialiseFromHarmonic(double omega, const Eigen::Vector3d& c,
                                                  const Eigen::Vector3d& a,
                                                  const Eigen::Vector3d& b,
                                                  PeriodicParameters* p) const {
  // p = c + a cos(omega tau) + b sin(omega tau).
  PeriodicVector& th = p->theta;
  th.setZero();
  th.head<3>() = c;
  if (p->shape == PeriodicShape::kCircle) {
    // a = r (e1 cos phi + e2 sin phi), b = r (-e1 sin phi + e2 cos phi); take phi = 0.
    Eigen::Vector3d e1 =
        a.norm() > 1e-9 ? Eigen::Vector3d(a.normalized()) : Eigen::Vector3d::UnitX();
    Eigen::Vector3d n = a.cross(b);
    if (n.norm() < 1e-9) n = e1.unitOrthogonal();
    n.normalize();
    p->frame.col(0) = e1;
    p->frame.col(1) = n.cross(e1);
    p->frame.col(2) = n;
    th(3) = 0.5 * (a.norm() + b.norm());
    th(4) = omega;
  } else {
    // d sin(omega tau + phi) = d sin(phi) cos(omega tau) + d cos(phi) sin(omega tau): the best
    // rank-one approximation of [a b] = d [sin phi, cos phi].
    Eigen::Matrix<double, 3, 2> M;
    M << a, b;
    const Eigen::JacobiSVD<Eigen::Matrix<double, 3, 2>> svd(
        M, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const double scale =
        p->shape == PeriodicShape::kBackAndForth ? 1.0 / kTriangleFundamental : 1.0;
    th.segment<3>(3) = scale * svd.singularValues()(0) * svd.matrixU().col(0);
    th(6) = omega;
    th(7) = std::atan2(svd.matrixV()(0, 0), svd.matrixV()(1, 0));
  }
  applyBounds(p);
}

bool PeriodicWindowFilter::search(PeriodicParameters* best) const {
  // Separable least squares over the period grid (scalar weights: the mean information of
  // each detection): for a fixed omega, z = c + a cos + b sin is linear.
  const int n = options_.num_period_grid;
  const double ratio = std::pow(omega_max_ / omega_min_, 1.0 / (n - 1));
  std::vector<double> residual(n, std::numeric_limits<double>::infinity());
  std::vector<Eigen::Matrix3d> coefficients(n);  // columns c, a, b
  // First harmonic at omega by linear least squares; false when singular.
  auto harmonic = [&](double omega, double* res, Eigen::Matrix3d* coefficient) {
    Eigen::Matrix3d N = Eigen::Matrix3d::Zero(), B = Eigen::Matrix3d::Zero();
    double zz = 0.0;
    for (const Sample& s : window_) {
      const double w = s.information.trace() / 3.0;
      const double angle = omega * (s.t - best->t_ref);
      const Eigen::Vector3d f(1.0, std::cos(angle), std::sin(angle));
      N.noalias() += w * f * f.transpose();
      B.noalias() += w * f * s.z.transpose();
      zz += w * s.z.squaredNorm();
    }
    N.diagonal().array() += 1e-9 * N.trace();
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(N);
    if (ldlt.info() != Eigen::Success) return false;
    const Eigen::Matrix3d X = ldlt.solve(B);  // rows: c^T, a^T, b^T
    *res = zz - (B.transpose() * X).trace();
    *coefficient = X.transpose();
    return true;
  };
  double omega = omega_min_;
  for (int i = 0; i < n; ++i, omega *= ratio) harmonic(omega, &residual[i], &coefficients[i]);
  // The best local minima of the residual over the grid.
  std::vector<std::pair<double, int>> minima;
  for (int i = 0; i < n; ++i) {
    const bool left = i == 0 || residual[i] <= residual[i - 1];
    const bool right = i == n - 1 || residual[i] <= residual[i + 1];
    if (left && right && std::isfinite(residual[i])) minima.emplace_back(residual[i], i);
  }
  std::sort(minima.begin(), minima.end());
  if (minima.empty()) return false;
  double best_cost = std::numeric_limits<double>::infinity();
  PeriodicParameters candidate = *best;
  for (int m = 0; m < std::min<int>(kSearchCandidates, minima.size()); ++m) {
    const int i = minima[m].second;
    candidate.t_ref = best->t_ref;
    initialiseFromHarmonic(omega_min_ * std::pow(ratio, i), coefficients[i].col(0),
                           coefficients[i].col(1), coefficients[i].col(2), &candidate);
    const double c = refine(&candidate, kSearchIterations);
    if (c < best_cost) {
      best_cost = c;
      *best = candidate;
    }
  }
  // The period the published bounds imply (bound_saturation_std): seeded as well, since a
  // look shorter than the period leaves the grid's residual nearly flat in omega.
  const MotionBounds& bounds = options_.bounds;
  if (options_.bound_saturation_std > 0.0 && bounds.max_excursion > 0.0 && bounds.max_speed > 0.0) {
    const double k = best->shape == PeriodicShape::kBackAndForth ? kTriangleSpeedFactor : 1.0;
    const double omega_bound = bounds.max_speed / (k * bounds.max_excursion);
    double res;
    Eigen::Matrix3d coefficient;
    if (harmonic(omega_bound, &res, &coefficient)) {
      candidate.t_ref = best->t_ref;
      candidate.frame = best->frame;
      initialiseFromHarmonic(omega_bound, coefficient.col(0), coefficient.col(1),
                             coefficient.col(2), &candidate);
      const double c = refine(&candidate, kSearchIterations);
      if (c < best_cost) {
        best_cost = c;
        *best = candidate;
      }
    }
    // The triangle's fundamental places its turning points poorly when the look holds one:
    // for a fixed omega and phase p = c + d tri(s) is linear in (c, d), so the phase is
    // searched on a grid (scalar weights as above) and the best phases refined.
    if (best->shape == PeriodicShape::kBackAndForth) {
      std::vector<std::pair<double, int>> phases;
      std::vector<Eigen::Matrix<double, 3, 2>> solutions(kPhaseGrid);
      for (int k = 0; k < kPhaseGrid; ++k) {
        const double phi = kTwoPi * k / kPhaseGrid;
        Eigen::Matrix2d N = Eigen::Matrix2d::Zero();
        Eigen::Matrix<double, 2, 3> B = Eigen::Matrix<double, 2, 3>::Zero();
        double zz = 0.0;
        for (const Sample& s : window_) {
          const double w = s.information.trace() / 3.0;
          const Eigen::Vector2d f(1.0, triangleWave(omega_bound * (s.t - best->t_ref) + phi));
          N.noalias() += w * f * f.transpose();
          B.noalias() += w * f * s.z.transpose();
          zz += w * s.z.squaredNorm();
        }
        N.diagonal().array() += 1e-9 * N.trace();
        const Eigen::LDLT<Eigen::Matrix2d> ldlt(N);
        if (ldlt.info() != Eigen::Success) continue;
        const Eigen::Matrix<double, 2, 3> X = ldlt.solve(B);  // rows: c^T, d^T
        solutions[k] = X.transpose();
        phases.emplace_back(zz - (B.transpose() * X).trace(), k);
      }
      std::sort(phases.begin(), phases.end());
      for (int m = 0; m < std::min<int>(kSearchCandidates, phases.size()); ++m) {
        const int k = phases[m].second;
        candidate.t_ref = best->t_ref;
        candidate.theta.setZero();
        candidate.theta.head<3>() = solutions[k].col(0);
        candidate.theta.segment<3>(3) = solutions[k].col(1);
        candidate.theta(6) = omega_bound;
        candidate.theta(7) = kTwoPi * k / kPhaseGrid;
        applyBounds(&candidate);
        const double c = refine(&candidate, kSearchIterations);
        if (c < best_cost) {
          best_cost = c;
          *best = candidate;
        }
      }
    }
  }
  return std::isfinite(best_cost);
}

void PeriodicWindowFilter::updateCovariance() {
  PeriodicMatrix normal;
  PeriodicVector gradient;
  double data_cost = 0.0;
  cost(parameters_, &normal, &gradient, &data_cost);
  // A model that does not fit leaves residuals above the detection noise: inflate its
  // covariance by the residual chi-square per degree of freedom (>= 1).
  const double dof = 3.0 * window_.size() - kPeriodicParameters;
  data_scale_ = dof > 0.0 ? std::max(1.0, data_cost / dof) : 1.0;
  chi_square_per_dof_ = dof > 0.0 ? data_cost / dof : std::numeric_limits<double>::infinity();
  const Eigen::LDLT<PeriodicMatrix> ldlt(normal);
  covariance_ = data_scale_ * ldlt.solve(PeriodicMatrix::Identity());
  covariance_ = 0.5 * (covariance_ + covariance_.transpose());
}

bool PeriodicWindowFilter::reversalDetected() {
  if (parameters_.shape != PeriodicShape::kBackAndForth || !fitted_) return false;
  const Eigen::Vector3d d = parameters_.theta.segment<3>(3);
  if (d.norm() < 1e-6) return false;
  const Eigen::Vector3d axis = d.normalized();
  // Least-squares slope of the detections' coordinate along the axis over the newest span.
  const double t_end = window_.back().t;
  double sw = 0, st = 0, sx = 0, stt = 0, stx = 0, noise = 0;
  int count = 0;
  for (auto it = window_.rbegin(); it != window_.rend() && t_end - it->t <= kReversalSpan; ++it) {
    const double w = 1.0, t = it->t - t_end, x = axis.dot(it->z);
    sw += w;
    st += w * t;
    sx += w * x;
    stt += w * t * t;
    stx += w * t * x;
    noise += 1.0 / axis.dot(it->information * axis);
    ++count;
  }
  if (count < kReversalMinSamples) return false;
  const double var_t = stt - st * st / sw;
  if (!(var_t > 0.0)) return false;
  const double slope = (stx - st * sx / sw) / var_t;
  const double slope_std = std::sqrt(noise / count / var_t);
  const double speed = kTriangleSpeedFactor * d.norm() * parameters_.theta(6);
  if (std::abs(slope) < std::max(kReversalSigmas * slope_std, 0.5 * speed)) return false;
  const int sign = slope > 0.0 ? 1 : -1;
  const bool reversed = last_velocity_sign_ != 0 && sign != last_velocity_sign_;
  last_velocity_sign_ = sign;
  if (reversed) {
    last_reversal_ = t_end;
    ++num_reversals_;
  }
  return reversed;
}

void PeriodicWindowFilter::reanchor(double t) {
  // Keep the phase referred to the newest detection: phi(t_ref') = phi + omega (t_ref' - t_ref),
  // which keeps phase and frequency nearly uncorrelated for the prediction ahead.
  const int io = parameters_.shape == PeriodicShape::kCircle ? 4 : 6;
  const int iphi = io + 1;
  const double shift = parameters_.theta(io) * (t - parameters_.t_ref);
  parameters_.theta(iphi) = wrapAngle(parameters_.theta(iphi) + shift);
  // The covariance moves with it: phi' = phi + (t - t_ref) omega.
  PeriodicMatrix A = PeriodicMatrix::Identity();
  A(iphi, io) = t - parameters_.t_ref;
  covariance_ = A * covariance_ * A.transpose();
  parameters_.t_ref = t;
}

double PeriodicWindowFilter::update(const Eigen::Vector3d& z_world,
                                    const Eigen::Matrix3d& R_world) {
  Eigen::Vector3d mean;
  Eigen::Matrix3d cov;
  predictPosition(t_, &mean, &cov);
  const double log_likelihood = logNormal3(z_world - mean, cov + R_world);
  const Eigen::LLT<Eigen::Matrix3d> llt(R_world);
  if (llt.info() != Eigen::Success) return log_likelihood;
  if (!window_.empty() && t_ - window_.back().t < kMinSampleSpacing) return log_likelihood;
  window_.push_back(Sample{t_, z_world, llt.solve(Eigen::Matrix3d::Identity())});
  while (!window_.empty() && window_.front().t < t_ - options_.window_duration) window_.pop_front();
  reanchor(t_);
  if (window_.back().t - window_.front().t < options_.min_fit_span) return log_likelihood;

  const bool reversal = reversalDetected();
  // A detection far from the fit (its turning point is not where the fit has it, or the
  // motion changed): search at once instead of waiting for the slope test or the interval.
  bool surprised = false;
  if (fitted_) {
    const Eigen::Vector3d e = z_world - periodicPosition(parameters_, t_);
    surprised = e.dot(window_.back().information * e) > kSurpriseMahalanobis2;
  }
  if (!fitted_ || reversal || surprised || t_ - last_search_ >= options_.refit_interval) {
    PeriodicParameters candidate = parameters_;
    const bool found = search(&candidate);
    ++num_searches_;
    last_search_ = t_;
    if (fitted_) {
      const double warm = refine(&parameters_, kWarmIterations);
      if (found && cost(candidate, nullptr, nullptr, nullptr) < warm) parameters_ = candidate;
    } else if (found) {
      parameters_ = candidate;
      fitted_ = true;
    }
  } else {
    refine(&parameters_, kWarmIterations);
  }
  if (fitted_) updateCovariance();
  return log_likelihood;
}

}  // namespace racer::estimation
