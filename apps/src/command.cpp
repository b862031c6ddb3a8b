#include "racer/apps/command.h"

#include <cmath>
#include <filesystem>
#include <iostream>
#include <new>

#include "racer/io/yaml_field.h"

namespace racer::apps {
namespace {
int g_exit_code = 0;

constexpr int kExitOk = 0;
constexpr int kExitNoResult = 1;
constexpr int kExitBadInput = 2;

void collectNonFinite(nlohmann::json* j, const std::string& pointer,
                      std::vector<std::string>* found) {
  if (j->is_number_float()) {
    if (!std::isfinite(j->get<double>())) {
      *j = nullptr;
      found->push_back(pointer.empty() ? "/" : pointer);
    }
  } else if (j->is_object()) {
    for (auto it = j->begin(); it != j->end(); ++it)
      collectNonFinite(&it.value(), pointer + "/" + it.key(), found);
  } else if (j->is_array()) {
    for (std::size_t i = 0; i < j->size(); ++i)
      collectNonFinite(&(*j)[i], pointer + "/" + std::to_string(i), found);
  }
}

void printError(const std::string& message) {
  std::cerr << "error: " << oneLine(message) << std::endl;
}

}  // namespace

double optionInRange(const std::string& name, double value, double lo, double hi) {
  if (!(std::isfinite(value) && value >= lo && value <= hi))
    throw InputError(name + ": must be in [" + formatNumber(lo) + ", " + formatNumber(hi) +
                     "] (got " + formatNumber(value) + ")");
  return value;
}

int commandExitCode() { return g_exit_code; }
void setCommandExitCode(int code) { g_exit_code = code; }

std::vector<std::string> replaceNonFinite(nlohmann::json* j) {
  std::vector<std::string> found;
  collectNonFinite(j, "", &found);
  return found;
}

void runJsonCommand(const std::function<nlohmann::json()>& body) {
  try {
    nlohmann::json out = body();
    const std::vector<std::string> non_finite = replaceNonFinite(&out);
    if (!non_finite.empty() && out.is_object()) {
      out["non_finite_fields"] = non_finite;
      std::cerr << "warning: " << non_finite.size()
                << " non-finite value(s) reported as null (see non_finite_fields)" << std::endl;
    }
    // Text from input files may not be UTF-8: replace bad bytes instead of throwing.
    std::cout << out.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << std::endl;
    g_exit_code = commandExitCode() == kExitNoResult ? kExitNoResult : kExitOk;
  } catch (const InputError& e) {
    printError(e.what());
    g_exit_code = kExitBadInput;
  } catch (const std::filesystem::filesystem_error& e) {
    // Unusable environment (unwritable --out, a file where a directory is needed).
    printError(e.path1().string() + ": " + e.code().message());
    g_exit_code = kExitBadInput;
  } catch (const std::bad_alloc&) {
    std::cerr << "internal error: out of memory" << std::endl;
    g_exit_code = kExitNoResult;
  } catch (const std::exception& e) {
    std::cerr << "internal error: " << oneLine(e.what()) << std::endl;
    g_exit_code = kExitNoResult;
  }
}

int runCli(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Usage errors are bad input: one line, "racer SUB --help" for the options.
    printError(std::string(e.what()) + " (see racer --help)");
    return kExitBadInput;
  }
  return commandExitCode();
}

}  // namespace racer::apps
