#pragma once
// TUM RGB-D dataset layout (docs/ARCHITECTURE.md "Datasets"; Sturm et al., IROS 2012, file formats of
// https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats):
//   DIR/depth.txt        "timestamp filename" per line, filename relative to DIR
//   DIR/depth/*.png      16-bit single-channel, camera depth_scale units per metre (0 = none)
//   DIR/groundtruth.txt  "timestamp tx ty tz qx qy qz qw": the body in the world
//   DIR/camera.yaml      camera file (intrinsics, depth_scale, ranges, T_body_camera)
//   DIR/track.yaml       optional ground-truth track
// Lines starting with '#' and blank lines are comments. Lines may be unsorted; they are sorted
// by timestamp. camera.yaml / track.yaml are YAML and parsed by racer::apps (this module knows
// no YAML); here they are only named.

#include <Eigen/Geometry>
#include <stdexcept>
#include <string>
#include <vector>

#include "racer/datasets/dataset.h"

namespace racer::datasets {

/// A dataset file that cannot be used at all (missing depth.txt, unreadable groundtruth.txt).
/// The message is one line naming the file ("DIR/depth.txt: cannot open").
class DatasetError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// File names of the layout inside a dataset directory.
struct TumLayout {
  static constexpr const char* kDepthList = "depth.txt";
  static constexpr const char* kDepthDir = "depth";
  static constexpr const char* kGroundTruth = "groundtruth.txt";
  static constexpr const char* kCamera = "camera.yaml";
  static constexpr const char* kTrack = "track.yaml";
};

/// Skip reasons used by the TUM reader (SkipLog keys).
namespace skip {
inline constexpr const char* kMalformedLine = "malformed line";
inline constexpr const char* kBadTimestamp = "bad timestamp";
inline constexpr const char* kDuplicateTimestamp = "duplicate timestamp";
inline constexpr const char* kMissingFile = "missing file";
inline constexpr const char* kTruncatedPng = "truncated PNG";
inline constexpr const char* kUnreadableImage = "unreadable image";
inline constexpr const char* kWrongSize = "wrong size";
inline constexpr const char* kWrongDepth = "wrong pixel type";
inline constexpr const char* kBadPose = "bad pose";
inline constexpr const char* kNoPose = "no pose";
}  // namespace skip

struct TumReaderOptions {
  /// Check that every PNG ends with its IEND chunk (a truncated file is skipped even when the
  /// decoder would return a partial image).
  bool check_png_end = true;
  /// Accept 32-bit float single-channel images (metres) as well as 16-bit ones (some tools
  /// write TIFF / EXR depth); false: only 16-bit.
  bool accept_float = false;
  bool isValid(std::string* why) const;
};

/// depth.txt + depth/*.png of a TUM-layout directory as a DepthSource. The list is parsed in
/// the constructor (bad lines are counted in skipped() at once); images are decoded in next().
class TumDepthSource : public DepthSource {
 public:
  /// Throws DatasetError when DIR/depth.txt cannot be opened, std::invalid_argument for invalid
  /// options or camera.
  TumDepthSource(const std::string& dir, const core::PinholeCamera& camera,
                 TumReaderOptions options = {});

  bool next(DepthImage* image) override;
  const SkipLog& skipped() const override { return skipped_; }
  const core::PinholeCamera& camera() const override { return camera_; }

  /// Non-comment lines of depth.txt (each ends up a frame or a skip).
  int listedLines() const { return listed_lines_; }
  /// Lines that were out of time order in the file (sorted, not skipped).
  int outOfOrderLines() const { return out_of_order_; }
  /// Usable entries left after parsing the list (frames next() will try).
  int entries() const { return static_cast<int>(entries_.size()); }

