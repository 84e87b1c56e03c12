// The hand-made fusions (mean, PCA, Pixel Selection) and the image filters the law uses (derivatives,
// Gaussian blur, mask erosion), each against what it must compute.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>
#include <vector>

#include "msvs/fusion/fusion.hpp"
#include "msvs/fusion/gradient.hpp"

namespace msvs {
namespace {

Cube random_cube(int bands, int w, int h, unsigned seed) {
  Cube c(bands, w, h);
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> u(0.0F, 1.0F);
  for (int b = 0; b < bands; ++b)
    for (float& v : c.band(b)) v = u(g);
  return c;
}

TEST(MeanFusion, IsTheBandMeanAtEveryPixel) {
  const Cube c = random_cube(10, 33, 17, 1);
  MeanFusion f;
  Image out;
  ASSERT_TRUE(f.fuse(c, out).ok());
  ASSERT_EQ(out.width(), 33);
  ASSERT_EQ(out.height(), 17);
  for (int y = 0; y < 17; ++y)
    for (int x = 0; x < 33; ++x) {
      double m = 0;
      for (int b = 0; b < 10; ++b) m += static_cast<double>(c.at(b, y, x));
      EXPECT_NEAR(static_cast<double>(out(y, x)), m / 10, 1e-6) << x << "," << y;
    }
}

// A scene of 8-pixel squares (edges on an eighth of the pixels), the same in every band, with
// independent Gaussian noise of a different level per band.
Cube squares_with_noise(const std::vector<float>& sigma, int W, int H, unsigned seed, bool noisy = true) {
  const int C = static_cast<int>(sigma.size());
  Cube c(C, W, H);
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> level(0.2F, 0.8F);
  std::vector<float> tile(static_cast<std::size_t>((W / 8 + 1) * (H / 8 + 1)));
  for (float& t : tile) t = level(g);
  for (int b = 0; b < C; ++b) {
    std::normal_distribution<float> n(0.0F, sigma[static_cast<std::size_t>(b)]);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        c.band(b)[static_cast<std::size_t>(y * W + x)] =
            tile[static_cast<std::size_t>((y / 8) * (W / 8 + 1) + x / 8)] + (noisy ? n(g) : 0.0F);
  }
  return c;
}

// The noise of each band is measured on the reference despite the scene's edges, the weights are
// inverse variances, and the fused image's noise is the minimum-variance mean's: below the band
// mean's by the ratio the noise levels predict.
TEST(SnrMeanFusion, WeightsTheBandsByTheirMeasuredNoise) {
  const std::vector<float> sigma{0.02F, 0.03F, 0.05F, 0.08F, 0.12F, 0.02F, 0.04F, 0.06F, 0.10F, 0.15F};
  const int W = 128, H = 96, C = 10;
  const Cube ref = squares_with_noise(sigma, W, H, 3);
  SnrMeanFusion f;
  ASSERT_TRUE(f.fit_reference(ref, nullptr).ok());
  double inv_sum = 0, mean_var = 0;
  for (int b = 0; b < C; ++b) {
    const double sb = sigma[static_cast<std::size_t>(b)];
    EXPECT_NEAR(static_cast<double>(f.noise()[static_cast<std::size_t>(b)]), sb, 0.12 * sb) << "band " << b;
    inv_sum += 1 / (sb * sb);
    mean_var += sb * sb / (C * C);
  }
  for (int b = 0; b < C; ++b) {
    const double sb = sigma[static_cast<std::size_t>(b)];
    EXPECT_NEAR(static_cast<double>(f.weights()[static_cast<std::size_t>(b)]), 1 / (sb * sb) / inv_sum,
                0.25 / (sb * sb) / inv_sum)
        << "band " << b;
  }
  // Another noisy frame (another seed: other squares too) against its own clean version.
  const Cube frame = squares_with_noise(sigma, W, H, 4), clean = squares_with_noise(sigma, W, H, 4, false);
  MeanFusion mean;
  Image a, a0, m, m0;
  ASSERT_TRUE(f.fuse(frame, a).ok() && f.fuse(clean, a0).ok() && mean.fuse(frame, m).ok() && mean.fuse(clean, m0).ok());
  double va = 0, vm = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    va += std::pow(static_cast<double>(a.data()[i] - a0.data()[i]), 2);
    vm += std::pow(static_cast<double>(m.data()[i] - m0.data()[i]), 2);
  }
  va /= static_cast<double>(a.size());
  vm /= static_cast<double>(m.size());
  EXPECT_NEAR(vm, mean_var, 0.1 * mean_var);
  EXPECT_NEAR(va, 1 / inv_sum, 0.15 / inv_sum);
  EXPECT_LT(va, 0.5 * vm);  // these levels: 0.20 of the mean's variance
}

// Equally noisy bands (the paper's noise): the weights are the band mean's.
TEST(SnrMeanFusion, IsTheBandMeanWhenTheBandsAreEquallyNoisy) {
  const Cube ref = squares_with_noise(std::vector<float>(10, 0.14F), 128, 96, 5);
  SnrMeanFusion f;
  ASSERT_TRUE(f.fit_reference(ref, nullptr).ok());
  for (const float w : f.weights()) EXPECT_NEAR(static_cast<double>(w), 0.1, 0.02);
  // A cube with other bands than the reference's is refused, naming both counts.
  Image out;
  const Status st = f.fuse(random_cube(6, 16, 16, 1), out);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("10 bands"), std::string::npos) << st.error().message;
}

