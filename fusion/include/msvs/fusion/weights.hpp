// The encoder weights file: a versioned binary format (little-endian) that the firmware checks
// completely before use. Pure: bytes in, bytes out (file I/O is the caller's).
//
//   offset  size  field
//   0       8     magic "MSVSENC" 0x1A
//   8       4     version (1)
//   12      4     kind: 0 image encoder, 1 horizontal-gradient encoder, 2 vertical-gradient encoder
//   16      4     C input channels          20  4  W width          24  4  L blocks
//   28      4     depthwise kernel (7)      32  4  expansion (4)    36  4  LayerNorm eps (f32)
//   40      4     output offset (f32)       44  4  output scale (f32): image = (I_Z - offset) * scale
//   48      4C    input mean (f32 x C)      ..  4C input scale (f32 x C): x' = (x - mean) * scale
//   ..      4     tensor count N
//   N entries: u16 name length, name bytes, u8 ndim, u32 dims[ndim], u64 data offset, u64 count
//   tensor data (f32), then u32 CRC-32 (IEEE) of every byte before it.
#pragma once

#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "msvs/hal/status.hpp"

namespace msvs {

enum class EncoderKind : std::uint32_t { kImage = 0, kGradX = 1, kGradY = 2 };

struct Tensor {
  std::vector<std::uint32_t> shape;
  std::vector<float> data;
  [[nodiscard]] std::size_t count() const {
    std::size_t n = 1;
    for (const auto d : shape) n *= d;
    return n;
  }
};

struct EncoderWeights {
  EncoderKind kind = EncoderKind::kImage;
  int channels = 10;
  int width = 16;
  int blocks = 4;
  int dw_kernel = 7;
  int expansion = 4;
  float ln_eps = 1e-6F;
  float out_offset = 0.0F;
  float out_scale = 1.0F;
  std::vector<float> in_mean, in_scale;
  std::map<std::string, Tensor> tensors;

  // Tensors the architecture needs, with their shapes (names as in the PyTorch-style state dict).
  [[nodiscard]] std::map<std::string, std::vector<std::uint32_t>> expected_shapes() const;
  // Tensors a file may carry in addition: "quant.absmax", the activation ranges calibrated on the
  // training split for the fixed-point engine (fusion/fixed_encoder.hpp: kQuantStages layout).
  [[nodiscard]] std::map<std::string, std::vector<std::uint32_t>> optional_shapes() const;
};

inline constexpr std::uint32_t kWeightsVersion = 1;

// Parse and validate: magic, version, architecture, every tensor's presence, shape and size, the
// table's offsets, and the checksum. `origin` names the source in error messages.
Result<EncoderWeights> parse_weights(std::span<const std::uint8_t> bytes, const std::string& origin);
std::vector<std::uint8_t> serialize_weights(const EncoderWeights& w);

std::uint32_t crc32(std::span<const std::uint8_t> bytes);

}  // namespace msvs
