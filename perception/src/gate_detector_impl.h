#pragma once
// Internal to racer_perception (not installed): the detector's per-frame state and the ring /
// rectangle fits it runs per cluster. gate_detector.cpp drives them (GateDetector::detect),
// ring_fit.cpp holds the ring hypothesis, ring_completion.cpp the completion of rings from
// ground and wall cells and from pieces, rectangle_fit.cpp the rectangle hypothesis.

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/sac_model_circle3d.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <vector>

#include "racer/perception/gate_detector.h"

namespace racer::perception {

/// Orthonormal basis (b1, b2) of the plane normal to unit n (Duff et al. 2017, "Building an
/// orthonormal basis, revisited").
inline void tangentBasis(const Eigen::Vector3d& n, Eigen::Vector3d* b1, Eigen::Vector3d* b2) {
  const double sign = std::copysign(1.0, n.z());
  const double a = -1.0 / (sign + n.z());
  const double b = n.x() * n.y() * a;
  *b1 = Eigen::Vector3d(1.0 + sign * n.x() * n.x() * a, sign * b, -sign * n.x());
  *b2 = Eigen::Vector3d(b, sign + n.y() * n.y() * a, -n.y());
}

/// PCL's circle model with access to its sample generator. The model keeps one generator for
/// its lifetime, so every RANSAC draws from where the previous one stopped: joinRingPieces
/// saves and restores it, and a frame where no group of pieces is accepted then gets the same
/// detections as without that pass.
class CircleModel : public pcl::SampleConsensusModelCircle3D<pcl::PointXYZ> {
 public:
  using pcl::SampleConsensusModelCircle3D<pcl::PointXYZ>::SampleConsensusModelCircle3D;
  boost::mt19937 generator() const { return rng_alg_; }
  /// rng_gen_ draws through a reference to rng_alg_, so assigning the state is enough.
  void setGenerator(const boost::mt19937& g) { rng_alg_ = g; }
};

struct Circle3 {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double radius = 1.0;
};

/// A full-resolution point of a cluster: bias-corrected position, unit ray, depth noise sigma.
struct RingPoint {
  Eigen::Vector3d p;
  Eigen::Vector3d ray;
  double sigma;
};

inline double sq(double x) { return x * x; }

// Segmentation labels (racer/perception/segmentation.h).
constexpr int kGroundLabel = -2;
constexpr int kPlaneLabel = -4;  ///< a removed large plane other than the ground (a wall)

constexpr double kGroundSlack = 0.05;  ///< m, ground-plane error allowed below a ring

constexpr double kMinRectRayCos = 0.2;  ///< rays more grazing than this keep their point
constexpr int kMinBarPoints = 20;       ///< inliers on a bar direction to measure its width

constexpr int kMaxAngularBins = 360;         ///< upper limit of GateDetectorOptions::angular_bins
constexpr int kRectSegments = 8;             ///< segments per side of the occupancy test
constexpr double kJoinSpanFootprints = 3.0;  ///< span tolerance of a joined piece, grid cells
constexpr int kMinOccluderCells = 3;  ///< of the 3 x 3 cells around a point, to call it hidden

enum class PointView { kVisible, kOccluded, kOutside };

/// Front plane of a rectangle hypothesis: a point on it (inlier mean), the normal away from the
/// camera, in-plane axes (eu horizontal, ev up), the inlier band and the inlier count.
struct RectPlane {
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d eu = Eigen::Vector3d::UnitX(), ev = Eigen::Vector3d::UnitY();
  double band = 0.0;
  int inliers = 0;
};

constexpr double kMinTubeRadius = 0.003;  ///< m, floor of the estimated tube radius
// Error model of the estimated tube radius (IQR of the cross-section offsets): ~25 % on the
// stereo scenes of tests/perception/stereo_accuracy_test.cpp (median 7-9 mm on 2-6 cm tubes).
constexpr double kTubeRadiusRelError = 0.25;
constexpr double kMinTubeSigma = 0.003;  ///< m
// Line-of-sight error of a ring centre that the fit's covariance misses, as a share of
// sigma(z) at the centre: calibrated on stereo scenes of other seeds (131, 133) than the
// accuracy test's, where the centres sit 0.1-0.3 sigma(z) too near with a fit sd << that.
constexpr double kRingDepthModelShare = 0.2;
// After the first refit, the tube rounds and the second completion changed the radius of the
// accepted rings of the stereo bench scenes by -2 % .. +13 %. A refit that leaves the radius
// range by more than this factor is a diverged fit (clutter or a wall piece, 1-50 m) that the
// final radius test rejects: dropping it there left every detection of the stereo and clean
// test scenes unchanged and skips about half of the refits.
constexpr double kRadiusExitMargin = 1.25;
/// Slack of the early ring tests (earlyRingTests) against the final ones.
struct EarlySlack {
  double coverage_share;   ///< of min_coverage
  double visible_share;    ///< of min_visible
  double blocked_factor;   ///< of max_blocked
  double roundness_slack;  ///< m, over the roundness limit
};
// The accepted rings of the stereo bench and test scenes had, after the first Gauss-Newton
// round of the first refit: coverage >= 0.26, visible share >= 0.44, blocked share <= 0.60,
// roundness RMS <= limit + 5.6 mm; after the whole first refit: coverage >= 0.29, visible
// share >= 0.5, blocked share <= 0.63, roundness <= limit + 0.4 mm. The second completion
// and the tube rounds still add arcs and move the circle, hence the slack.
// On the RANSAC circle (prior tube) the accepted rings had a visible share >= 0.56 and a
// blocked share <= 0.78.
constexpr double kEarlyRansacVisibleShare = 0.9;    ///< of min_visible
constexpr double kEarlyRansacBlockedFactor = 2.25;  ///< of max_blocked
constexpr EarlySlack kEarlyAfterFirstRound{0.25, 0.7, 2.25, 0.010};
constexpr EarlySlack kEarlyAfterFirstRefit{0.25, 0.8, 2.0, 0.005};
// Largest component joinRingPieces takes as a piece: the ring pieces the join found on the
// stereo scenes were 10-160 cells; larger components (poles, walls' remnants, clutter) carry
// their own circle or none. In scratch runs of an earlier variant (join after the
// per-component fits) over 480 stereo ring scenes of seeds 31-83, taking every size grouped
// poles with clutter and found 7 rings fewer than 200 cells; 100 cells found 4 fewer, 400 the
// same with one more false detection.
constexpr int kMaxRingPieceCells = 200;
constexpr int kMinJoinedPieceCells = 20;       ///< cells a piece must have on a joined ring
constexpr int kTubeRadiusRounds = 3;           ///< estimate -> refit rounds at most
constexpr double kTubeRadiusConverged = 0.05;  ///< relative growth that ends the rounds

inline double quantile(std::vector<double>* v, double f) {
  if (v->empty()) return 0.0;
  const std::size_t k =
      std::min(v->size() - 1, static_cast<std::size_t>(f * double(v->size() - 1) + 0.5));
  std::nth_element(v->begin(), v->begin() + k, v->end());
  return (*v)[k];
}

struct GateDetector::Impl {
  explicit Impl(const GateDetectorOptions& o);

