// The float encoder against LibTorch's output on the same weights and input: committed golden
// vectors written by msvs-train (fusion/models/golden_image.bin), so no LibTorch is needed here.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <vector>

#include "msvs/fusion/embedded_models.hpp"
#include "msvs/fusion/encoder.hpp"

namespace msvs {
namespace {

struct Golden {
  int C = 0, H = 0, W = 0;
  std::vector<float> in, out;
};

bool read_golden(const std::string& path, Golden& g) {
  std::ifstream f(path, std::ios::binary);
  char magic[8];
  std::uint32_t d[3];
  if (!f.read(magic, 8) || std::string(magic, 8) != "MSVSGOLD" || !f.read(reinterpret_cast<char*>(d), sizeof d))
    return false;
  g.C = static_cast<int>(d[0]);
  g.H = static_cast<int>(d[1]);
  g.W = static_cast<int>(d[2]);
  g.in.resize(static_cast<std::size_t>(g.C * g.H * g.W));
  g.out.resize(static_cast<std::size_t>(g.H * g.W));
  f.read(reinterpret_cast<char*>(g.in.data()), static_cast<std::streamsize>(4 * g.in.size()));
  f.read(reinterpret_cast<char*>(g.out.data()), static_cast<std::streamsize>(4 * g.out.size()));
  return static_cast<bool>(f);
}

TEST(FloatEncoder, MatchesLibTorchGoldenVectors) {
  Golden g;
  ASSERT_TRUE(read_golden(MSVS_MODELS_DIR "/golden_image.bin", g));
  auto w = parse_weights(embedded_encoder_image(), "embedded");
  ASSERT_TRUE(w.ok()) << w.error().message;
  FloatEncoder e;
  ASSERT_TRUE(e.load(w.value()).ok());
  Image out;
  ASSERT_TRUE(e.run(g.in.data(), g.C, g.W, g.H, out).ok());
  double maxdiff = 0;
  for (std::size_t i = 0; i < g.out.size(); ++i)
    maxdiff = std::max(maxdiff, static_cast<double>(std::abs(out.data()[i] - g.out[i])));
  EXPECT_LT(maxdiff, 1e-4);
}

TEST(FloatEncoder, RejectsAWrongBandCount) {
  auto w = parse_weights(embedded_encoder_image(), "embedded");
  ASSERT_TRUE(w.ok());
  FloatEncoder e;
  ASSERT_TRUE(e.load(w.value()).ok());
  std::vector<float> in(3 * 8 * 8, 0.5F);
  Image out;
  const Status s = e.run(in.data(), 3, 8, 8, out);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("3 bands"), std::string::npos);
}

}  // namespace
}  // namespace msvs
