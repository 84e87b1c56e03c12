// The float inference engine for the encoder of the paper's ConvNeXt-style autoencoder: plain C++,
// no LibTorch. Channels-last activations; the per-pixel tail of a block (LayerNorm -> 1x1 -> GELU
// -> 1x1 -> layer scale -> residual) runs pixel by pixel so the 4W expansion never goes to memory.
// This is the reference the fast kernels are measured against.
#pragma once

#include <memory>
#include <vector>

#include "msvs/fusion/fixed_encoder.hpp"
#include "msvs/fusion/fusion.hpp"
#include "msvs/fusion/weights.hpp"
#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

namespace floatk {
struct State;
}

class FloatEncoder {
 public:
  FloatEncoder();
  ~FloatEncoder();
  FloatEncoder(FloatEncoder&&) noexcept;
  FloatEncoder& operator=(FloatEncoder&&) noexcept;
  Status load(const EncoderWeights& w);
  // Raw encoder output I_Z (before the output normalisation). `in` is C x H x W planar.
  Status run(const float* in, int channels, int width, int height, Image& out);
  Status run(const Cube& cube, Image& out) { return run(cube.data(), cube.bands(), cube.width(), cube.height(), out); }
  [[nodiscard]] const EncoderWeights& weights() const { return w_; }
  // Row-parallel over a fixed pool (null: this thread only).
  void set_parallel(ParallelFor* pool) { pool_ = pool; }
  // Stage outputs (stage numbering of fixed_encoder.hpp); a probed run is single-threaded.
  void set_probe(const Probe& p) { probe_ = p; }
  // Kernel level: kAvx512 uses the fused AVX-512 path (W = 16) when the CPU has it; anything else
  // the portable baseline engine. Results agree within float tolerance, not bit for bit.
  void set_level(SimdLevel l) { level_ = l; }
  // Stage timing hook (the fused AVX-512 path only).
  void set_stage_hook(const StageHook& h) { hook_ = h; }
  [[nodiscard]] SimdLevel level() const;

 private:
  SimdLevel level_ = SimdLevel::kAvx512;
  StageHook hook_{};
  std::unique_ptr<floatk::State> fast_;
  EncoderWeights w_;
  ParallelFor* pool_ = nullptr;
  Probe probe_{};
  struct Block {
    std::vector<float> dw, dw_b, ln_w, ln_b, pw1_t, pw1_b, pw2_t, pw2_b, gamma;  // pw*_t: [in][out]
  };
  std::vector<float> stem_, stem_b_, proj_;
  float proj_b_ = 0;
  std::vector<Block> blocks_;
  std::vector<float> act_, tmp_;  // H x W x Wd
  std::vector<float> hid_;        // one tile's 4W expansion
  std::vector<float> inp_;        // normalised input, H x W x C
  // The portable path's stages (run): input and stem into act_, then per block the depthwise into
  // tmp_ and the MLP with the residual back into act_.
  void probe(int stage, std::size_t first, const float* d, int per, std::size_t np) const;
  void run_stem(const float* in, int W, int H);
  void run_depthwise(const Block& b, int W, int H);
  void run_mlp(const Block& b, int bi, std::size_t n);
};

// The learned fusion: encoder, then the output normalisation stored with the weights.
enum class EncoderEngine { kAuto, kFloat, kFixed };  // kAuto: fixed-point when the weights are calibrated

class LearnedFusion final : public Fusion {
 public:
  static Result<std::unique_ptr<LearnedFusion>> create(const EncoderWeights& w, EncoderEngine e = EncoderEngine::kAuto);
  [[nodiscard]] std::string_view name() const override { return "lb"; }
  Status fuse(const Cube& cube, Image& out) override;
  void set_parallel(ParallelFor* pool) override {
    enc_.set_parallel(pool);
    fixed_.set_parallel(pool);
  }
  FloatEncoder& encoder() { return enc_; }
  [[nodiscard]] bool fixed_point() const { return use_fixed_; }

 private:
  FloatEncoder enc_;
  FixedEncoder fixed_;
  bool use_fixed_ = false;
};

// The gradient encoders: fused-image gradients (du, dv in the units of fusion/gradient.hpp).
class GradientEncoders {
 public:
  static Result<std::unique_ptr<GradientEncoders>> create(const EncoderWeights& gx, const EncoderWeights& gy,
                                                          EncoderEngine e = EncoderEngine::kAuto);
  Status gradients(const Cube& cube, Image& gu, Image& gv);
  void set_parallel(ParallelFor* pool) {
    ex_.set_parallel(pool);
    ey_.set_parallel(pool);
    qx_.set_parallel(pool);
    qy_.set_parallel(pool);
  }

 private:
  FloatEncoder ex_, ey_;
  FixedEncoder qx_, qy_;
  bool use_fixed_ = false;
  Cube dcube_;  // channel-wise derivatives of the input cube
};

}  // namespace msvs
