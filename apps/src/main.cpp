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
  racer::apps::registerFlyCommand(app);
  racer::apps::registerSitlCommand(app);
  return racer::apps::runCli(app, argc, argv);
}
