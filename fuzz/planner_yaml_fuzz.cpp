// libFuzzer harness: planner.yaml / a problem's `planner:` overrides
// (apps/src/planner_config.cpp applyPlannerConfig).
#include <cstdint>
#include <string>

#include "racer/io/planner_config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    racer::apps::PlannerConfig config;
    racer::apps::applyPlannerConfig(racer::apps::YamlField::loadText(text, "planner.yaml"),
                                    &config);
    std::string why;
    if (!config.global.isValid(&why) || !config.replanner.racing.isValid(&why)) __builtin_trap();
  } catch (const racer::apps::InputError&) {
  }
  return 0;
}
