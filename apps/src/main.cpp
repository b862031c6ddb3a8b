// racer: perception-to-plan pipeline for drone racing. Thin entry point: subcommands live in
// racer::apps.
#include "racer/apps/command.h"

int main(int argc, char** argv) {
  CLI::App app{"racer: depth perception, moving-gate tracking, time-uniform MINCO planning"};
  app.require_subcommand(1);
  racer::apps::registerTrajCommand(app);
  racer::apps::registerPlanCommand(app);
  racer::apps::registerExperimentCommand(app);
  racer::apps::registerDetectCommand(app);
  racer::apps::registerSimulateCommand(app);
  racer::apps::registerRecordCommand(app);
  racer::apps::registerReplayCommand(app);
  racer::apps::registerLiveCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // usage errors are bad input
  }
  return racer::apps::commandExitCode();
}
