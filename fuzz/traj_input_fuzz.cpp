// libFuzzer harness: `racer traj INPUT.yaml`, run in process through the CLI: every input ends
// in exit 0 with finite JSON or exit 2 with one "error: " line (fuzz_common.h checkContract).
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string file = racer::fuzz::writeScratch("traj.yaml", data, size);
  const racer::fuzz::CliRun run =
      racer::fuzz::runCli(racer::apps::registerTrajCommand, {"traj", file});
  racer::fuzz::checkContract(run, /*allow_no_result=*/false);
  return 0;
}
