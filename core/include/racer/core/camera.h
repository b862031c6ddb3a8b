#pragma once
// Pinhole depth camera model (OpenCV convention: x right, y down, z forward).

#include <Eigen/Geometry>
#include <string>

namespace racer::core {

/// Optional stereo depth model (active stereo such as RealSense D4xx, OAK-D, ZED). Depth comes
/// from disparity d = fx baseline / z, so a disparity error of `subpixel` px gives a depth
/// error sigma(z) = subpixel z^2 / (fx baseline) = k z^2. Off (baseline 0) for a plain z-depth
/// camera; old camera files without a `stereo:` block keep that behaviour.
struct StereoDepthModel {
  double baseline = 0.0;               ///< m; 0 = no stereo model
  double subpixel = 0.07;              ///< px, RMS disparity error of the matcher
  double noise_k = 0.0;                ///< 1/m; sigma(z) = k z^2; 0 = subpixel / (fx baseline)
  double correlation_px = 4.0;         ///< px, size of the correlated (matching-window) noise blobs
  double correlated_share = 0.7;       ///< share of the disparity noise variance that is correlated
  double disparity_step = 1.0 / 32.0;  ///< px, disparity quantisation (5-bit subpixel)
  double hole_fraction = 0.03;         ///< share of pixels lost in blob-shaped holes
  double hole_size_px = 5.0;           ///< px, typical hole size
  double flying_pixel_fraction = 0.5;  ///< share of depth-edge pixels given a mixed depth
  double edge_jump = 0.15;             ///< m (+ 5 % of z): depth step that makes an edge

  bool enabled() const { return baseline > 0.0; }
  /// k of sigma(z) = k z^2 (1/m), from noise_k or from subpixel / (fx baseline).
  double sigmaK(double fx) const {
    if (!enabled()) return 0.0;
    return noise_k > 0.0 ? noise_k : subpixel / (fx * baseline);
  }
  /// RMS disparity error (px) that yields sigmaK.
  double disparitySigma(double fx) const { return sigmaK(fx) * fx * baseline; }
};

struct PinholeCamera {
  int width = 640;
  int height = 480;
  double fx = 337.0, fy = 337.0;  ///< px (default ~87 deg horizontal field of view at 640 px)
  double cx = 319.5, cy = 239.5;  ///< px
  double depth_scale = 1000.0;    ///< PNG units per metre (1000 = mm, 5000 = TUM)
  double min_range = 0.2;         ///< m
  double max_range = 10.0;        ///< m
  /// Maps camera-frame points into the body frame (file key T_body_camera).
  Eigen::Isometry3d body_T_camera = Eigen::Isometry3d::Identity();
  /// Stereo depth model (file block `stereo:`); off when absent.
  StereoDepthModel stereo;

  /// Horizontal field of view, rad.
  double horizontalFov() const;
  /// False with a reason (field name first) when a parameter is out of range: sides 1..8192 px,
  /// fx, fy in [1, 1e6] px, depth_scale in [1e-3, 1e6], ranges <= 1e4 m, body_T_camera finite
  /// with a proper rotation (orthonormal, determinant +1; a mirror image is rejected).
  bool isValid(std::string* why) const;
};

}  // namespace racer::core
