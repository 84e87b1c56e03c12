// Row kernels of the fixed-point encoder. The channels-last ones: one source (fixed_kernels.inc),
// compiled once per instruction set (fixed_kernels_{scalar,base,avx512}.cpp): the compiler
// vectorises the channel loops for the target, and the AVX-512 build adds VNNI dot products for the
// 1x1 layers. The planar ones for W = 16 (pixels in the lanes, the banded schedule below):
// hand-written per ISA (fixed_kernels_{avx512,avx2,avxvnni,neon}.cpp). Integer arithmetic is
// exact and the requantisation is one float multiply + round-half-even with FMA contraction off,
// so every build gives bit-identical results (tests/unit/fusion/test_fixed_encoder.cpp checks it).
#pragma once

#include <algorithm>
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
  const StageHook* band_hook = nullptr;   // the banded schedule brackets each stage call with it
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
RowFn row_fn_avx512(int wd);   // nullptr when not built
RowFn row_fn_avx2(int wd);     // the planar AVX2 kernels: W = 16 only, else nullptr (and off x86-64)
RowFn row_fn_avxvnni(int wd);  // the same with AVX-VNNI dot products (nullptr when not built)
RowFn row_fn_neon(int wd);     // the planar NEON + dot-product kernels: W = 16 on such a CPU, else nullptr
// Every stage for output rows [y0, y1) in one pass over ring buffers (planar kernels only).
using BandFn = void (*)(const Ctx& c, int blocks, int y0, int y1);
BandFn band_fn_avx512(int wd);  // the planar kernels for this width; nullptr when not built or none
BandFn band_fn_avx2(int wd);
BandFn band_fn_avxvnni(int wd);
BandFn band_fn_neon(int wd);
// The banded schedule: rows of each stage per step, and the ring rows per stage (a block reads
// kBandStep + 6 rows of its producer's ring).
constexpr int kBandStep = 3;
// Band pairs the planar stem takes (16 bands; the TOUCAN has 10).
constexpr int kPlanarMaxPairs = 8;
// Exactly the S + 6 rows a block reads: within a step every stage runs after its producer, so the
// producer's next write (the next step) replaces the 3 rows its consumer has just read for the last
// time (8 rows fail the bit-exact tests). 9 rather than 12 keeps a band's rings (5 stage outputs x
// 16 planes x 9 rows x 1152 B + the input pairs, 0.93 MB) inside the 1 MB L2 of a Zen 5 core.
constexpr int kRingRows = 9;

// (static: each kernel file compiles these for its own instruction set, so no copy built with
// AVX-512 may stand in for another at link time.)
// Row y of plane ch of stage output s (0: stem, 1 + b: block b), or of band pair cp of the
// quantised input (planar layout): rows outside the image are the shared zero row (the vertical
// halo), the rest live in a ring of ring_rows (all rows in the stage-by-stage order, kRingRows in
// the banded one).
static inline const std::int16_t* planar_row(const Ctx& c, int s, int ch, int y) {
  if (y < 0 || y >= c.H) return c.zero_row + kPlanarOff;
  return c.buf[s] +
         (static_cast<std::size_t>(ch) * static_cast<std::size_t>(c.ring_rows) +
          static_cast<std::size_t>(static_cast<unsigned>(y) % static_cast<unsigned>(c.ring_rows))) *
             static_cast<std::size_t>(c.rs) +
         kPlanarOff;
}
static inline std::int16_t* planar_row_w(const Ctx& c, int s, int ch, int y) {
  return const_cast<std::int16_t*>(planar_row(c, s, ch, y));
}
static inline const std::int32_t* planar_in_row(const Ctx& c, int cp, int y) {
  if (y < 0 || y >= c.H) return reinterpret_cast<const std::int32_t*>(c.zero_row) + kPlanarOff;
  return c.in_pairs +
         (static_cast<std::size_t>(cp) * static_cast<std::size_t>(c.ring_rows) +
          static_cast<std::size_t>(static_cast<unsigned>(y) % static_cast<unsigned>(c.ring_rows))) *
             static_cast<std::size_t>(c.rs) +
         kPlanarOff;
}
static inline std::int32_t* planar_in_row_w(const Ctx& c, int cp, int y) {
  return const_cast<std::int32_t*>(planar_in_row(c, cp, y));
}

