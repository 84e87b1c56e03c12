// The paper's ConvNeXt-style denoising autoencoder in LibTorch (host-only trainer). Parameter names
// match the weights file (fusion/include/msvs/fusion/weights.hpp).
#pragma once

#include <torch/torch.h>

namespace msvs::train {

struct BlockImpl : torch::nn::Module {
  BlockImpl(int W, double drop_path);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Conv2d dw{nullptr};
  torch::nn::LayerNorm ln{nullptr};
  torch::nn::Linear pw1{nullptr}, pw2{nullptr};
  torch::Tensor gamma;
  double drop_path;
};
TORCH_MODULE(Block);

struct EncoderImpl : torch::nn::Module {
  EncoderImpl(int C, int W, int L, double drop_path_rate);
  torch::Tensor forward(torch::Tensor x);
  torch::nn::Conv2d stem{nullptr}, proj{nullptr};
  torch::nn::ModuleList blocks;
};
TORCH_MODULE(Encoder);

struct DecoderImpl : torch::nn::Module {
  explicit DecoderImpl(int C);
  torch::Tensor forward(torch::Tensor z);
  torch::nn::ConvTranspose2d up{nullptr};
  torch::nn::Conv2d c1{nullptr}, c2{nullptr}, c3{nullptr};
};
TORCH_MODULE(Decoder);

// Trunc-normal(0.02) weights, zero biases, for every conv and linear layer.
void init_weights(torch::nn::Module& m);

}  // namespace msvs::train
