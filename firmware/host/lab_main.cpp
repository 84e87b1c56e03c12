// msvs-lab: the desk companion. The same command line as msvs (same code), plus what draws.
#include <CLI/CLI.hpp>

#include "commands.hpp"
#include "fusion_eval.hpp"
#include "plot.hpp"

int main(int argc, char** argv) {
  msvs::CliExtensions ext;
  ext.program = "msvs-lab";
  ext.lab = true;
  ext.plot_sim = [](const msvs::SimResult& r, const std::string& path) { return msvs::lab::plot_sim(r, path); };
  msvs::lab::FusionEvalOptions fe;
  CLI::App* fe_cmd = nullptr;
  ext.add_commands = [&](CLI::App& app) {
    fe_cmd =
        app.add_subcommand("fusion-eval", "Noise kept by each fusion on the test split; gradient encoders vs computed");
    fe_cmd->add_option("--out", fe.out, "Output folder");
    fe_cmd->add_option("--noise-mean", fe.noise_mean);
    fe_cmd->add_option("--noise-var", fe.noise_var);
    fe_cmd->add_option("--seed", fe.seed);
    fe_cmd->add_option("--size", fe.size);
  };
  ext.run_commands = [&](CLI::App& /*app*/) -> int {
    if (fe_cmd != nullptr && *fe_cmd) return msvs::lab::run_fusion_eval(fe);
    return -1;
  };
  return msvs::run_cli(argc, argv, ext);
}
