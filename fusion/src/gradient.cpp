#include "msvs/fusion/gradient.hpp"

#include <algorithm>

namespace msvs {

namespace {
constexpr float kA = 2047.0F / 8418.0F;
constexpr float kB = 913.0F / 8418.0F;
constexpr float kC = 112.0F / 8418.0F;
}  // namespace

void derivative_x(ConstImageView in, ImageView out) {
  const int W = in.width;
  const int H = in.height;
  const int r = kDerivativeRadius;
  for (int y = 0; y < H; ++y) {
    const float* row = in.row(y);
    float* o = out.row(y);
    for (int x = 0; x < std::min(r, W); ++x) o[x] = 0.0F;
    for (int x = r; x < W - r; ++x)
      o[x] = kA * (row[x + 1] - row[x - 1]) + kB * (row[x + 2] - row[x - 2]) + kC * (row[x + 3] - row[x - 3]);
    for (int x = std::max(r, W - r); x < W; ++x) o[x] = 0.0F;
  }
}

void derivative_y(ConstImageView in, ImageView out) {
  const int W = in.width;
  const int H = in.height;
  const std::ptrdiff_t s = in.stride;
  for (int y = 0; y < H; ++y) {
    float* o = out.row(y);
    if (y < kDerivativeRadius || y >= H - kDerivativeRadius) {
      for (int x = 0; x < W; ++x) o[x] = 0.0F;
      continue;
    }
    const float* r = in.row(y);
    for (int x = 0; x < W; ++x)
      o[x] = kA * (r[x + s] - r[x - s]) + kB * (r[x + 2 * s] - r[x - 2 * s]) + kC * (r[x + 3 * s] - r[x - 3 * s]);
  }
}

void gradients(ConstImageView in, Image& gx, Image& gy) {
  gx.resize(in.width, in.height);
  gy.resize(in.width, in.height);
  derivative_x(in, gx.view());
  derivative_y(in, gy.view());
}

void band_derivatives(const Cube& in, bool horizontal, Cube& out) {
  if (out.bands() != in.bands() || out.width() != in.width() || out.height() != in.height())
    out = Cube(in.bands(), in.width(), in.height());
  for (int c = 0; c < in.bands(); ++c) (horizontal ? derivative_x : derivative_y)(in.band_view(c), out.band_view(c));
}

}  // namespace msvs

#include <algorithm>
#include <cmath>
#include <vector>

namespace msvs {

void gaussian_blur(ConstImageView in, float sigma, Image& out, Image& tmp) {
  const int W = in.width;
  const int H = in.height;
  out.resize(W, H);
  tmp.resize(W, H);
  const int rr = std::min(31, std::max(1, static_cast<int>(std::ceil(3.0F * sigma))));
  float k[64];
  float sum = 0;
  for (int i = -rr; i <= rr; ++i) {
    k[i + rr] = std::exp(-0.5F * static_cast<float>(i * i) / (sigma * sigma));
    sum += k[i + rr];
  }
  for (int i = 0; i <= 2 * rr; ++i) k[i] /= sum;
  // Vertical pass first (whole rows, vectorises), then horizontal with the clamped edges split off
  // from the interior so the interior loop has no branches.
  for (int y = 0; y < H; ++y) {
    float* dst = tmp.data() + static_cast<std::ptrdiff_t>(y) * W;
    for (int x = 0; x < W; ++x) dst[x] = 0;
    for (int i = -rr; i <= rr; ++i) {
      const float* src = in.row(std::clamp(y + i, 0, H - 1));
      const float w = k[i + rr];
      for (int x = 0; x < W; ++x) dst[x] += w * src[x];
    }
  }
  for (int y = 0; y < H; ++y) {
    const float* src = tmp.data() + static_cast<std::ptrdiff_t>(y) * W;
    float* dst = out.data() + static_cast<std::ptrdiff_t>(y) * W;
    auto edge = [&](int x) {
      float acc = 0;
      for (int i = -rr; i <= rr; ++i) acc += k[i + rr] * src[std::clamp(x + i, 0, W - 1)];
      dst[x] = acc;
    };
    const int x0 = std::min(rr, W);
    const int x1 = std::max(x0, W - rr);
    for (int x = 0; x < x0; ++x) edge(x);
    for (int x = x0; x < x1; ++x) dst[x] = 0;
    for (int i = -rr; i <= rr; ++i) {
      const float w = k[i + rr];
      const float* s = src + i;
      for (int x = x0; x < x1; ++x) dst[x] += w * s[x];
    }
    for (int x = x1; x < W; ++x) edge(x);
  }
}

}  // namespace msvs

