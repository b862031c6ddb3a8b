// libFuzzer harness: `racer plan PROBLEM.yaml` in process. The input is written as
// SCRATCH/problems/problem.yaml next to links to the repository's config/tracks and
// config/quadrotors, so the seed problems (which name ../tracks/..., ../quadrotors/...) resolve.
// Exit 1 ("no usable plan") is allowed; other codes, bad messages and NaN in JSON are findings.
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace fs = std::filesystem;
  static const bool linked = [] {
    for (const char* sub : {"tracks", "quadrotors", "cameras"}) {
      std::error_code ec;
      fs::create_directory_symlink(fs::path(RACER_CONFIG_DIR) / sub,
                                   racer::fuzz::scratchDir() / sub, ec);
    }
    return true;
  }();
  (void)linked;
  const std::string file = racer::fuzz::writeScratch("problems/problem.yaml", data, size);
  const racer::fuzz::CliRun run = racer::fuzz::runCli(
      racer::apps::registerPlanCommand, {"plan", file, "--config-dir", RACER_CONFIG_DIR});
  racer::fuzz::checkContract(run, /*allow_no_result=*/true);
  return 0;
}