  GateDetectorOptions options;  // per frame: noise_k from the camera's stereo model
  FrameSegmenter segmenter;
  ObstacleDetector obstacles;
  Segmentation seg;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
  std::shared_ptr<CircleModel> circle_model;

  // Per-frame context.
  const DepthFrame* frame = nullptr;
  const core::PinholeCamera* camera = nullptr;
  Eigen::Vector3d up_camera = -Eigen::Vector3d::UnitY();
  double tube_r = 0.025;  ///< m, tube radius of the current ring hypothesis (prior or estimate)
  // Spatially correlated depth noise (stereo matching windows): share rho of the variance is
  // shared over blobs of L x L pixels, so the mean of n dense points has variance
  // sigma^2 ((1 - rho) + rho L^2) / n instead of sigma^2 / n (n >> L^2).
  double noise_rho = 0.0, noise_blob_px = 1.0;
  int gathered = 0;  ///< full-resolution points before thinning

  // Reused buffers.
  std::vector<RingPoint> ring_points;
  std::vector<RingPoint> raw_points;  ///< ring_points before the tube-bias shift
  std::vector<char> inlier_flags;
  std::vector<int> inlier_index;  ///< indices of the set inlier_flags, per refine round
  std::vector<int> remaining, kept, candidates;
  std::vector<char> consumed, in_candidates;  // per grid cell
  std::vector<double> cluster_extent;  ///< m, per component: largest cell distance to centroid
  pcl::Indices ransac_indices;
  std::vector<double> bin_sum;
  std::vector<int> bin_count;
  std::vector<double> scratch_a, scratch_b, scratch_e, scratch_h;
  std::vector<Eigen::Vector3f> obstacle_points;

  double sigma(double z) const { return options.segmentation.sigma(z); }

  /// Depth-jump threshold of the segmentation, used to gather full-resolution pixels.
  double jump(double z) const {
    const SegmentationOptions& s = options.segmentation;
    return s.jump_abs + s.jump_rel * z + s.jump_sigmas * M_SQRT2 * s.sigma(z);
  }

  /// Full-resolution points of the cells (within the segmentation's depth jump of their cell's
  /// point), thinned evenly to refit_max_points, into raw_points; then applyTubeShift.
  void gatherFullResolution(const std::vector<int>& cells);