// Bands that are one signal s(p) at different gains and offsets, plus a little independent noise:
// the first principal component is the gain vector, and the fused image follows s.
TEST(PcaFusion, RecoversTheCommonSignalOfTheBands) {
  const int W = 40, H = 30, C = 10;
  Cube c(C, W, H);
  std::mt19937 g(7);
  std::normal_distribution<float> n(0.0F, 0.002F);
  std::vector<float> s(static_cast<std::size_t>(W * H));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      s[static_cast<std::size_t>(y * W + x)] =
          std::sin(0.3F * static_cast<float>(x)) * std::cos(0.2F * static_cast<float>(y));
  std::vector<float> gain(C);
  for (int b = 0; b < C; ++b) {
    gain[static_cast<std::size_t>(b)] = 0.05F + 0.03F * static_cast<float>(b);
    for (int i = 0; i < W * H; ++i)
      c.band(b)[static_cast<std::size_t>(i)] = 0.2F + 0.02F * static_cast<float>(b) +
                                               gain[static_cast<std::size_t>(b)] * s[static_cast<std::size_t>(i)] +
                                               n(g);
  }
  PcaFusion f;
  ASSERT_TRUE(f.fit_reference(c, nullptr).ok());
  // The weights are the gains up to scale and sign.
  const auto& w = f.weights();
  ASSERT_EQ(w.size(), static_cast<std::size_t>(C));
  double dot = 0, nw = 0, ng = 0;
  for (int b = 0; b < C; ++b) {
    const double wb = w[static_cast<std::size_t>(b)], gb = gain[static_cast<std::size_t>(b)];
    dot += wb * gb;
    nw += wb * wb;
    ng += gb * gb;
  }
  EXPECT_GT(std::abs(dot) / std::sqrt(nw * ng), 0.999);
  Image out;
  ASSERT_TRUE(f.fuse(c, out).ok());
  // The fused image is an affine function of s: correlation magnitude near 1.
  double ms = 0, mo = 0;
  for (int i = 0; i < W * H; ++i) {
    ms += static_cast<double>(s[static_cast<std::size_t>(i)]);
    mo += static_cast<double>(out.data()[i]);
  }
  ms /= W * H;
  mo /= W * H;
  double sso = 0, sss = 0, sos = 0;
  for (int i = 0; i < W * H; ++i) {
    const double a = static_cast<double>(s[static_cast<std::size_t>(i)]) - ms,
                 b = static_cast<double>(out.data()[i]) - mo;
    sso += a * b;
    sss += a * a;
    sos += b * b;
  }
  EXPECT_GT(std::abs(sso) / std::sqrt(sss * sos), 0.99);
  // Its level is the mean's (sum_c w_c (x_c - mu_c) / sum |w_c| + mean(mu)).
  MeanFusion mean;
  Image m;
  ASSERT_TRUE(mean.fuse(c, m).ok());
  double mm = 0;
  for (int i = 0; i < W * H; ++i) mm += static_cast<double>(m.data()[i]);
  EXPECT_NEAR(mo, mm / (W * H), 1e-3);
}

