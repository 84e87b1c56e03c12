// Fused float kernels of the encoder for AVX-512 (chosen at run time; W = 16: one pixel's channels
// per zmm). Per output row of a block: depthwise 7x7 -> LayerNorm -> 1x1 -> GELU -> 1x1 -> layer
// scale -> residual, pixel by pixel, the 4W hidden vector in four registers. No Eigen here: Eigen's
// templates compiled for AVX-512 in one file and AVX2 in another would be one ODR-merged symbol.
#pragma once

#include <cstdint>
#include <vector>

#include "msvs/fusion/fixed_encoder.hpp"
#include "msvs/hal/parallel.hpp"

namespace msvs::floatk {

struct BlockW {
  const float *dw, *dw_b, *ln_w, *ln_b, *pw1_t, *pw1_b, *pw2_t, *pw2_b, *gamma;  // layouts of FloatEncoder
};

struct Net {
  int C = 0;
  const float* in_mean = nullptr;
  const float* in_scale = nullptr;
  const float* stem = nullptr;  // [ky][kx][c][16]
  const float* stem_b = nullptr;
  std::vector<BlockW> blocks;
  const float* proj = nullptr;
  float proj_b = 0;
  float ln_eps = 1e-6F;
};

struct Scratch {
  std::vector<float> inp, act_a, act_b;  // padded: (H+2)(W+2)C and (H+6)(W+6)16
  int w = 0, h = 0;
};

// Whether this build and CPU run the AVX-512 float path.
bool avx512_available();
// Raw encoder output into out (W x H). Returns false when the path is not available.
bool run_avx512_w16(const Net& net, const float* in, int W, int H, float* out, Scratch& s, ParallelFor* pool,
                    const StageHook& hook = {});

}  // namespace msvs::floatk
