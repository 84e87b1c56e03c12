#include "msvs/control/safety.hpp"

#include <algorithm>
#include <cmath>

namespace msvs {

std::string safety_cause_names(std::uint32_t c) {
  if (c == 0) return "none";
  static const char* const names[] = {"camera-stale", "base-not-ready", "divergence",
                                      "non-finite",   "estop",          "stage-error"};
  std::string s;
  for (unsigned i = 0; i < 6; ++i)
    if ((c & (1u << i)) != 0) {
      if (!s.empty()) s += ",";
      s += names[i];
    }
  return s;
}

void SafetyMonitor::reset() {
  ema_ = -1;
  min_ema_ = -1;
  rising_ = 0;
}

std::uint32_t SafetyMonitor::check(const SafetyInputs& in) {
  std::uint32_t c = kSafetyOk;
  if (in.last_good_frame_ns < 0 || in.now_ns - in.last_good_frame_ns > cfg_.frame_stale_ns) c |= kSafetyFrameStale;
  if (!in.base_ready) c |= kSafetyBaseNotReady;
  if (in.estop) c |= kSafetyEstop;
  if (in.servoing && in.rmse_valid) {
    if (!std::isfinite(in.rmse)) {
      c |= kSafetyNonFinite;
    } else {
      ema_ = ema_ < 0 ? in.rmse : (1 - cfg_.rmse_smoothing) * ema_ + cfg_.rmse_smoothing * in.rmse;
      min_ema_ = min_ema_ < 0 ? ema_ : std::min(min_ema_, ema_);
      // Relative and absolute: near the goal the error floor is tiny, and its jitter is not divergence.
      rising_ = ema_ > cfg_.divergence_ratio * min_ema_ && ema_ - min_ema_ > cfg_.divergence_margin ? rising_ + 1 : 0;
      if (rising_ >= cfg_.divergence_cycles) c |= kSafetyDivergence;
    }
  }
  return c;
}

bool sanitize(BaseCommand& c, const BaseLimits& lim) {
  if (!std::isfinite(c.v) || !std::isfinite(c.w)) {
    c = {};
    return true;
  }
  c.v = std::clamp(c.v, -lim.v_max, lim.v_max);
  c.w = std::clamp(c.w, -lim.w_max, lim.w_max);
  return false;
}

}  // namespace msvs
