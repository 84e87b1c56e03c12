// `msvs bench encoder` / `msvs-bench encoder`: one 512x512x10 frame through the float engine, the
// fixed-point engine (best SIMD level, and the baseline level), and - in msvs-bench only - LibTorch,
// same weights, same threads, medians over repeated runs; plus the fused-image stage with gradients.
#pragma once

#include <functional>
#include <string>

#include "msvs/fusion/weights.hpp"
#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct EncoderBenchOptions {
  int size = 512;
  int threads = 2;
  int reps = 7;
  std::string json;
};

// Times LibTorch's forward of the encoder on the normalised input (C x H x W planar); returns the
// median in ms and writes the output. Provided by msvs-bench; empty in msvs.
using TorchEncoderTimer = std::function<Result<double>(const EncoderWeights& w, const float* x, int channels, int width,
                                                       int height, int threads, int reps, Image& out)>;

int run_encoder_bench(const EncoderBenchOptions& o, const TorchEncoderTimer& torch);

}  // namespace msvs