// Band 3 carries texture on the left half, band 7 on the right; the other bands are flat. Each
// pixel away from the seam takes the band with the structure.
TEST(PixelSelectionFusion, EachRegionTakesTheBandWithTheStructure) {
  const int W = 64, H = 32, C = 10;
  Cube c(C, W, H);
  for (int b = 0; b < C; ++b)
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const float fx = static_cast<float>(x), fy = static_cast<float>(y);
        const float tex = 0.5F + 0.4F * std::sin(0.9F * fx + 0.7F * fy);
        float v = 0.3F + 0.01F * static_cast<float>(b) + 0.001F * std::sin(0.37F * fx * fy);
        if (b == 3 && x < W / 2) v = tex;
        if (b == 7 && x >= W / 2) v = tex;
        c.at(b, y, x) = v;
      }
  PixelSelectionFusion f;
  ASSERT_TRUE(f.fit_reference(c, nullptr).ok());
  Image out;
  ASSERT_TRUE(f.fuse(c, out).ok());
  const auto& map = f.band_map();
  ASSERT_EQ(map.size(), static_cast<std::size_t>(W * H));
  int left = 0, right = 0, n = 0;
  for (int y = 6; y < H - 6; ++y)
    for (int x = 6; x < W - 6; ++x) {
      if (std::abs(x - W / 2) < 6) continue;
      ++n;
      const int band = map[static_cast<std::size_t>(y * W + x)];
      (x < W / 2 ? left : right) += (x < W / 2 ? band == 3 : band == 7);
    }
  EXPECT_EQ(left + right, n);
  // The fused image keeps the texture's contrast on both sides.
  double lo = 1e9, hi = -1e9;
  for (int y = 6; y < H - 6; ++y)
    for (int x = 6; x < W - 6; ++x) {
      lo = std::min(lo, static_cast<double>(out(y, x)));
      hi = std::max(hi, static_cast<double>(out(y, x)));
    }
  EXPECT_GT(hi - lo, 0.1);
}

TEST(Fusion, RejectsAnEmptyCube) {
  Cube empty;
  Image out;
  MeanFusion m;
  PcaFusion p;
  PixelSelectionFusion s;
  EXPECT_FALSE(p.fit_reference(empty, nullptr).ok());
  EXPECT_FALSE(s.fit_reference(empty, nullptr).ok());
  EXPECT_FALSE(m.fuse(empty, out).ok());
}

// The 7-tap derivative is exact on quadratics inside the image and zero on its 3-pixel border.
TEST(Derivatives, ExactOnQuadraticsZeroOnTheBorder) {
  const int W = 20, H = 16;
  Image in(W, H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) in(y, x) = static_cast<float>(0.3 * x * x + 0.2 * x * y - 0.1 * y * y + 2.0 * x - y);
  Image gx, gy;
  gradients(in.view(), gx, gy);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const bool in_x = x >= 3 && x < W - 3, in_y = y >= 3 && y < H - 3;
      if (in_x) {
        EXPECT_NEAR(static_cast<double>(gx(y, x)), 0.6 * x + 0.2 * y + 2.0, 2e-4) << x << "," << y;
      } else {
        EXPECT_EQ(gx(y, x), 0.0F);
      }
      if (in_y) {
        EXPECT_NEAR(static_cast<double>(gy(y, x)), 0.2 * x - 0.2 * y - 1.0, 2e-4) << x << "," << y;
      } else {
        EXPECT_EQ(gy(y, x), 0.0F);
      }
    }
}

TEST(GaussianBlur, KeepsConstantsAndSpreadsAnImpulseBySigma) {
  const int W = 41, H = 41;
  Image flat(W, H, 0.7F), out, tmp;
  gaussian_blur(flat.view(), 1.5F, out, tmp);
  for (int i = 0; i < W * H; ++i) EXPECT_NEAR(static_cast<double>(out.data()[i]), 0.7, 1e-5);
  Image imp(W, H, 0.0F);
  imp(20, 20) = 1.0F;
  const float sigma = 2.0F;
  gaussian_blur(imp.view(), sigma, out, tmp);
  double sum = 0, m2x = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double v = static_cast<double>(out(y, x));
      sum += v;
      m2x += v * (x - 20) * (x - 20);
    }
  EXPECT_NEAR(sum, 1.0, 1e-4);
  EXPECT_NEAR(m2x / sum, static_cast<double>(sigma * sigma), 0.05 * static_cast<double>(sigma * sigma));
  EXPECT_NEAR(static_cast<double>(out(20, 19)), static_cast<double>(out(20, 21)), 1e-6);  // symmetric
  EXPECT_NEAR(static_cast<double>(out(19, 20)), static_cast<double>(out(20, 19)), 1e-6);  // isotropic
}