  /// ring_points = raw_points moved along their rays by tube_bias tube_r (the tube rounds of
  /// tryRing change only tube_r, so they re-shift instead of gathering again).
  void applyTubeShift();

  /// False when a refit radius is so far outside [min_radius, max_radius] that the later
  /// rounds cannot bring it back (see kRadiusExitMargin): the hypothesis is dropped before the
  /// remaining refits instead of at the final radius test.
  bool radiusCanPass(double r) const {
    return r >= options.min_radius / kRadiusExitMargin &&
           r <= options.max_radius * kRadiusExitMargin;
  }

  /// Variance inflation of a mean over the (thinned) refit points for correlated noise: after
  /// thinning by t a blob of L^2 pixels holds L^2 / t of them.
  double noiseInflation() const;

  /// Per-point inlier bands (axial, radial) for a circle: tube radius + 1 cm + g sigma(z) times
  /// the component of the ray along the axis / the radial direction (depth noise is along the
  /// ray, so a ring seen face-on is precise radially and noisy axially).
  bool isInlier(const RingPoint& rp, const Circle3& c, double* h, double* radial,
                Eigen::Vector3d* w_hat) const;

  /// Weighted Gauss-Newton (Levenberg-Marquardt damped) fit of a 3-D circle to the inliers:
  /// residuals h = (p - c).n and rho - R with rho = |(p - c) - h n| (the two components of the
  /// point-to-circle distance; cf. Eberly, "Fitting 3D data with a cylinder/circle"), each
  /// scaled by its expected noise. Parameters: centre (3), normal (2 tangent angles), radius.
  /// Returns the number of inliers; fills the 3x3 centre covariance.
  /// With `first_round_slack`, a circle failing earlyRingTests after the first round returns
  /// -1 (dropped) without the next rounds.
  int refine(Circle3* c, Eigen::Matrix3d* center_cov,
             const EarlySlack* first_round_slack = nullptr);

  /// Tube radius from the width of the tube's cross-section in the image. Each inlier's ray
  /// meets the ring plane at a radial offset x_plane from the centre line; the ray's distance
  /// to the centre line is x = x_plane cos(beta), with beta the angle between the ray and the
  /// normal within the tube's cross-section plane. Pixels sample x uniformly over [-r, r]
  /// (variance r^2 / 3), blurred by the pixel footprint z / f (variance (z / f)^2 / 12); depth
  /// noise does not enter (only the pixel direction is used). The spread is taken from the
  /// interquartile range (IQR = r for the uniform law) to ignore flying pixels and outliers,
  /// after removing the pixel blur in quadrature. Returns < 0 with too few inliers.
  double estimateTubeRadius(const Circle3& c);

  /// Angular coverage of the inliers over the observable part of the circle. A bin is not
  /// observable when its circle point projects outside the image or the range, or when the
  /// frame shows something clearly in front of it (occlusion).
  void coverage(const Circle3& c, double* covered, double* visible) const;

  /// Whether angular bin b (of angular_bins, from e1 towards e2) of the circle is observable.
  bool binObservable(const Circle3& c, const Eigen::Vector3d& e1, const Eigen::Vector3d& e2,
                     int b) const;

  /// Share of observable bins (the `visible` of coverage), without points.
  double visibleShare(const Circle3& c) const;

  /// Roundness: RMS over angular bins of the mean radial residual of the inliers. A ring's
  /// profile is flat; a square frame's inliers follow R (1 / cos(phi) - 1) and swing by several
  /// centimetres between the middle of a side and the band's ends.
  double roundnessRms(const Circle3& c);

  /// Expected roundness RMS from noise alone: 2 x (median radial noise / sqrt(points per bin)).
  double roundnessNoise(const Circle3& c) const;

  /// Hole test: share of sample rays through the inside of the fitted circle (radius < 0.7 R)
  /// that hit a surface in front of, or at, the circle's plane. Through a ring the camera sees
  /// the background (or nothing); a sphere, disc or plate blocks these rays. Samples outside
  /// the image are skipped; returns 1 when none is observable.
  double holeBlockedShare(const Circle3& c) const;

  /// Depth along the unit ray of the removed large plane (seg.planes) nearest to depth z on
  /// that ray, or 0 when no plane is crossed in front of the camera.
  double removedPlaneDepth(const Eigen::Vector3d& ray, double z) const;

