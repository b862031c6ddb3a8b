#include "racer/apps/command.h"

#include <iostream>

#include "racer/apps/yaml_field.h"

namespace racer::apps {
namespace {
int g_exit_code = 0;
}

int commandExitCode() { return g_exit_code; }
void setCommandExitCode(int code) { g_exit_code = code; }

void runJsonCommand(const std::function<nlohmann::json()>& body) {
  try {
    const nlohmann::json out = body();
    std::cout << out.dump(2) << std::endl;
    g_exit_code = 0;
  } catch (const InputError& e) {
    std::cerr << "error: " << e.what() << std::endl;
    g_exit_code = 2;
  } catch (const std::exception& e) {
    std::cerr << "internal error: " << e.what() << std::endl;
    g_exit_code = 1;
  }
}

}  // namespace racer::apps
