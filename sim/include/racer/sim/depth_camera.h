#pragma once
// Pinhole depth renderer: exact ray casting of a sim::Scene (tori, boxes, ellipsoids, cylinders,
// spheres, ground plane) into a z-depth image (metres along the camera z axis, not ray length),
// with range limits, depth-dependent Gaussian noise sigma(z) = k z^2 (structured-light / stereo
// model, e.g. Khoshelham & Elberink 2012 for the Kinect; Intel's D400 RMS-error model is also
// quadratic in z), random dropouts and quantisation to the PNG depth unit. Multithreaded over
// image rows. No OpenCV: output is a plain struct.
//
// When the camera carries a stereo model (core::StereoDepthModel, camera file block `stereo:`)
// the Gaussian z-noise is replaced by a stereo pass on the clean image: disparity
// d = fx b / z with spatially correlated noise (box-filtered white noise, the footprint of the
// matching window) plus white noise, quantised to the disparity step; flying pixels at depth
// edges (disparity mixed between the two sides); blob-shaped holes (thresholded smooth noise).

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/worker_pool.h"
#include "racer/sim/world.h"

namespace racer::sim {

/// Depth image in metres, row-major (index v * width + u); 0 = invalid / no return.
struct DepthImage {
  int width = 0;
  int height = 0;
  std::vector<float> depth;           ///< m
  std::vector<std::uint16_t> labels;  ///< primitive label per pixel (only when requested)

  float at(int u, int v) const { return depth[static_cast<std::size_t>(v) * width + u]; }
  bool empty() const { return depth.empty(); }
};

/// Converts metres to PNG units: round(z * depth_scale), saturated to 65535; invalid stays 0.
std::vector<std::uint16_t> toUint16(const DepthImage& image, double depth_scale);

struct RenderOptions {
  double noise_k = 0.0015;           ///< 1/m; sigma(z) = noise_k z^2 (m). 0 disables noise.
  double dropout_probability = 0.0;  ///< per valid pixel, in [0, 1)
  bool quantize = true;              ///< round to 1 / camera.depth_scale (the uint16 PNG unit)
  std::uint64_t seed = 1;            ///< noise and dropouts are a pure function of (seed, pixel)
  int threads = 2;                   ///< worker threads over rows (>= 1)
  bool write_labels = false;         ///< also fill DepthImage::labels
  /// Apply camera.stereo when the camera has one (replaces noise_k and dropouts). False renders
  /// a stereo camera with the plain model above.
  bool stereo_model = true;
  bool isValid(std::string* why) const;
};

/// World pose of the camera from the body pose and the camera extrinsics.
Eigen::Isometry3d worldTCamera(const Eigen::Isometry3d& world_T_body,
                               const core::PinholeCamera& camera);

/// Camera pose (OpenCV axes) at `eye` looking at `target`, image "down" towards world -z.
/// `target - eye` must not be vertical.
Eigen::Isometry3d lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target);

/// Exact intersection routines. The ray is o + s d (d need not be unit); each returns the
/// smallest s in (s_min, s_max) where the ray enters the solid, or a negative value for a miss.
double intersectSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                       const SpherePrimitive& sphere, double s_min, double s_max);
double intersectEllipsoid(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                          const EllipsoidPrimitive& ellipsoid, double s_min, double s_max);
double intersectBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const BoxPrimitive& box,
                    double s_min, double s_max);
double intersectCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                         const CylinderPrimitive& cylinder, double s_min, double s_max);
double intersectTorus(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                      const TorusPrimitive& torus, double s_min, double s_max);

/// The stereo pass on a clean z-depth image in place (0 = no return): correlated + white
/// disparity noise, disparity quantisation, flying pixels, holes, then depth quantisation
/// (when `quantize`) and range limits. A pure function of (seed, pixel). Labels (if non-empty)
/// are cleared where a pixel is lost.
void applyStereoModel(const core::PinholeCamera& camera, std::uint64_t seed, bool quantize,
                      DepthImage* image);

class DepthCamera {
 public:
  explicit DepthCamera(core::PinholeCamera camera, RenderOptions options = {});

  const core::PinholeCamera& camera() const { return camera_; }
  const RenderOptions& options() const { return options_; }
  void setOptions(const RenderOptions& options) { options_ = options; }

  /// Renders `scene` seen from world_T_camera into `out` (buffers are reused when sized).
  void render(const Scene& scene, const Eigen::Isometry3d& world_T_camera, DepthImage* out) const;
  DepthImage render(const Scene& scene, const Eigen::Isometry3d& world_T_camera) const;
  /// Convenience: world.scene(t).
  DepthImage render(const World& world, double t, const Eigen::Isometry3d& world_T_camera) const;

 private:
  core::PinholeCamera camera_;
  RenderOptions options_;
  // Row workers, started by the first multi-threaded render (they inherit its thread's nice)
  // and reused by every later frame; concurrent renders by one camera take turns.
  core::LazyWorkerPool pool_;
};

}  // namespace racer::sim
