// ViSP's adaptive gain (vpAdaptiveGain, ViSP's documentation):
//   lambda(x) = (l0 - linf) * exp(-(l0' / (l0 - linf)) * x) + linf
// l0 = gain at x = 0, linf = gain at infinity, l0' = slope at 0; x is the infinity norm of the
// velocity direction e1 (ViSP evaluates it on J^+ e, not on the raw feature error).
#pragma once

#include <cmath>

namespace msvs {

struct AdaptiveGain {
  double gain_at_zero = 1.666;  // ViSP's defaults
  double gain_at_infinity = 0.1666;
  double slope_at_zero = 1.666;

  static AdaptiveGain constant(double g) { return {g, g, 0.0}; }

  [[nodiscard]] double operator()(double x) const {
    const double a = gain_at_zero - gain_at_infinity;
    const double b = std::abs(a) > 1e-12 ? slope_at_zero / a : 0.0;
    return a * std::exp(-b * x) + gain_at_infinity;
  }
  // Multiplier relative to the far-field gain: 1 far away, l0 / linf at the goal. Used to raise the
  // per-DoF simulated gains as the error falls (the paper's real-robot strategy).
  [[nodiscard]] double boost(double x) const { return gain_at_infinity > 0 ? (*this)(x) / gain_at_infinity : 1.0; }
};

}  // namespace msvs
