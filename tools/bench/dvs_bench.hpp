// Side-by-side timing of one DVS iteration (features + law, rendering excluded): msvs against
// ViSP 3.5's vpFeatureLuminance + LM law when libvisp-dev is installed, and a full ViSP servo run
// on its own Klimt example for its iteration count. Host-only (msvs-bench).
#pragma once

#include <string>

namespace msvs::bench {

struct DvsBenchOptions {
  int reps = 0;  // 0: automatic
  std::string json;
  std::string klimt;  // Klimt.pgm path
};

int run_dvs_bench(const DvsBenchOptions& o);

}  // namespace msvs::bench
