#pragma once
// Shared helpers of the libFuzzer harnesses (fuzz/*_fuzz.cpp): a private scratch directory for
// inputs that the code under test reads from files, and an in-process run of a `racer`
// subcommand that checks the exit-code contract of apps/include/racer/apps/command.h.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "racer/apps/command.h"

namespace racer::fuzz {

/// Per-process scratch directory (removed by the OS tmp cleaner; fuzzing processes are short).
inline const std::filesystem::path& scratchDir() {
  static const std::filesystem::path dir = [] {
    const char* base = std::getenv("TMPDIR");
    std::filesystem::path p =
        std::filesystem::path(base ? base : "/tmp") / ("racer_fuzz_" + std::to_string(::getpid()));
    std::filesystem::create_directories(p);
    return p;
  }();
  return dir;
}

inline std::string writeScratch(const std::string& name, const std::uint8_t* data,
                                std::size_t size) {
  const std::filesystem::path path = scratchDir() / name;
  std::filesystem::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path.string();
}

struct CliRun {
  int code = 0;
  std::string out, err;
};

/// Runs `racer <args>` in process with stdout / stderr captured.
template <typename Register>
CliRun runCli(Register register_command, const std::vector<std::string>& args) {
  CLI::App app{"racer"};
  app.require_subcommand(1);
  register_command(app);
  std::vector<std::string> argv_storage = {"racer"};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_storage) argv.push_back(a.data());
  std::ostringstream out, err;
  std::streambuf* old_out = std::cout.rdbuf(out.rdbuf());
  std::streambuf* old_err = std::cerr.rdbuf(err.rdbuf());
  apps::setCommandExitCode(0);
  CliRun run;
  run.code = apps::runCli(app, static_cast<int>(argv.size()), argv.data());
  std::cout.rdbuf(old_out);
  std::cerr.rdbuf(old_err);
  run.out = out.str();
  run.err = err.str();
  return run;
}

/// Aborts (a libFuzzer finding) when a run breaks the contract: exit codes other than 0 and 2
/// (1 is "no result" or an internal error; the harnesses call this only for commands that have
/// no "no result" case), a bad-input message that is not one "error: " line, or non-finite
/// numbers in the JSON.
inline void checkContract(const CliRun& run, bool allow_no_result) {
  auto die = [&](const char* what) {
    std::fprintf(stderr, "contract violation: %s\nexit %d\nstderr: %s\nstdout: %.2000s\n", what,
                 run.code, run.err.c_str(), run.out.c_str());
    std::abort();
  };
  if (run.code != 0 && run.code != 2 && !(allow_no_result && run.code == 1))
    die("exit code not in the contract");
  if (run.code == 2) {
    if (run.err.rfind("error: ", 0) != 0) die("exit 2 without an 'error: ' line");
    if (run.err.find('\n') + 1 != run.err.size()) die("exit 2 message is not one line");
  }
  if (run.code == 0 && run.out.find("non_finite_fields") != std::string::npos)
    die("non-finite values in the JSON");
}

}  // namespace racer::fuzz
