// Fixed-point engine for the encoder (integer arithmetic end to end between the quantised input and
// the float output; docs/inference.md gives the scheme and its sources):
//
//   input x (normalised)   -> int16, scale s_in (calibrated)
//   stem 3x3               int16 x int8 (per-output-channel symmetric) -> int32 -> requant -> int16 residual (s_a)
//   per block:
//     depthwise 7x7        int16 x int8 per channel -> int32 -> requant per channel -> int16 (s_d, calibrated)
//     LayerNorm            mean and variance exact in int32/int64, then the requantisation rule
//                          with the per-pixel multiplier 127/sqrt(v) (fp32); output int8 at the
//                          static scale sqrt(C)/127
//                          (|y| <= sqrt(C) for a normalised vector); gamma/beta folded into pw1
//     pw1 1x1 (W -> 4W)    int8 x int8 -> int32 -> requant -> int8 GELU index (s_g, calibrated)
//     GELU                 256-entry LUT int8 -> uint8 (s_h, zero point z_h): exact to the rounding
//     pw2 1x1 (4W -> W)    uint8 x int8 -> int32 (z_h folded into the bias; layer scale folded into
//                          the weights) -> requant -> saturating add to the int16 residual
//   projection 1x1         int16 x int8 -> int32 -> float (the fused image)
//
// Requantisation rule (one rule, every kernel bit-exact to it): q = sat(round_half_even(float(acc) * M))
// with M a float multiplier, no FMA contraction (XNNPACK's fp32 rule; maps to cvtdq2ps/mulps/cvtps2dq
// and NEON vcvtnq_s32_f32). Accumulators cannot overflow int32 at these sizes (checked in load()).
// Error budget: see README "Fixed-point encoder" (per-stage SQNR printed by msvs-lab quant-report).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "msvs/fusion/weights.hpp"
#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/parallel.hpp"
#include "msvs/hal/status.hpp"

namespace msvs::fixedk {
struct Ctx;  // the kernels' context (fusion/src/fixed_kernels.hpp)
using RowFn = void (*)(const Ctx& c, int stage, int blocks, int y0, int y1);
}  // namespace msvs::fixedk

namespace msvs {

// Stage indices shared by the float and fixed engines' probes and the calibration tensor.
// Calibration ("quant.absmax"): [0] input, [1] residual stream (stem and every block output),
// [2 + 2b] depthwise output of block b, [3 + 2b] pw1 output (GELU input) of block b.
// Probe stages: 0 input, 1 stem, then per block 2+4b dw, 3+4b LN out, 4+4b GELU in, 5+4b block out.
inline int probe_stage_count(int blocks) { return 2 + 4 * blocks; }
std::string probe_stage_name(int stage);

// Called with `npix` pixels of `per_pixel` channels, channels-last, starting at pixel `first`.
struct Probe {
  void (*fn)(void* ctx, int stage, std::size_t first, const float* data, int per_pixel, std::size_t npix) = nullptr;
  void* ctx = nullptr;
  [[nodiscard]] bool on() const { return fn != nullptr; }
};

// Called at the start and end of each stage (0 input, 1 stem, 2..1+L blocks, 2+L projection) so a
// caller that owns a clock can time the kernels alone (fusion/ itself never reads a clock).
struct StageHook {
  void (*fn)(void* ctx, int stage, bool begin) = nullptr;
  void* ctx = nullptr;
  void operator()(int stage, bool begin) const {
    if (fn != nullptr) fn(ctx, stage, begin);
  }
};

// x86-64 levels rank kAvx2 < kAvxVnni (AVX2 + the VEX-encoded VNNI dot products) < kAvx512.
enum class SimdLevel { kScalar = 0, kAvx2 = 1, kAvx512 = 2, kNeon = 3, kAvxVnni = 4 };
const char* to_string(SimdLevel s);
// The best level this CPU runs (CPU feature query, not I/O).
SimdLevel best_simd_level();

class FixedEncoder {
 public:
  // Needs "quant.absmax" in the weights (msvs-lab calibrate writes it).
  Status load(const EncoderWeights& w);
  // Raw encoder output I_Z, as FloatEncoder::run.
  Status run(const float* in, int channels, int width, int height, Image& out);
  Status run(const Cube& cube, Image& out) { return run(cube.data(), cube.bands(), cube.width(), cube.height(), out); }
  void set_parallel(ParallelFor* pool) { pool_ = pool; }
  // Kernel level (clamped to what the CPU and the build offer); kScalar is the reference.
  void set_level(SimdLevel l);
  [[nodiscard]] SimdLevel level() const { return level_; }
  // Dequantised stage outputs (single-threaded runs only).
  void set_probe(const Probe& p) { probe_ = p; }
  // A hook switches the planar kernels to the stage-by-stage order (whole planes, each stage once:
  // a kernel alone, its input streamed from memory) unless in_bands: then the banded schedule stays
  // and the hook brackets each stage's rows of every band step (a kernel in the production schedule,
  // its input in the rings; ~170 calls per stage and frame at 512 rows), in one band on the calling
  // thread so the hook is never called concurrently.
  void set_stage_hook(const StageHook& h, bool in_bands = false) {
    hook_ = h;
    hook_in_bands_ = in_bands;
  }
  [[nodiscard]] const EncoderWeights& weights() const { return w_; }

