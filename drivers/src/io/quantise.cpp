#include <algorithm>
#include <cmath>

#include "msvs/drivers/cube_io.hpp"

namespace msvs {

float quantise(float v, SampleType t) {
  if (t == SampleType::kF32) return v;
  const float fs = full_scale(t);
  const float lo = t == SampleType::kI16 ? -fs : 0.0F;
  return std::clamp(std::nearbyint(v * fs), lo, fs);
}

}  // namespace msvs
