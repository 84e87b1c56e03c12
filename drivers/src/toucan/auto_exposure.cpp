#include "msvs/drivers/auto_exposure.hpp"

#include <algorithm>
#include <cmath>

namespace msvs {

Status validate(const AutoExposureConfig& c) {
  if (!(c.target >= 0 && c.target < 1))
    return bad_input("auto-exposure: target must be in [0, 1) of full scale (0: the first frame's level)");
  if (!(c.deadband > 0 && c.deadband < 1)) return bad_input("auto-exposure: deadband must be in (0, 1)");
  if (!(c.max_saturated >= 0 && c.max_saturated <= 1))
    return bad_input("auto-exposure: max_saturated must be in [0, 1]");
  if (!(c.highlight_step > 0 && c.highlight_step < 1))
    return bad_input("auto-exposure: highlight_step must be in (0, 1)");
  if (!(c.min_ms > 0 && c.max_ms >= c.min_ms))
    return bad_input("auto-exposure: exposure limits must satisfy 0 < min <= max");
  if (c.settle_frames < 0 || c.settle_frames > 100) return bad_input("auto-exposure: settle_frames must be in 0..100");
  return ok_status();
}

CameraSettings AutoExposure::next(const CameraSettings& current, double mean_level, double saturated_fraction) {
  if (!c_.enabled || !(current.exposure_ms > 0)) return current;
  if (target_ <= 0) {  // hold the first frame's level
    target_ = std::clamp(mean_level, 0.01, 0.99);
    return current;
  }
  const double lo = target_ / (1 + c_.deadband), hi = target_ * (1 + c_.deadband);
  const double mean = std::max(mean_level, 1e-4);  // a black frame: the largest step up
  double ratio = 1;
  if (saturated_fraction > c_.max_saturated) {
    if (mean <= lo) return current;  // highlights in a dark view: let them clip
    ratio = std::max(std::min(target_ / mean, c_.highlight_step), lo / mean);
  } else if (mean < lo || mean > hi || (adjusting_ && std::abs(mean / target_ - 1) > c_.deadband / 4)) {
    // Out of the band: step towards the target until within a quarter of the band (hysteresis; a
    // level that is not linear in the exposure, clipped noise, would otherwise stop at the edge).
    adjusting_ = true;
    ratio = target_ / mean;
  } else {
    adjusting_ = false;
    return current;
  }
  ratio = std::clamp(ratio, 0.25, 4.0);
  CameraSettings s = current;
  s.exposure_ms = std::clamp(current.exposure_ms * ratio, c_.min_ms, c_.max_ms);
  return s;
}

}  // namespace msvs
