#pragma once
// File loaders (YAML, docs/ARCHITECTURE.md formats) for tracks, quadrotors and cameras. They
// validate every field and throw InputError naming the file and the field.

#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/track.h"
#include "racer/io/yaml_field.h"

namespace racer::io {

core::Track loadTrack(const std::string& file);
core::QuadrotorParams loadQuadrotor(const std::string& file);
core::PinholeCamera loadCamera(const std::string& file);
/// A depth image file in metres, row-major camera.width x camera.height: a 16-bit PNG in the
/// camera's depth_scale units or a 32-bit float TIFF/EXR in metres. Size and header are
/// checked before decoding; decoder chatter on stderr is silenced (one error line). Throws
/// InputError naming the file (and camera_file when the size does not match it).
std::vector<float> loadDepthImage(const std::string& file, const core::PinholeCamera& camera,
                                  const std::string& camera_file);

/// Parsers for a node already inside a file (used by the file loaders and by problem files).
core::Track parseTrack(const YamlField& root);
core::QuadrotorParams parseQuadrotor(const YamlField& root);
core::PinholeCamera parseCamera(const YamlField& root);
/// `motion` map of docs/ARCHITECTURE.md about `center`; an absent node gives StaticMotion.
core::TimeFunctionPtr parseMotion(const std::optional<YamlField>& motion,
                                  const Eigen::Vector3d& center);

}  // namespace racer::io

// The CLI (racer::apps) uses these names as its own.
namespace racer::apps {
using io::loadCamera;
using io::loadDepthImage;
using io::loadQuadrotor;
using io::loadTrack;
using io::parseCamera;
using io::parseMotion;
using io::parseQuadrotor;
using io::parseTrack;
}  // namespace racer::apps
