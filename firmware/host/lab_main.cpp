// msvs-lab: the desk companion. The same command line as msvs (same code), plus what draws.
#include "commands.hpp"
#include "plot.hpp"

int main(int argc, char** argv) {
  msvs::CliExtensions ext;
  ext.program = "msvs-lab";
  ext.lab = true;
  ext.plot_sim = [](const msvs::SimResult& r, const std::string& path) { return msvs::lab::plot_sim(r, path); };
  return msvs::run_cli(argc, argv, ext);
}
