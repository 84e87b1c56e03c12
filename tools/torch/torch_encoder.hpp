#pragma once

#include "msvs/fusion/weights.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/status.hpp"

namespace msvs::bench {
Result<double> torch_encoder_ms(const EncoderWeights& w, const float* x, int C, int W, int H, int threads, int reps,
                                Image& out);
}  // namespace msvs::bench