// The planar kernels of one instruction set: K::quantise, K::stem, K::block(c, b, y0, y1) and
// K::project(c, which, y0, y1) over rows [y0, y1).
template <class K>
void planar_rows(const Ctx& c, int stage, int blocks, int y0, int y1) {
  if (stage == 0) {
    K::quantise(c, y0, y1);
  } else if (stage == 1) {
    K::stem(c, y0, y1);
  } else if (stage < 2 + blocks) {
    K::block(c, stage - 2, y0, y1);
  } else {
    K::project(c, blocks, y0, y1);
  }
}

// One ConvNeXt block over rows [y0, y1), shared by the planar kernel sets: passes of up to
// kBandStep output rows with the row pointers taken once per pass ([k][r]: input rows y - 3 ..
// y + S + 2 of channel k, each at the strip start - 3), strips of K::kStrip pixels. Per strip, the
// depthwise of every channel for all the pass's rows (K::dw<R>: each input row it loads feeds the R
// output rows it is a tap row of), then LayerNorm -> MLP -> residual per row (K::tail).
// K::prefetch(rk, n) may fetch the pass's n new input rows ahead.
template <class K>
void planar_block(const Ctx& c, int b, int y0, int y1) {
  constexpr int S = kBandStep;
  static_assert(S == 3, "the dw dispatch below covers passes of 1 to 3 rows");
  const FixedEncoder::Block& B = c.blocks[b];
  for (int y = y0; y < y1; y += S) {
    const int n = std::min(S, y1 - y);
    const std::int16_t* rows[16][S + 6];
    const std::int16_t* rin[S][16];
    std::int16_t* out[S][16];
    for (int k = 0; k < 16; ++k) {
      for (int r = 0; r < S + 6; ++r) rows[k][r] = planar_row(c, b, k, y - 3 + r) - 3;
      for (int j = 0; j < n; ++j) {
        rin[j][k] = rows[k][3 + j] + 3;
        out[j][k] = planar_row_w(c, b + 1, k, y + j);
      }
    }
    for (int x0 = 0; x0 < c.W; x0 += K::kStrip) {
      typename K::Acc da[S][16], db[S][16];
      for (int k = 0; k < 16; ++k) {
        const std::int16_t* rk[S + 6];
        for (int r = 0; r < S + 6; ++r) rk[r] = rows[k][r] + x0;
        K::prefetch(rk, n);
        if (n == 3)
          K::template dw<3>(B, k, rk, da, db);
        else if (n == 2)
          K::template dw<2>(B, k, rk, da, db);
        else
          K::template dw<1>(B, k, rk, da, db);
      }
      for (int j = 0; j < n; ++j) K::tail(c, b, da[j], db[j], rin[j], out[j], x0);
    }
  }
}

// Every stage over the output rows [y0, y1) in one pass, S = kBandStep rows of each stage per step
// (the blocks' depthwise shares its loads between S rows): quantise rows [i, i+S), stem
// [i-1, i-1+S), block b [i-4-3b, i-4-3b+S), projection with the last block. Each stage lags its
// producer by its halo, so its input rows are the last S + 6 the producer wrote (block b reads rows
// i-7-3b .. i-2-3b+S), which the rings of kRingRows hold, in L1/L2; a band recomputes the 3L+1 rows
// of halo its neighbours also compute (on its own buffers), so bands need no synchronisation.
template <class K>
void planar_band(const Ctx& c, int blocks, int y0, int y1) {
  constexpr int S = kBandStep;
  static_assert(kRingRows >= S + 6, "a block reads S + 6 rows of its producer's ring");
  const int L = blocks;
  // Rows [a, a+S) of a stage whose output is needed over [y0 - ext, y1 + ext), clipped to the image.
  auto run = [&](int a, int ext, auto&& f) {
    const int lo = std::max({a, 0, y0 - ext}), hi = std::min({a + S, c.H, y1 + ext});
    if (lo < hi) f(lo, hi);
  };
  auto timed = [&](int stage, auto&& f) {
    if (c.band_hook == nullptr) return f();
    (*c.band_hook)(stage, true);
    f();
    (*c.band_hook)(stage, false);
  };
  for (int i = y0 - 3 * L - 1; i < y1 + 3 * L + 1; i += S) {
    run(i, 3 * L + 1, [&](int a, int e) { timed(0, [&] { K::quantise(c, a, e); }); });
    run(i - 1, 3 * L, [&](int a, int e) { timed(1, [&] { K::stem(c, a, e); }); });
    for (int b = 0; b < L; ++b)
      run(i - 4 - 3 * b, 3 * (L - 1 - b), [&](int a, int e) {
        timed(2 + b, [&] { K::block(c, b, a, e); });
        if (b == L - 1) timed(2 + L, [&] { K::project(c, L, a, e); });
      });
  }
}

}  // namespace msvs::fixedk
