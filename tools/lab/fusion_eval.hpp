// msvs-lab fusion-eval: how much noise each fusion keeps (PSNR of fused(noisy) against fused(clean))
// on the test split, the gradient encoders against computed gradients, and per-frame times.
#pragma once

#include <string>

namespace CLI {
class App;
}

namespace msvs::lab {

struct FusionEvalOptions {
  std::string weights;  // lb's weights file (default: the embedded model)
  std::string out = "fusion-eval";
  double noise_mean = 0.05;
  double noise_var = 0.02;
  std::uint64_t seed = 7;
  int size = 512;
};

int run_fusion_eval(const FusionEvalOptions& o);

}  // namespace msvs::lab
