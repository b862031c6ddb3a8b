// libFuzzer harness: depth image decoding (datasets::decodeDepthImage: PNG / TIFF through
// OpenCV, header size checked before decoding).
#include <opencv2/core/utils/logger.hpp>

#include "fuzz_common.h"
#include "racer/datasets/tum.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool quiet = [] {
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
    return true;
  }();
  (void)quiet;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  cv::Mat raw;
  std::string detail;
  const std::string reason = racer::datasets::decodeDepthImage(bytes, 0, 0, &raw, &detail);
  if (reason.empty() && (raw.empty() || raw.cols > racer::datasets::kMaxDepthImageSide ||
                         raw.rows > racer::datasets::kMaxDepthImageSide))
    __builtin_trap();
  return 0;
}
