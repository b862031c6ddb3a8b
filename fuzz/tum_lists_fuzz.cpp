// libFuzzer harness: TUM lists (datasets/src/tum.cpp): the input is used as depth.txt and as
// groundtruth.txt of a scratch dataset whose depth/ links to datasets/sample/depth, so listed
// sample frames are decoded too (at most kMaxFrames per input).
#include <cmath>

#include "fuzz_common.h"
#include "racer/datasets/tum.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace fs = std::filesystem;
  using namespace racer::datasets;
  constexpr int kMaxFrames = 2;
  static const bool linked = [] {
    std::error_code ec;
    fs::create_directory_symlink(fs::path(RACER_SAMPLE_DATASET_DIR) / "depth",
                                 racer::fuzz::scratchDir() / "depth", ec);
    return true;
  }();
  (void)linked;
  racer::fuzz::writeScratch(TumLayout::kDepthList, data, size);
  const std::string gt = racer::fuzz::writeScratch(TumLayout::kGroundTruth, data, size);
  try {
    TumDepthSource source(racer::fuzz::scratchDir().string(), racer::core::PinholeCamera{});
    DepthImage image;
    for (int i = 0; i < kMaxFrames && source.next(&image); ++i)
      if (!std::isfinite(image.t)) __builtin_trap();
    for (const std::string& e : source.skipped().examples())
      if (!isValidUtf8(e)) __builtin_trap();  // skip details go into JSON
  } catch (const DatasetError&) {
  }
  try {
    SkipLog skips;
    const PoseHistory poses = readTumGroundTruth(gt, &skips);
    for (const StampedPose& p : poses.poses())
      if (!std::isfinite(p.t) || !p.world_T_body.matrix().allFinite()) __builtin_trap();
    for (const std::string& e : skips.examples())
      if (!isValidUtf8(e)) __builtin_trap();
  } catch (const DatasetError&) {
  }
  return 0;
}