  /// Ring arcs split into several components (a thin tube at range, cut by the stereo noise, the
  /// flying-pixel and wall removal, or by a pole in front): when no piece alone carries the
  /// circle (its RANSAC circle is a small arc's guess), the completion from it never finds the
  /// others. Unconsumed components of at most kMaxRingPieceCells cells whose image boxes lie
  /// within ring_join_gap (metric, at their range) of each other and whose centroids lie
  /// within a ring's diameter are grouped (union-find), and each group of two or more is tried
  /// as one ring. A group passing the ring
  /// tests is also offered to `rectangle` (when set; it tries `remaining`), as a component is.
  void joinRingPieces(const std::function<bool(GateDetection*)>& rectangle,
                      std::vector<GateDetection>* gates);

  /// Ring hypothesis on the given cells. On success fills `gate` and returns true.
  bool tryRing(const std::vector<int>& cells, GateDetection* gate);

  /// Bar width of a rectangle hypothesis from the in-plane inlier coordinates (scratch_a / b,
  /// extents [a0, a1] x [b0, b1]) with the bars' side faces seen at an angle removed;
  /// t_apparent (the quantile over all edges) when too few points.
  double barWidth(double a0, double a1, double b0, double b1, const Eigen::Vector3d& m,
                  const Eigen::Vector3d& normal, const Eigen::Vector3d& eu,
                  const Eigen::Vector3d& ev, double t_apparent);

  /// Variance inflation of a mean over n dense grid cells for correlated noise: a blob of
  /// L x L pixels spans L^2 / s^2 cells of the grid.
  double rectNoiseInflation() const {
    const double cells_per_blob = noise_blob_px / sq(double(seg.stride));
    return std::max(1.0, (1.0 - noise_rho) + noise_rho * cells_per_blob);
  }

  /// Completion of a ring hypothesis into `candidates`: the cluster's cells, cells of other
  /// components on the circle (an occluder in front of the ring, e.g. a pole, cuts it into
  /// several), and cells removed as ground that lie on the circle's tube.
  void completeCandidates(const std::vector<int>& cells, const Circle3& circle, double thr);

  /// The final coverage, visibility, hole and roundness tests with slack: a hypothesis that
  /// fails them by that much in the first refit is dropped before the rest of the refits (most
  /// of a hypothesis's cost).
  bool earlyRingTests(const Circle3& c, const EarlySlack& slack);

  /// True when the circle reaches below the ground plane found in the frame by more than the
  /// tube and the noise: the completion takes ground cells, so a circle through the ground
  /// (ground + clutter) must not pass as a gate standing on it.
  bool belowGround(const Circle3& c) const;

  /// Distance of a point to a circle (the curve): sqrt(h^2 + (rho - R)^2).
  static double pointToCircle(const Eigen::Vector3d& p, const Circle3& c) {
    const Eigen::Vector3d q = p - c.center;
    const double h = q.dot(c.normal);
    const double radial = (q - h * c.normal).norm() - c.radius;
    return std::sqrt(h * h + radial * radial);
  }

  /// Distance of a grid cell's (bias-corrected) point to a circle.
  double distanceToCircle(int idx, const Circle3& c) const;

  /// Plane RANSAC (60 samples) on the cells, then refitRectanglePlane; false when under 60 % of
  /// the cells are inliers or the plane is near-horizontal.
  bool rectanglePlane(const std::vector<int>& cells, RectPlane* pl);

  /// Total least-squares plane of the cells within pl->band of n.p = offset, with the in-plane
  /// axes (ev: the expected up projected on the plane).
  bool refitRectanglePlane(const std::vector<int>& cells, const Eigen::Vector3d& normal,
                           double offset, RectPlane* pl);

  /// In-plane coordinates (scratch_a along eu, scratch_b along ev) of the cells in the band.
  void planeCoordinates(const std::vector<int>& cells, const RectPlane& pl);

  /// Whether the plane point (x, y) projects outside the image or range, lies behind a surface
  /// clearly in front of the plane (occluded), or could be seen.
  PointView rectanglePointView(const RectPlane& pl, double x, double y) const;

  /// Frame test on the coordinates of planeCoordinates: extents, bar width, side occupancy
  /// over the observable segments, corners. `reached` tells whether the extents and the bar
  /// width passed (a piece of a frame cut by an occluder gets that far).
  bool frameTest(const RectPlane& pl, int n_cells, bool* reached, GateDetection* gate);

  /// Rectangle hypothesis: plane RANSAC, then a frame test in plane coordinates (horizontal u,
  /// vertical v from the expected up direction; gates only yaw). `piece`: see frameTest.
  bool tryRectangle(const std::vector<int>& cells, GateDetection* gate, bool* piece);

  /// Completion of a rectangle across pieces: the cells plus other unconsumed components in
  /// their plane's band whose in-plane box lies within rect_join_gap of theirs (a pole in
  /// front splits a frame in two), then the frame test on the union, left in `candidates`.
  bool tryRectangleCompleted(const std::vector<int>& cells, GateDetection* gate);
};

}  // namespace racer::perception
