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
  const std::int8_t* stem = nullptr;  // [9][C][Wd]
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
  // Planar layout (the AVX-512 kernels for W = 16, see planar_row_stride): buf[s] holds stage s's
  // output (0: stem, 1 + b: block b) as Wd planes of ring_rows rows x rs int16 (row y in slot
  // y % ring_rows), in_pairs the quantised input as ceil(C/2) such planes of int32 (two bands per
  // lane); rows outside the image read zero_row (2 rs int16 of zeros).
  int rs = 0, ring_rows = 0;
  std::int16_t* buf[9] = {};
  std::int32_t* in_pairs = nullptr;
  const std::int16_t* zero_row = nullptr;
  const std::int32_t* stem_pw = nullptr;  // [ky][kx][ceil(C/2)][Wd]: band pairs for vpdpwssd
};

// Planar rows: pixel x of a row at index kPlanarOff + x. The zero halo (3 px for the blocks, 1 px for
// the stem input) lies left of kPlanarOff and right of W; the strips of 32 pixels may read up to
// 36 past the last strip's start, hence the slack.
constexpr int kPlanarOff = 32;
inline int planar_row_stride(int w) { return (w + 31) / 32 * 32 + 64; }

// Stage 0: quantise input rows; 1: stem rows (-> act[0]); 2+b: block b rows (act[b%2] -> act[(b+1)%2]);
// 2+L: projection rows. Rows [y0, y1).
using RowFn = void (*)(const Ctx& c, int stage, int blocks, int y0, int y1);

RowFn row_fn_scalar(int wd);
RowFn row_fn_base(int wd);
RowFn row_fn_avx512(int wd);  // nullptr when not built
// Every stage for output rows [y0, y1) in one pass over ring buffers (planar kernels only).
using BandFn = void (*)(const Ctx& c, int blocks, int y0, int y1);
BandFn band_fn_avx512(int wd);  // the planar kernels for this width; nullptr when not built or none
// The banded schedule: rows of each stage per step, and the ring rows per stage (a block reads
// kBandStep + 6 rows of its producer's ring).
constexpr int kBandStep = 3;
// Band pairs the planar stem takes (16 bands; the TOUCAN has 10).
constexpr int kPlanarMaxPairs = 8;
constexpr int kRingRows = 12;

}  // namespace msvs::fixedk