TEST(ErodeMask, AnInvalidPixelInvalidatesItsWindow) {
  Mask m(15, 15, 1);
  m(7, 7) = 0;
  std::vector<std::uint8_t> scratch;
  erode_mask(m, 2, scratch);
  // The image's own edge goes too, as from an all-valid mask (next test): the filters have no
  // samples outside the image, whatever else is invalid.
  for (int y = 0; y < 15; ++y)
    for (int x = 0; x < 15; ++x) {
      const bool near_hole = std::abs(x - 7) <= 2 && std::abs(y - 7) <= 2;
      const bool frame = x < 2 || y < 2 || x >= 13 || y >= 13;
      EXPECT_EQ(m(y, x), near_hole || frame ? 0 : 1) << x << "," << y;
    }
}

TEST(ErodeMask, AnAllValidMaskLosesItsOuterFrame) {
  Mask m(12, 9, 1);
  std::vector<std::uint8_t> scratch;
  erode_mask(m, 3, scratch);
  for (int y = 0; y < 9; ++y)
    for (int x = 0; x < 12; ++x) {
      const bool frame = x < 3 || y < 3 || x >= 9 || y >= 6;
      EXPECT_EQ(m(y, x), frame ? 0 : 1) << x << "," << y;
    }
}

TEST(SaturationMask, APixelIsSaturatedWhenEnoughOfItsBandsClip) {
  Cube c(6, 4, 1);
  for (int b = 0; b < 6; ++b)
    for (int x = 0; x < 4; ++x) c.band(b)[static_cast<std::size_t>(x)] = 0.5F;
  c.band(0)[1] = 1.0F;                              // pixel 1: one band of six clipped (noise at a bright pixel)
  for (int b = 0; b < 2; ++b) c.band(b)[2] = 1.0F;  // pixel 2: two
  for (int b = 0; b < 6; ++b) c.band(b)[3] = 1.2F;  // pixel 3: all, above full scale
  Mask m;
  saturation_mask(c, 1.0F, 2, m);
  ASSERT_EQ(m.width(), 4);
  EXPECT_EQ(m(0, 0), 1);
  EXPECT_EQ(m(0, 1), 1);
  EXPECT_EQ(m(0, 2), 0);
  EXPECT_EQ(m(0, 3), 0);
  saturation_mask(c, 1.0F, 1, m);
  EXPECT_EQ(m(0, 1), 0);
  saturation_mask(c, 1.1F, 1, m);
  EXPECT_EQ(m(0, 2), 1);
  EXPECT_EQ(m(0, 3), 0);
}

TEST(FilterSupport, GrowsWithTheBlur) {
  EXPECT_EQ(filter_support(0.0F), kDerivativeRadius);
  EXPECT_GT(filter_support(1.0F), filter_support(0.0F));
  EXPECT_GE(filter_support(3.0F), filter_support(1.0F) + 5);
}

TEST(ChromaticAdaptation, UndoesAPerBandGainAndOffset) {
  Cube ref(4, 32, 32);
  for (int b = 0; b < 4; ++b)
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x)
        ref.at(b, y, x) = 0.3F + 0.2F * std::sin(0.3F * static_cast<float>(x + b) + 0.2F * static_cast<float>(y));
  ChromaticAdaptation ca;
  EXPECT_FALSE(ca.apply(ref));  // no reference yet: unchanged
  ca.set_reference(ref);
  Cube cur = ref;
  const float g[4] = {0.5F, 0.9F, 1.3F, 2.0F};
  for (int b = 0; b < 4; ++b)
    for (float& v : cur.band(b)) v = g[b] * v + 0.05F;
  ASSERT_TRUE(ca.apply(cur));
  for (std::size_t i = 0; i < cur.size(); ++i) EXPECT_NEAR(cur.data()[i], ref.data()[i], 1e-5F);
  for (int b = 0; b < 4; ++b) EXPECT_NEAR(ca.gains()[static_cast<std::size_t>(b)], 1 / g[b], 1e-4F);
  Cube other(3, 32, 32);  // other bands: refused, unchanged
  std::fill(other.data(), other.data() + other.size(), 0.5F);
  EXPECT_FALSE(ca.apply(other));
  EXPECT_EQ(other.data()[0], 0.5F);
  Cube flat(4, 32, 32);  // a flat band: refused
  std::fill(flat.data(), flat.data() + flat.size(), 0.5F);
  EXPECT_FALSE(ca.apply(flat));
}

}  // namespace
}  // namespace msvs
