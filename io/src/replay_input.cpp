#include "racer/io/replay_input.h"

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>

#include "racer/datasets/tum.h"
#include "racer/io/loaders.h"
#include "racer/io/yaml_field.h"

namespace racer::io {
namespace fs = std::filesystem;

ReplayInput openTumReplayInput(const std::string& dir, const ReplayInputOptions& options) {
  using datasets::TumLayout;
  ReplayInput in;
  in.path = dir;
  in.kind = "tum";
  const std::string camera_file = options.camera_file.empty()
                                      ? (fs::path(dir) / TumLayout::kCamera).string()
                                      : options.camera_file;
  const core::PinholeCamera camera = loadCamera(camera_file);  // InputError naming the field
  const std::string track_file = (fs::path(dir) / TumLayout::kTrack).string();
  if (!options.track_file.empty()) {
    in.track = loadTrack(options.track_file);
    in.track_file = options.track_file;
  } else if (fs::exists(track_file)) {
    in.track = loadTrack(track_file);
    in.track_file = track_file;
  }
  const std::string quadrotor_file = (fs::path(dir) / "quadrotor.yaml").string();
  if (fs::exists(quadrotor_file)) in.quadrotor_file = quadrotor_file;
  try {
    auto source = std::make_unique<datasets::TumDepthSource>(dir, camera);
    in.listed_frames = source->listedLines();
    in.out_of_order = source->outOfOrderLines();
    in.frames = std::move(source);
    in.poses = datasets::readTumGroundTruth((fs::path(dir) / TumLayout::kGroundTruth).string(),
                                            &in.pose_skips);
  } catch (const datasets::DatasetError& e) {
    throw InputError(e.what());
  }
  if (in.poses.empty())
    throw InputError((fs::path(dir) / TumLayout::kGroundTruth).string() +
                     ": no usable pose line (replay needs the body pose of every frame)");
  return in;
}

ReplayInput openReplayInput(const std::string& path, const ReplayInputOptions& options) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return openTumReplayInput(path, options);
  if (fs::path(path).extension() == ".bag") return openBagReplayInput(path, options);
  if (!fs::exists(path, ec)) throw InputError(path + ": no such dataset directory or file");
  throw InputError(path +
                   ": unsupported input (expected a TUM-layout dataset directory or a .bag file)");
}

core::DepthImageView depthView(const datasets::DepthImage& image) {
  if (image.depth_m.type() != CV_32FC1 || !image.depth_m.isContinuous())
    return {0, 0, nullptr, image.t};
  return {image.depth_m.cols, image.depth_m.rows, image.depth_m.ptr<float>(0), image.t};
}

std::ofstream openDetectionsJsonl(const std::string& out_dir) {
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw InputError(out_dir + ": cannot create (" + ec.message() + ")");
  std::ofstream jsonl((fs::path(out_dir) / "detections.jsonl").string());
  if (!jsonl) throw InputError(out_dir + "/detections.jsonl: cannot write");
  return jsonl;
}

void writeCameraYaml(const core::PinholeCamera& camera, const std::string& file) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::Comment(
      "Depth camera of this dataset (docs/ARCHITECTURE.md camera file): intrinsics in px, "
      "depth_scale in "
      "PNG units per metre, ranges in m, T_body_camera maps camera-frame points into the body");
  out << YAML::BeginMap;
  out << YAML::Key << "width" << YAML::Value << camera.width;
  out << YAML::Key << "height" << YAML::Value << camera.height;
  out << YAML::Key << "fx" << YAML::Value << camera.fx;
  out << YAML::Key << "fy" << YAML::Value << camera.fy;
  out << YAML::Key << "cx" << YAML::Value << camera.cx;
  out << YAML::Key << "cy" << YAML::Value << camera.cy;
  out << YAML::Key << "depth_scale" << YAML::Value << camera.depth_scale;
  out << YAML::Key << "min_range" << YAML::Value << camera.min_range;
  out << YAML::Key << "max_range" << YAML::Value << camera.max_range;
  out << YAML::Key << "T_body_camera" << YAML::Value << YAML::BeginSeq;
  const Eigen::Matrix4d m = camera.body_T_camera.matrix();
  for (int r = 0; r < 4; ++r) {
    out << YAML::Flow << YAML::BeginSeq;
    for (int c = 0; c < 4; ++c) out << m(r, c);
    out << YAML::EndSeq;
  }
  out << YAML::EndSeq << YAML::EndMap;
  std::ofstream f(file);
  f << out.c_str() << '\n';
  if (!f) throw InputError(file + ": cannot write");
}

void writeTrackYaml(const std::string& track_file, const std::string& out_file) {
  YAML::Node root;
  try {
    root = YAML::Load(readInputFile(track_file, kMaxYamlFileBytes));
  } catch (const YAML::Exception& e) {
    throw InputError(track_file + ": " + oneLine(e.what()));
  }
  root.remove("quadrotor");
  root.remove("camera");
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::Comment("Ground-truth track of this dataset (copy of " +
                       fs::path(track_file).filename().string() + ")");
  out << root;
  std::ofstream f(out_file);
  f << out.c_str() << '\n';
  if (!f) throw InputError(out_file + ": cannot write");
}

}  // namespace racer::io
