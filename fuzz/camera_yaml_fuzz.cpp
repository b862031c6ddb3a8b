// libFuzzer harness: camera YAML (apps/src/loaders.cpp parseCamera).
#include <cmath>
#include <cstdint>
#include <string>

#include "racer/io/loaders.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const racer::core::PinholeCamera c =
        racer::apps::parseCamera(racer::apps::YamlField::loadText(text, "camera.yaml"));
    // Accepted cameras: finite field of view, a proper rotation, finite unit conversion.
    if (!std::isfinite(c.horizontalFov()) || !(c.body_T_camera.linear().determinant() > 0.0) ||
        !std::isfinite(65535.0 / c.depth_scale))
      __builtin_trap();
  } catch (const racer::apps::InputError&) {
  }
  return 0;
}
