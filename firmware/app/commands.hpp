// The msvs command line: one place that parses options and dispatches to subcommands. msvs-lab
// reuses it (same options) and adds what draws.
#pragma once

#include <functional>
#include <string>

#include "encoder_bench.hpp"
#include "msvs/hal/status.hpp"
#include "sim_runner.hpp"

namespace CLI {
class App;
class Option;
}  // namespace CLI

namespace msvs {

// Parsed `sim` options (strings parsed after CLI11 so errors name the option).
struct SimCli {
  SimOptions options;
  std::string init, size, json, csv, plot, record;
  int progress_every = 10;
  CLI::Option* fusion_opt = nullptr;
  bool quiet = false;
};

struct CliExtensions {
  std::string program = "msvs";
  bool lab = false;  // true in msvs-lab: figure options are accepted
  // Hook for msvs-lab to add subcommands (e.g. eval) to the app before parsing.
  std::function<void(CLI::App&)> add_commands;
  // Runs an added subcommand; returns its exit code, or -1 when none of them was given.
  std::function<int(CLI::App&)> run_commands;
  // Draws the convergence figure (msvs-lab); empty in msvs, which answers --plot with exit code 2.
  std::function<Status(const SimResult&, const std::string&)> plot_sim;
  // LibTorch timing for `bench encoder` (msvs-bench); empty in msvs (libtorch_ms is null).
  TorchEncoderTimer torch_encoder;
};

// Returns the process exit code (contract: 0 ok, 1 goal not reached, 2 bad input, 3 runtime fault).
int run_cli(int argc, char** argv, const CliExtensions& ext = {});
int cmd_sim(const SimCli& c, const CliExtensions& ext);

}  // namespace msvs
