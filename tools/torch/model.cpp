#include "model.hpp"

namespace msvs::train {

namespace nn = torch::nn;

BlockImpl::BlockImpl(int W, double dp)
    : dw(nn::Conv2dOptions(W, W, 7).padding(3).groups(W)),
      ln(nn::LayerNormOptions({W}).eps(1e-6)),
      pw1(W, 4 * W),
      pw2(4 * W, W),
      drop_path(dp) {
  register_module("dw", dw);
  register_module("ln", ln);
  register_module("pw1", pw1);
  register_module("pw2", pw2);
  gamma = register_parameter("gamma", torch::full({W}, 1e-6));  // ConvNeXt's layer-scale init
}

torch::Tensor BlockImpl::forward(const torch::Tensor& x) {
  auto y = dw(x).permute({0, 2, 3, 1});  // N H W C: LayerNorm and the 1x1 layers over channels
  y = pw2(torch::gelu(pw1(ln(y))));
  y = (gamma * y).permute({0, 3, 1, 2});
  if (is_training() && drop_path > 0) {  // stochastic depth: drop the whole residual branch
    const double keep = 1.0 - drop_path;
    auto mask = torch::bernoulli(torch::full({y.size(0), 1, 1, 1}, keep, y.options()));
    y = y * mask / keep;
  }
  return x + y;
}

EncoderImpl::EncoderImpl(int C, int W, int L, double rate)
    : stem(nn::Conv2dOptions(C, W, 3).padding(1)), proj(nn::Conv2dOptions(W, 1, 1)) {
  register_module("stem", stem);
  for (int i = 0; i < L; ++i) blocks->push_back(Block(W, L > 1 ? rate * i / (L - 1) : 0.0));
  register_module("blocks", blocks);
  register_module("proj", proj);
}

torch::Tensor EncoderImpl::forward(torch::Tensor x) {
  x = stem(x);
  for (auto& b : *blocks) x = b->as<Block>()->forward(x);
  return proj(x);
}

DecoderImpl::DecoderImpl(int C)
    : up(nn::ConvTranspose2dOptions(1, 256, 3).padding(1)),
      c1(nn::Conv2dOptions(256, 128, 3).padding(1)),
      c2(nn::Conv2dOptions(128, 64, 3).padding(1)),
      c3(nn::Conv2dOptions(64, C, 3).padding(1)) {
  register_module("up", up);
  register_module("c1", c1);
  register_module("c2", c2);
  register_module("c3", c3);
}

torch::Tensor DecoderImpl::forward(torch::Tensor z) {
  z = torch::relu(up(z));
  z = torch::relu(c1(z));
  z = torch::relu(c2(z));
  return c3(z);
}

void init_weights(nn::Module& m) {
  torch::NoGradGuard g;
  for (auto& p : m.named_parameters()) {
    const auto& name = p.key();
    auto& t = p.value();
    const bool is_weight = name.size() >= 6 && name.compare(name.size() - 6, 6, "weight") == 0;
    const bool is_ln = name.find(".ln.") != std::string::npos;
    if (is_weight && !is_ln) {
      // Truncated normal, std 0.02, cut at +-2 std: resample outside values.
      t.normal_(0.0, 0.02);
      for (int k = 0; k < 10; ++k) {
        auto out = t.abs() > 0.04;
        if (!out.any().item<bool>()) break;
        t.masked_scatter_(out, torch::randn(t.sizes()).mul_(0.02).masked_select(out));
      }
      t.clamp_(-0.04, 0.04);
    } else if (name.size() >= 4 && name.compare(name.size() - 4, 4, "bias") == 0) {
      t.zero_();
    }
  }
}

}  // namespace msvs::train
