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
  // ViSP's servo from this start (msvs sim's --init: cdMc, m and theta-u degrees); empty: ViSP's own.
  std::string init;
  int max_iters = 400;
  bool servo_only = false;  // no timings: ViSP's servo run alone
};

int run_dvs_bench(const DvsBenchOptions& o);

}  // namespace msvs::bench
