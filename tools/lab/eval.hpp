// `msvs-lab eval [--quick] --out DIR`: the experiment a reviewer reruns. Reproduces the paper's
// comparison (four scene families, Pixel Selection vs learned fusion, plus mean and PCA, clean and
// with the paper's noise, from its disturbance: 0.4 m along the optical axis with a rotation), then
// goes past it (convergence-domain sweep, noise sweep, the ViSP scenario beside ViSP itself), and
// writes DIR/results.json, DIR/report.md and the figures. Every number in the report comes from
// this run; the paper's own numbers are quoted as such.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace msvs::lab {

struct EvalOptions {
  std::string out = "eval";
  bool quick = false;  // reduced: 128 px, one rotation, short sweeps (the default tests run it)
  std::uint64_t seed = 1;
  int threads = 2;
  int size = 0;        // reproduction image size; 0: 512 (the TOUCAN's band size), quick 128
  int sweep_size = 0;  // domain and noise sweeps (hundreds of runs); 0: 128
  // The sections to run (kSections' names); empty: all. The report covers the sections run.
  std::vector<std::string> sections;
  // Simulations run `jobs` at a time (each with `threads` fusion workers): the runs are independent,
  // and their results do not depend on the order.
  int jobs = 1;
  bool quiet = false;  // no line per run
  // The illumination section's noise models (clean, paper, sensor); empty: the plan's.
  std::vector<std::string> illum_noises;
};

// The evaluation's sections, in the order they run.
inline constexpr const char* kSections[] = {"reproduction", "timing", "domain", "noise", "visp", "illumination"};

// An unknown section or illumination noise model, or jobs < 1: the message names it; empty if valid.
std::string check_options(const EvalOptions& o);

int run_eval(const EvalOptions& o);

}  // namespace msvs::lab
