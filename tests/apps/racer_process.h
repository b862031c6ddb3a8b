#pragma once
// Runs the `racer` binary (path from CMake) as a child process for CLI tests.

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>

namespace racer::testing {

struct CommandRun {
  int exit_code = -1;
  std::string out;  ///< stdout
  std::string err;  ///< stderr
};

/// Runs `racer ARGS` and captures stdout, stderr and the exit code; with hang_guard_s > 0 the
/// run is killed after that many seconds (`timeout`, exit code 124).
inline CommandRun runRacer(const std::string& args, int hang_guard_s = 0) {
  // Unique per process and call: ctest runs test cases as parallel processes.
  static int calls = 0;
  const std::string err_file = ::testing::TempDir() + "/racer_cli_stderr_" +
                               std::to_string(getpid()) + "_" + std::to_string(calls++) + ".txt";
  const std::string guard =
      hang_guard_s > 0 ? "timeout " + std::to_string(hang_guard_s) + " " : std::string();
  const std::string cmd = guard + std::string(RACER_BINARY) + " " + args + " 2>" + err_file;
  CommandRun run;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return run;
  std::array<char, 4096> buffer;
  while (fgets(buffer.data(), buffer.size(), pipe)) run.out += buffer.data();
  const int status = pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream err(err_file);
  run.err.assign(std::istreambuf_iterator<char>(err), {});
  return run;
}

/// Writes `text` to a file in the test's temporary directory and returns its path.
inline std::string writeTempFile(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + std::to_string(getpid()) + "_" + name;
  std::ofstream(path) << text;
  return path;
}

}  // namespace racer::testing