 private:
  struct Entry {
    double t = 0.0;
    std::string file;  // as listed, relative to dir
    int line = 0;
  };
  std::string dir_;
  core::PinholeCamera camera_;
  TumReaderOptions options_;
  std::vector<Entry> entries_;
  std::size_t next_ = 0;
  SkipLog skipped_;
  int listed_lines_ = 0;
  int out_of_order_ = 0;
};

/// Reads DIR/groundtruth.txt. Bad lines (malformed, non-finite, zero quaternion, duplicate
/// time) are counted in `skipped`. Throws DatasetError when the file cannot be opened.
PoseHistory readTumGroundTruth(const std::string& file, SkipLog* skipped);

/// Largest depth image accepted (width and height, px; PinholeCamera allows the same).
inline constexpr int kMaxDepthImageSide = 8192;

/// Width and height from the header of a PNG (IHDR) or TIFF (first IFD; tiles must not be
/// larger than the image) without decoding it; false with a reason for any other content or a
/// header that is malformed. *format is "png" or "tiff".
bool depthImageHeader(const std::string& bytes, int* width, int* height, std::string* format,
                      std::string* why);
/// Decodes a depth image (PNG or TIFF bytes) into *raw (OpenCV IMREAD_UNCHANGED). The header's
/// size is checked before the decoder allocates anything: it must be at most
/// kMaxDepthImageSide per side and equal to expected_width x expected_height when those are
/// > 0. Returns "" on success, otherwise one of the skip:: reasons (kWrongSize,
/// kUnreadableImage, kTruncatedPng) with *detail saying why. Never throws.
std::string decodeDepthImage(const std::string& bytes, int expected_width, int expected_height,
                             cv::Mat* raw, std::string* detail);
/// readRegularFile (size limit InputLimits::kMaxImageFileBytes) + decodeDepthImage; a missing
/// or non-regular file gives skip::kMissingFile.
std::string readDepthImageFile(const std::string& path, int expected_width, int expected_height,
                               cv::Mat* raw, std::string* detail);

/// Parses one timestamp token: finite, in 0..InputLimits::kMaxTimestamp, all characters used;
/// false otherwise.
bool parseTimestamp(const std::string& token, double* t);

/// Depth in metres (CV_32FC1, 0 = none) -> PNG units round(z * depth_scale) (CV_16UC1),
/// saturated at 65535; non-finite and <= 0 become 0.
cv::Mat metresToUnits(const cv::Mat& depth_m, double depth_scale);
/// CV_16UC1 units -> CV_32FC1 metres (0 stays 0).
cv::Mat unitsToMetres(const cv::Mat& units, double depth_scale);

struct TumWriterOptions {
  /// 0..9, zlib level (lossless at every level). 1: on noisy 640x480 depth, level 9 was 4.5x
  /// slower (0.1 s a frame) for 4 % smaller files (racer record, sample track).
  int png_compression = 1;
  /// Timestamp decimals in depth.txt / groundtruth.txt and the PNG names (TUM uses 6).
  int time_decimals = 6;
  bool isValid(std::string* why) const;
};

/// Writes a TUM-layout dataset: depth/<t>.png, depth.txt and groundtruth.txt (camera.yaml and
/// track.yaml are YAML and written by racer::apps). Poses may be added in any order and at any
/// rate; they are written sorted at finish(), one per distinct written timestamp (the first
/// added wins). Pose numbers use 17 significant digits so that reading them back is exact.
class TumWriter {
 public:
  /// Creates DIR and DIR/depth; throws DatasetError when it cannot.
  TumWriter(const std::string& dir, const core::PinholeCamera& camera,
            TumWriterOptions options = {});
  ~TumWriter();
  TumWriter(const TumWriter&) = delete;
  TumWriter& operator=(const TumWriter&) = delete;

  /// Writes one frame (CV_32FC1 metres, camera size); returns its file name relative to DIR.
  /// Throws DatasetError when the PNG cannot be written or the image has the wrong size/type.
  std::string addFrame(const DepthImage& image);
  void addPose(const StampedPose& pose);
  /// Writes depth.txt and groundtruth.txt (also called by the destructor if not done).
  void finish();

  int frames() const { return static_cast<int>(frame_lines_.size()); }
  int poses() const { return static_cast<int>(poses_.size()); }
  /// Bytes of the PNGs written so far.
  std::uintmax_t pngBytes() const { return png_bytes_; }
  const std::string& dir() const { return dir_; }
  std::string formatTime(double t) const;

 private:
  std::string dir_;
  core::PinholeCamera camera_;
  TumWriterOptions options_;
  std::vector<std::pair<double, std::string>> frame_lines_;
  std::vector<std::pair<std::string, Eigen::Isometry3d>> poses_;  // written time, pose
  std::uintmax_t png_bytes_ = 0;
  bool finished_ = false;
};

}  // namespace racer::datasets