  struct Block {
    std::vector<std::int8_t> dw;          // [49][Wd]
    std::vector<std::int32_t> dw_pairs;   // [Wd][7][4]: (w[ky][2p], w[ky][2p+1] or 0) as int16 pairs
    std::vector<std::int32_t> dw_b;       // at s_a * s_dw[c]
    std::vector<float> dw_m;              // requant to s_d
    std::vector<std::int8_t> pw1_t;       // [Wd][E]
    std::vector<std::int8_t> pw1_vnni;    // [Wd/4][E][4] for u8 x s8 dot products of 4
    std::vector<std::int32_t> pw1_b;      // at s_y * s_w1[j], beta folded
    std::vector<std::int32_t> pw1_b_s;    // pw1_b for y as int8 (no +128; AVX2, NEON)
    std::vector<float> pw1_m;             // requant to s_g
    std::array<std::uint8_t, 256> lut{};  // GELU: index (int8 + 128) -> uint8
    std::vector<std::int8_t> pw2_t;       // [E][Wd]
    std::vector<std::int8_t> pw2_vnni;    // [E/4][Wd][4]
    std::vector<std::int32_t> pw2_b;      // at s_h * s_w2[c], -z_h * sum(w) folded
    std::vector<std::int32_t> pw2_b_s;    // pw2_b for h - 128 as int8 (AVX2, NEON)
    std::vector<float> pw2_m;             // requant to s_a
    float s_d = 1, s_g = 1, s_h = 1;
    int z_h = 0;
  };

 private:
  template <int WD>
  Status run_impl(const float* in, int W, int H, Image& out);
  // run_impl's parts: the buffers for an image size and layout (kept across calls), the kernels'
  // context, and the stage-by-stage pass.
  void size_buffers(int W, int H, int WD, bool planar, int bands, std::size_t ring_in, std::size_t ring_act);
  fixedk::Ctx make_context(const float* in, int W, int H, int WD, Image& out, bool band_hook);
  void run_stages(fixedk::RowFn fn, fixedk::Ctx& c, int W, int H);
  void pack_stem(const EncoderWeights& w);

  EncoderWeights w_;
  ParallelFor* pool_ = nullptr;
  SimdLevel level_ = SimdLevel::kScalar;
  Probe probe_{};
  StageHook hook_{};
  bool hook_in_bands_ = false;
  float s_in_ = 1, s_a_ = 1;
  std::vector<std::int8_t> stem_;      // [9][C][Wd]
  std::vector<std::int32_t> stem_pw_;  // planar kernels: [ky][kx][ceil(C/2)][Wd] band pairs
  std::vector<std::int32_t> stem_b_;
  std::vector<float> stem_m_;
  std::vector<std::int8_t> proj_;
  float proj_scale_ = 1, proj_b_ = 0;
  std::vector<Block> blocks_;
  // Padded activations: input (H+2)x(W+2)xC int16, residual ping-pong (H+6)x(W+6)xWd int16.
  // The planar kernels: pair planes of the input, act_a_/act_b_ as Wd planes, or per band the
  // rings of every stage in act_a_ (fixed_kernels.hpp).
  std::vector<std::int16_t> in_q_, act_a_, act_b_;
  std::vector<std::int32_t> in_pairs_;
  std::vector<std::int16_t> zero_row_;
  int alloc_w_ = 0, alloc_h_ = 0, alloc_bands_ = 0;
  bool alloc_planar_ = false;
};

// Activation ranges for "quant.absmax", from the float engine over calibration cubes (pure: the
// caller renders the cubes, e.g. from the training split). The stored value is the max |x|.
class QuantCalibrator {
 public:
  explicit QuantCalibrator(int blocks) : absmax_(static_cast<std::size_t>(2 + 2 * blocks), 0.0F) {}
  static void probe_fn(void* ctx, int stage, std::size_t first, const float* data, int per_pixel, std::size_t npix);
  [[nodiscard]] Probe probe() { return Probe{&QuantCalibrator::probe_fn, this}; }
  [[nodiscard]] const std::vector<float>& absmax() const { return absmax_; }
  // Writes "quant.absmax" into `w`.
  void store(EncoderWeights& w) const;

 private:
  std::vector<float> absmax_;
};

}  // namespace msvs
