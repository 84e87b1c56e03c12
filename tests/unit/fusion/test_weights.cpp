// Weights file: round trip, and every kind of damage gives a clear error.
#include <gtest/gtest.h>

#include <cstring>

#include "msvs/fusion/encoder.hpp"
#include "msvs/fusion/weights.hpp"

namespace msvs {
namespace {

EncoderWeights random_weights(int C = 3, int W = 8, int L = 2, std::uint32_t seed = 7) {
  EncoderWeights w;
  w.channels = C;
  w.width = W;
  w.blocks = L;
  w.in_mean.assign(static_cast<std::size_t>(C), 0.0F);
  w.in_scale.assign(static_cast<std::size_t>(C), 1.0F);
  std::uint32_t s = seed;
  for (const auto& [name, shape] : w.expected_shapes()) {
    Tensor t;
    t.shape = shape;
    t.data.resize(t.count());
    for (auto& v : t.data) {
      s = s * 1664525U + 1013904223U;
      v = (static_cast<float>(s >> 8U) / 16777216.0F - 0.5F) * 0.2F;
    }
    w.tensors[name] = t;
  }
  return w;
}

std::string error_of(const std::vector<std::uint8_t>& b) {
  auto r = parse_weights(b, "test.msvsw");
  EXPECT_FALSE(r.ok());
  return r.ok() ? std::string() : r.error().message;
}

void fix_crc(std::vector<std::uint8_t>& b) {
  const std::uint32_t c = crc32(std::span<const std::uint8_t>(b).first(b.size() - 4));
  std::memcpy(b.data() + b.size() - 4, &c, 4);
}

TEST(Weights, RoundTrip) {
  const EncoderWeights w = random_weights();
  const auto b = serialize_weights(w);
  auto r = parse_weights(b, "mem");
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->width, 8);
  EXPECT_EQ(r->tensors.size(), w.tensors.size());
  for (const auto& [name, t] : w.tensors) EXPECT_EQ(r->tensors.at(name).data, t.data) << name;
}

TEST(Weights, Crc32KnownValue) {
  const char* s = "123456789";
  EXPECT_EQ(crc32(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(s), 9)), 0xCBF43926U);
}

TEST(Weights, WrongMagic) {
  auto b = serialize_weights(random_weights());
  b[0] = 'X';
  EXPECT_NE(error_of(b).find("wrong magic"), std::string::npos);
}

TEST(Weights, WrongVersion) {
  auto b = serialize_weights(random_weights());
  b[8] = 9;
  fix_crc(b);
  EXPECT_NE(error_of(b).find("weights version 9"), std::string::npos);
}

TEST(Weights, EveryFlippedByteIsCaught) {
  const auto good = serialize_weights(random_weights(2, 4, 1));
  for (std::size_t i = 0; i < good.size(); i += 7) {
    auto b = good;
    b[i] ^= 0x5A;
    EXPECT_FALSE(parse_weights(b, "flip").ok()) << "byte " << i;
  }
}

TEST(Weights, TruncatedAnywhere) {
  const auto good = serialize_weights(random_weights(2, 4, 1));
  for (std::size_t n : {std::size_t{0}, std::size_t{5}, std::size_t{11}, good.size() / 2, good.size() - 1}) {
    std::vector<std::uint8_t> b(good.begin(), good.begin() + static_cast<long>(n));
    EXPECT_FALSE(parse_weights(b, "cut").ok()) << n;
  }
}

TEST(Weights, WrongShapeNamesTheTensor) {
  EncoderWeights w = random_weights();
  w.tensors["blocks.1.pw1.weight"].shape = {31, 8};
  w.tensors["blocks.1.pw1.weight"].data.resize(31 * 8);
  const auto e = error_of(serialize_weights(w));
  EXPECT_NE(e.find("'blocks.1.pw1.weight' has shape 31x8, the architecture needs 32x8"), std::string::npos) << e;
}

TEST(Weights, MissingTensor) {
  EncoderWeights w = random_weights();
  w.tensors.erase("proj.bias");
  EXPECT_NE(error_of(serialize_weights(w)).find("missing tensor 'proj.bias'"), std::string::npos);
}

TEST(Weights, LearnedFusionRejectsAGradientEncoder) {
  EncoderWeights w = random_weights();
  w.kind = EncoderKind::kGradX;
  EXPECT_FALSE(LearnedFusion::create(w).ok());
}

}  // namespace
}  // namespace msvs
