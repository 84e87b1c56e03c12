// The float engine against LibTorch itself on the same (random, seeded) weights and input.
#include <torch/torch.h>

#include <cstdio>

#include "model.hpp"
#include "msvs/fusion/encoder.hpp"

int main() {
  torch::manual_seed(3);
  const int C = 10, W = 16, L = 4, H = 37, Wi = 41;
  msvs::train::Encoder enc(C, W, L, 0.0);
  msvs::train::init_weights(*enc);
  {
    torch::NoGradGuard g;  // larger than init values so every block matters
    for (auto& p : enc->named_parameters()) p.value().normal_(0.0, 0.2);
  }
  enc->eval();
  msvs::EncoderWeights w;
  w.channels = C;
  w.width = W;
  w.blocks = L;
  w.in_mean.assign(C, 0.0F);
  w.in_scale.assign(C, 1.0F);
  for (const auto& p : enc->named_parameters()) {
    auto t = p.value().detach().contiguous();
    msvs::Tensor out;
    for (auto d : t.sizes()) out.shape.push_back(static_cast<std::uint32_t>(d));
    out.data.assign(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
    w.tensors[p.key()] = out;
  }
  auto x = torch::rand({1, C, H, Wi});
  torch::Tensor ref;
  {
    torch::NoGradGuard g;
    ref = enc(x).contiguous();
  }
  msvs::FloatEncoder fe;
  if (!fe.load(w).ok()) return 2;
  msvs::Image out;
  if (!fe.run(x.data_ptr<float>(), C, Wi, H, out).ok()) return 2;
  double maxdiff = 0;
  const float* r = ref.data_ptr<float>();
  for (std::size_t i = 0; i < out.size(); ++i)
    maxdiff = std::max(maxdiff, static_cast<double>(std::abs(out.data()[i] - r[i])));
  std::printf("max |msvs - LibTorch| = %.3g over %zu pixels (W=%d, L=%d)\n", maxdiff, out.size(), W, L);
  return maxdiff < 1e-4 ? 0 : 1;
}
