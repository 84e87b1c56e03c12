// Image agreement metrics shared by the tools and tests.
#pragma once

#include <algorithm>
#include <cmath>

#include "msvs/hal/image.hpp"

namespace msvs {

// PSNR of `x` against `ref` in dB, the peak being the reference's own range (max - min): fused
// images have no fixed [0, 1] scale. Equal images give a large finite value, not infinity.
inline double psnr_range(const Image& ref, const Image& x) {
  double lo = 1e30, hi = -1e30, mse = 0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    const double r = static_cast<double>(ref.data()[i]);
    lo = std::min(lo, r);
    hi = std::max(hi, r);
    const double d = r - static_cast<double>(x.data()[i]);
    mse += d * d;
  }
  mse /= static_cast<double>(ref.size());
  return 10.0 * std::log10((hi - lo) * (hi - lo) / std::max(mse, 1e-30));
}

}  // namespace msvs
