#pragma once
// Depth frame -> point grid -> ground removal -> connected components in image space.
//
// The frame is sampled on a grid of `stride` x `stride` pixel cells (one back-projected point per
// cell). The ground is a RANSAC plane (Fischler & Bolles 1981) on a sparse sample of the grid,
// constrained to be roughly horizontal (normal within max_ground_tilt_deg of the expected up
// direction) and below the camera, refined by least squares. Non-ground cells are joined into
// components when 8-neighbours differ in depth by less than a noise-aware jump threshold
// (image-space region growing; cf. Trevor et al. 2013, "Efficient organized point cloud
// segmentation with connected components"), which costs ~1 ms instead of PCL's ~20 ms
// VoxelGrid + EuclideanClusterExtraction. Before that, large planes of any orientation (walls;
// the ground when the up prior is off) are removed, and flying pixels at depth edges dropped.

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/perception/depth_frame.h"

namespace racer::perception {

struct SegmentationOptions {
  int stride = 2;           ///< px; grid cell size (>= 1)
  double noise_k = 0.0015;  ///< 1/m; expected depth noise sigma(z) = noise_k z^2
  bool remove_ground = true;
  double ground_distance = 0.05;      ///< m; plus 3 sigma(z) |cos| of the ray to the plane
  double max_ground_tilt_deg = 25.0;  ///< deg; ground normal vs expected up
  int ground_sample = 1500;           ///< cells sampled for RANSAC
  int ground_iterations = 80;
  double min_ground_share = 0.05;  ///< of the sampled cells, to accept a plane
  double jump_abs = 0.10;          ///< m; depth jump threshold = jump_abs + jump_rel z
  double jump_rel = 0.03;          ///<     + jump_sigmas sqrt(2) sigma(z)
  double jump_sigmas = 4.0;
  int neighbourhood = 1;       ///< cells; 1 = 8-neighbours, 2 = 5x5 (bridges dropouts)
  int min_cluster_cells = 10;  ///< smaller components are dropped as speckle
  // Large planes (walls, and the ground when the prior up direction is wrong or absent): plane
  // RANSAC with any orientation on the same sparse sample, after the ground. A plane is removed
  // when its inliers cover more than min_plane_area (metric area of the grid cells): a gate's
  // frame (perimeter x bar width, ~1 m^2 for a 2.4 m frame with 10 cm bars) never does.
  bool remove_planes = true;
  int max_planes = 3;
  int plane_iterations = 60;
  double plane_distance = 0.04;  ///< m; plane band = this + 3 sigma(z) |cos(ray, n)|
  double min_plane_area = 3.0;   ///< m^2
  /// With a band of several sigma(z) (0.3-0.4 m at 5 m under stereo noise) a plane found this
  /// way also takes a gate frame standing in it. Each connected patch of the plane's inlier
  /// cells (smaller than min_plane_area) is kept instead of removed when the camera sees
  /// through the middle of its image bounding box (the central hollow_box share of each side):
  /// at least hollow_share of the cells there are empty or lie behind the plane. A wall patch
  /// is solid; a frame's or ring's middle is its opening.
  bool keep_hollow_patches = true;
  double hollow_box = 0.4;    ///< share of the bounding box's width / height, centred, (0, 1)
  double hollow_share = 0.5;  ///< (0, 1]
  /// Without a reliable up direction, a removed plane below the camera whose normal is within
  /// this angle of the prior up is reported as the ground.
  double max_ground_prior_deg = 60.0;
  /// Flying pixels: cells with one 4-neighbour (on the grid) much nearer and the opposite one
  /// much farther (by > flying_jump + flying_sigmas sigma(z)) lie on a depth edge between the
  /// two surfaces (stereo matching windows straddling the edge); they are dropped.
  bool remove_flying = true;
  double flying_jump = 0.05;  ///< m
  double flying_sigmas = 3.0;
  std::uint32_t seed = 7;  ///< RANSAC sampling (deterministic per frame)

  bool isValid(std::string* why) const;
  double sigma(double z) const { return noise_k * z * z; }
};

struct Cluster {
  std::vector<int> cells;                              ///< indices into the grid
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();  ///< camera frame
};

/// Result of one frame; buffers are reused between frames by FrameSegmenter.
struct Segmentation {
  int grid_width = 0, grid_height = 0, stride = 1;
  std::vector<Eigen::Vector3f> points;  ///< camera frame per cell; z = 0 when the cell is empty
  std::vector<int> labels;  ///< -1 empty, -2 ground, -4 other large plane, -5 flying pixel,
                            ///< >= 0 cluster index
  std::vector<Cluster> clusters;
  bool ground_found = false;
  Eigen::Vector4d ground_plane = Eigen::Vector4d::Zero();  ///< camera frame, n up, n.p + d = 0
  std::vector<Eigen::Vector4d> planes;  ///< other removed large planes (n, d), camera frame
  int valid_cells = 0;
  double cloud_ms = 0.0, ground_ms = 0.0, segment_ms = 0.0;
};

class FrameSegmenter {
 public:
  explicit FrameSegmenter(SegmentationOptions options = {}) : options_(options) {}
  const SegmentationOptions& options() const { return options_; }
  void setOptions(const SegmentationOptions& options) { options_ = options; }

  /// `up_camera`: expected world-up direction in the camera frame (from the pose, or from the
  /// extrinsics for a level body). The frame must already have passed checkDepthFrame.
  void segment(const DepthFrame& frame, const core::PinholeCamera& camera,
               const Eigen::Vector3d& up_camera, Segmentation* out);

 private:
  // The steps of segment(), in order; each reads and writes out->labels.
  void buildGrid(const DepthFrame& frame, const core::PinholeCamera& camera, Segmentation* out);
  void removeGround(const Eigen::Vector3f& up, Segmentation* out);
  void removePlanes(const Eigen::Vector3f& up, const core::PinholeCamera& camera,
                    Segmentation* out);
  void removeFlying(Segmentation* out);
  void connectComponents(Segmentation* out);

  SegmentationOptions options_;
  std::vector<int> queue_, sample_;
  std::vector<float> sample_ratio_;
  std::vector<int> remaining_sample_;
  std::vector<int> patch_;
  std::vector<char> in_plane_;
  std::vector<float> range_, noise3_;  ///< per cell: max(|p|, 1e-6), 3 noise_k z^2
  std::vector<int> free_, inliers_;    ///< plane removal: unassigned cells, a plane's inliers
};

}  // namespace racer::perception
