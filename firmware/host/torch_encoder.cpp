// LibTorch side of `msvs-bench encoder`: the same encoder (fusion/train/model.cpp, the module the
// trainer trains) with the same weights, timed on the same input and thread count.
#include "torch_encoder.hpp"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "model.hpp"

namespace msvs::bench {

Result<double> torch_encoder_ms(const EncoderWeights& w, const float* x, int C, int W, int H, int threads, int reps,
                                Image& out) {
  torch::set_num_threads(threads);
  torch::NoGradGuard ng;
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
  torch::Tensor y = enc(in);  // warm-up
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const auto a = std::chrono::steady_clock::now();
    y = enc(in);
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  y = y.contiguous();
  out.resize(W, H);
  std::copy(y.data_ptr<float>(), y.data_ptr<float>() + out.size(), out.data());
  return t[t.size() / 2];
}

}  // namespace msvs::bench
