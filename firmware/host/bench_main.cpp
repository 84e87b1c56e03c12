// msvs-bench: host-only benchmarks over the same libraries as msvs (contract.md).
#include <CLI/CLI.hpp>

#include "dvs_bench.hpp"

int main(int argc, char** argv) {
  CLI::App app{"msvs-bench: side-by-side benchmarks (host only)", "msvs-bench"};
  app.require_subcommand(1, 1);
  msvs::bench::DvsBenchOptions d;
  auto* dvs = app.add_subcommand("dvs", "One DVS iteration (features + law): msvs vs ViSP, and ViSP's own servo run");
  dvs->add_option("--reps", d.reps, "Repetitions per timing (median)");
  dvs->add_option("--json", d.json, "Write the numbers as JSON");
  dvs->add_option("--klimt", d.klimt, "Klimt.pgm (default: Debian's visp-images-data)");
  CLI11_PARSE(app, argc, argv);
  if (*dvs) return msvs::bench::run_dvs_bench(d);
  return 2;
}
