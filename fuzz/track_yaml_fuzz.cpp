// libFuzzer harness: track YAML (apps/src/loaders.cpp parseTrack). Bad input must be an
// InputError; anything else escaping, a crash or a sanitizer report is a finding.
#include <cstdint>
#include <string>

#include "racer/io/loaders.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const racer::core::Track track =
        racer::apps::parseTrack(racer::apps::YamlField::loadText(text, "track.yaml"));
    // Exercise the parsed motions at a few times (they must stay finite).
    for (const racer::core::Gate& g : track.gates)
      for (double t : {0.0, 1.0, 100.0})
        if (!g.motion->position(t).allFinite()) __builtin_trap();
  } catch (const racer::apps::InputError&) {
  }
  return 0;
}
