// The msvs command line: one place that parses options and dispatches to subcommands. msvs-lab
// reuses it (same options) and adds what draws.
#pragma once

#include <functional>
#include <string>

namespace CLI {
class App;
}

namespace msvs {

struct CliExtensions {
  std::string program = "msvs";
  bool lab = false;  // true in msvs-lab: figure options are accepted
  // Hook for msvs-lab to add subcommands (e.g. eval) to the app before parsing.
  std::function<void(CLI::App&)> add_commands;
};

// Returns the process exit code (contract: 0 ok, 1 goal not reached, 2 bad input, 3 runtime fault).
int run_cli(int argc, char** argv, const CliExtensions& ext = {});

}  // namespace msvs