namespace msvs {

int filter_support(float blur_sigma) {
  const int blur = blur_sigma > 0 ? std::max(1, static_cast<int>(std::ceil(3.0F * blur_sigma))) : 0;
  return blur + kDerivativeRadius;
}

void saturation_mask(const Cube& cube, float full_scale, int min_bands, Mask& out) {
  out.resize(cube.width(), cube.height());
  std::uint8_t* m = out.data();
  const std::size_t n = out.size();
  // Count the clipped bands per pixel in the mask itself (at most 255 bands counted), then threshold.
  std::fill(m, m + n, std::uint8_t{0});
  for (int b = 0; b < cube.bands(); ++b) {
    const std::span<const float> band = cube.band(b);
    for (std::size_t i = 0; i < n; ++i)
      if (band[i] >= full_scale && m[i] < 255) ++m[i];
  }
  const int k = std::max(1, min_bands);
  for (std::size_t i = 0; i < n; ++i) m[i] = m[i] >= k ? 0 : 1;
}

void erode_mask(Mask& mask, int r, std::vector<std::uint8_t>& scratch) {
  if (r <= 0) return;
  // Common case: every pixel valid -> only the outer r-pixel frame goes.
  if (std::find(mask.data(), mask.data() + mask.size(), std::uint8_t{0}) == mask.data() + mask.size()) {
    const int W0 = mask.width();
    const int H0 = mask.height();
    std::uint8_t* m0 = mask.data();
    const int rr = std::min(r, std::min(W0, H0));
    for (int y = 0; y < H0; ++y) {
      std::uint8_t* row = m0 + static_cast<std::ptrdiff_t>(y) * W0;
      if (y < rr || y >= H0 - rr) {
        std::fill(row, row + W0, std::uint8_t{0});
      } else {
        std::fill(row, row + rr, std::uint8_t{0});
        std::fill(row + W0 - rr, row + W0, std::uint8_t{0});
      }
    }
    return;
  }
  const int W = mask.width();
  const int H = mask.height();
  scratch.resize(mask.size());
  std::uint8_t* m = mask.data();
  // Horizontal: distance to the nearest invalid pixel on the row, via two running counters. Outside
  // the image counts as invalid (the filters have no samples there), as in the all-valid case.
  for (int y = 0; y < H; ++y) {
    std::uint8_t* row = m + static_cast<std::ptrdiff_t>(y) * W;
    std::uint8_t* out = scratch.data() + static_cast<std::ptrdiff_t>(y) * W;
    int last = -1;
    for (int x = 0; x < W; ++x) {
      if (row[x] == 0) last = x;
      out[x] = static_cast<std::uint8_t>(x - last > r ? 1 : 0);
    }
    last = W;
    for (int x = W - 1; x >= 0; --x) {
      if (row[x] == 0) last = x;
      if (last - x <= r) out[x] = 0;
    }
  }
  for (int x = 0; x < W; ++x) {
    int last = -1;
    for (int y = 0; y < H; ++y) {
      if (scratch[static_cast<std::size_t>(y * W + x)] == 0) last = y;
      m[y * W + x] = static_cast<std::uint8_t>(y - last > r ? 1 : 0);
    }
    last = H;
    for (int y = H - 1; y >= 0; --y) {
      if (scratch[static_cast<std::size_t>(y * W + x)] == 0) last = y;
      if (last - y <= r) m[y * W + x] = 0;
    }
  }
}

}  // namespace msvs
