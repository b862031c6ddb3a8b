#pragma once
// Shared plumbing of `racer` subcommands: one JSON object on stdout, logs on stderr, and one
// exit-code contract for every subcommand:
//   0  success;
//   1  valid input but no result (the JSON says why), or an internal failure;
//   2  bad input or unusable environment (unreadable, unwritable, not a regular file, out of
//      range, non-finite, a command-line usage error): one line on stderr starting "error: "
//      and naming the file or option and the field.
// Never another code; the JSON never holds NaN or Inf (non-finite numbers become null and are
// listed under "non_finite_fields") and is always valid UTF-8.

#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace racer::apps {

/// Runs `body`, prints its JSON result on stdout and records the exit code: 0 on success,
/// 2 for InputError and std::filesystem errors (message on stderr, one line), 1 for any other
/// failure.
void runJsonCommand(const std::function<nlohmann::json()>& body);
/// Parses the command line and runs the chosen subcommand; returns the process exit code.
/// Usage errors are exit 2 with one line "error: <option>: <reason>".
int runCli(CLI::App& app, int argc, char** argv);
/// Replaces every NaN / Inf number in `j` by null and returns the JSON pointers of those
/// values (a defence in depth: commands are expected to report non-finite results themselves).
std::vector<std::string> replaceNonFinite(nlohmann::json* j);
/// `value` of the numeric command-line option `name` when it is finite and in [lo, hi];
/// otherwise InputError "<name>: must be in [lo, hi] (got <value>)".
double optionInRange(const std::string& name, double value, double lo, double hi);
/// Exit code of the last command run (0 when none ran).
int commandExitCode();
void setCommandExitCode(int code);

// Each subcommand registers itself on the top-level app (defined in cmd_<name>.cpp).
void registerTrajCommand(CLI::App& app);
void registerPlanCommand(CLI::App& app);
void registerDetectCommand(CLI::App& app);
void registerSimulateCommand(CLI::App& app);
void registerExperimentCommand(CLI::App& app);
void registerRecordCommand(CLI::App& app);
void registerReplayCommand(CLI::App& app);
void registerLiveCommand(CLI::App& app);
void registerFlyCommand(CLI::App& app);
void registerSitlCommand(CLI::App& app);

}  // namespace racer::apps
