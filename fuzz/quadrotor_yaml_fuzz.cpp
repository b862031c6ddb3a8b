// libFuzzer harness: quadrotor YAML (apps/src/loaders.cpp parseQuadrotor).
#include <cmath>
#include <cstdint>
#include <string>

#include "racer/io/loaders.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const racer::core::QuadrotorParams q =
        racer::apps::parseQuadrotor(racer::apps::YamlField::loadText(text, "quadrotor.yaml"));
    // Accepted parameters must give finite derived quantities.
    if (!std::isfinite(q.thrustToWeight()) || !(q.thrustToWeight() > 1.0)) __builtin_trap();
  } catch (const racer::apps::InputError&) {
  }
  return 0;
}
