#pragma once
// Shared plumbing of `racer` subcommands: one JSON object on stdout, logs on stderr, exit code 0
// on success, 2 on bad input (one line naming the file and the field).

#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>

namespace racer::apps {

/// Runs `body`, prints its JSON result on stdout and records the exit code: 0 on success,
/// 2 for InputError (message on stderr, one line), 1 for any other failure.
void runJsonCommand(const std::function<nlohmann::json()>& body);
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

}  // namespace racer::apps
