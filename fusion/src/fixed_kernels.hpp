// Row kernels of the fixed-point encoder. One source, compiled once per instruction set
// (fixed_kernels_{scalar,base,avx512}.cpp): the compiler vectorises the channel loops for the
// target, and the AVX-512 build adds VNNI dot products for the 1x1 layers. Integer arithmetic is
// exact and the requantisation is one float multiply + round-half-even with FMA contraction off,
// so every build gives bit-identical results (tests/unit/test_fixed_encoder.cpp checks it).
#pragma once

#include <cstddef>
#include <cstdint>

#include "msvs/fusion/fixed_encoder.hpp"

namespace msvs::fixedk {

struct Ctx {
  const FixedEncoder::Block* blocks = nullptr;
  const std::int8_t* stem = nullptr;         // [9][C][Wd]
  const std::int16_t* stem_pairs = nullptr;  // [3][ceil(3C/2)][Wd][2]: (kx, c) tap pairs for vpdpwssd
  const std::int32_t* stem_b = nullptr;
  const float* stem_m = nullptr;
  const std::int8_t* proj = nullptr;
  float proj_scale = 1, proj_b = 0;
  float s_in = 1, s_a = 1;
  const float* in = nullptr;  // planar C x H x W (raw cube)
  const float* in_mean = nullptr;
  const float* in_scale = nullptr;
  int C = 0, W = 0, H = 0;
  std::int16_t* in_q = nullptr;               // (H+2) x (W+2) x C
  std::int16_t* act[2] = {nullptr, nullptr};  // (H+6) x (W+6) x Wd
  float* out = nullptr;
  std::int64_t ln_eps_q[8] = {};  // per block, in units of sum(dc^2)
  const Probe* probe = nullptr;
};

// Stage 0: quantise input rows; 1: stem rows (-> act[0]); 2+b: block b rows (act[b%2] -> act[(b+1)%2]);
// 2+L: projection rows. Rows [y0, y1).
using RowFn = void (*)(const Ctx& c, int stage, int blocks, int y0, int y1);

RowFn row_fn_scalar(int wd);
RowFn row_fn_base(int wd);
RowFn row_fn_avx512(int wd);  // nullptr when not built

}  // namespace msvs::fixedk
