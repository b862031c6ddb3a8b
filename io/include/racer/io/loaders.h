#pragma once
// File loaders (YAML, docs/ARCHITECTURE.md formats) for tracks, quadrotors and cameras. They
// validate every field and throw InputError naming the file and the field.

#include <string>

#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/track.h"
#include "racer/io/yaml_field.h"

namespace racer::io {

core::Track loadTrack(const std::string& file);
core::QuadrotorParams loadQuadrotor(const std::string& file);
core::PinholeCamera loadCamera(const std::string& file);

/// Parsers for a node already inside a file (used by the file loaders and by problem files).
core::Track parseTrack(const YamlField& root);
core::QuadrotorParams parseQuadrotor(const YamlField& root);
core::PinholeCamera parseCamera(const YamlField& root);
/// `motion` map of docs/ARCHITECTURE.md about `center`; an absent node gives StaticMotion.
core::TimeFunctionPtr parseMotion(const std::optional<YamlField>& motion,
                                  const Eigen::Vector3d& center);

/// Resolves `path` relative to the directory of the file that names it (absolute paths kept).
std::string resolveRelative(const YamlField& referrer, const std::string& path);

}  // namespace racer::io

// The CLI (racer::apps) uses these names as its own.
namespace racer::apps {
using io::loadCamera;
using io::loadQuadrotor;
using io::loadTrack;
using io::parseCamera;
using io::parseMotion;
using io::parseQuadrotor;
using io::parseTrack;
using io::resolveRelative;
}  // namespace racer::apps
