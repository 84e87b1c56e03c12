// LibTorch side of `msvs-bench encoder`: the same encoder (tools/torch/model.cpp, the module the
// trainer trains) with the same weights, timed on the same input and thread count.
#include "torch_encoder.hpp"

#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "bench_timing.hpp"
#include "model.hpp"

namespace msvs::bench {

namespace {

torch::Tensor T(const EncoderWeights& w, const std::string& n) {
  const Tensor& t = w.tensors.at(n);
  std::vector<std::int64_t> shape(t.shape.begin(), t.shape.end());
  return torch::from_blob(const_cast<float*>(t.data.data()), shape).clone();
}

// The encoder in LibTorch's fastest form we found (docs/inference.md): every 1x1 layer as a Conv2d
// (oneDNN) instead of Linear-after-permute (which calls Debian's reference BLAS), channels-last
// memory format, LayerNorm over channels via permute + layer_norm.
struct ConvForm {
  torch::Tensor stem_w, stem_b, proj_w, proj_b;
  std::vector<std::array<torch::Tensor, 9>> blocks;  // dw_w dw_b ln_w ln_b pw1_w pw1_b pw2_w pw2_b gamma
  int W = 16;
  double eps = 1e-6;
  bool channels_last = true;
  explicit ConvForm(const EncoderWeights& w) : W(w.width), eps(static_cast<double>(w.ln_eps)) {
    stem_w = T(w, "stem.weight");
    stem_b = T(w, "stem.bias");
    proj_w = T(w, "proj.weight");
    proj_b = T(w, "proj.bias");
    for (int b = 0; b < w.blocks; ++b) {
      const std::string p = "blocks." + std::to_string(b) + ".";
      const std::int64_t E = 4 * W;
      blocks.push_back({T(w, p + "dw.weight"), T(w, p + "dw.bias"), T(w, p + "ln.weight"), T(w, p + "ln.bias"),
                        T(w, p + "pw1.weight").reshape({E, W, 1, 1}), T(w, p + "pw1.bias"),
                        T(w, p + "pw2.weight").reshape({W, E, 1, 1}), T(w, p + "pw2.bias"),
                        T(w, p + "gamma").reshape({1, W, 1, 1})});
    }
  }
  torch::Tensor forward(torch::Tensor x) const {
    namespace F = torch::nn::functional;
    const auto mf = channels_last ? torch::MemoryFormat::ChannelsLast : torch::MemoryFormat::Contiguous;
    x = x.contiguous(mf);
    x = torch::conv2d(x, stem_w, stem_b, 1, 1);
    for (const auto& b : blocks) {
      auto y = torch::conv2d(x, b[0], b[1], 1, 3, 1, W);
      y = torch::layer_norm(y.permute({0, 2, 3, 1}), {W}, b[2], b[3], eps).permute({0, 3, 1, 2}).contiguous(mf);
      y = torch::conv2d(y, b[4], b[5]);
      y = torch::gelu(y);
      y = torch::conv2d(y, b[6], b[7]);
      x = x + b[8] * y;
    }
    return torch::conv2d(x, proj_w, proj_b);
  }
};

}  // namespace

Result<double> torch_encoder_ms(const EncoderWeights& w, const float* x, int C, int W, int H, int threads, int reps,
                                Image& out) {
  torch::set_num_threads(threads);
  torch::NoGradGuard ng;
  // The trainer's module (Linear-after-permute, as the official ConvNeXt), for the record.
  train::Encoder enc(C, w.width, w.blocks, 0.0);
  enc->eval();
  for (auto& p : enc->named_parameters()) {
    const auto it = w.tensors.find(p.key());
    if (it == w.tensors.end()) return bad_input("LibTorch encoder: weights lack '" + p.key() + "'");
    if (static_cast<std::size_t>(p.value().numel()) != it->second.data.size())
      return bad_input("LibTorch encoder: size mismatch for '" + p.key() + "'");
    std::copy(it->second.data.begin(), it->second.data.end(), p.value().data_ptr<float>());
  }
  auto in = torch::from_blob(const_cast<float*>(x), {1, C, H, W}).clone();
  torch::Tensor y;
  const double module_ms = median_ms(std::max(1, reps / 2), [&] { y = enc(in); });
  ConvForm cf(w);
  torch::Tensor yc;
  cf.channels_last = false;
  const double nchw_ms = median_ms(reps, [&] { yc = cf.forward(in); });
  cf.channels_last = true;
  const double nhwc_ms = median_ms(reps, [&] { yc = cf.forward(in); });
  const double best = std::min({module_ms, nchw_ms, nhwc_ms});
  std::printf("  LibTorch forms: trainer module (Linear) %.1f ms, Conv2d NCHW %.1f ms, Conv2d channels-last %.1f ms\n",
              module_ms, nchw_ms, nhwc_ms);
  y = (best == module_ms ? y : yc).contiguous();
  out.resize(W, H);
  std::copy(y.data_ptr<float>(), y.data_ptr<float>() + out.size(), out.data());
  return best;
}

}  // namespace msvs::bench
