// Safety supervisor of the servo loop (pure: time and observations come in as arguments). It decides
// when the loop must stop commanding motion; the loop then sends zero and enters FAULT. Causes:
//  - stale camera: no good frame for longer than frame_stale_ns (a bad frame never counts as fresh);
//  - base: the driver is not READY (its own faults: e-stop, RC override, stale feedback, bus-off...);
//  - divergence: the smoothed photometric error stays above divergence_ratio x its running minimum,
//    and divergence_margin above it, for divergence_cycles cycles (the error "growing for N cycles",
//    robust to per-frame noise and to the jitter of a tiny error floor at the goal);
//  - non-finite values from the law, an operator e-stop, or a failing stage.
// The final gate (sanitize) saturates every command and replaces a non-finite one by zero.
#pragma once

#include <cstdint>
#include <string>

#include "msvs/control/base_servo.hpp"

namespace msvs {

enum SafetyCause : std::uint32_t {
  kSafetyOk = 0,
  kSafetyFrameStale = 1u << 0,
  kSafetyBaseNotReady = 1u << 1,
  kSafetyDivergence = 1u << 2,
  kSafetyNonFinite = 1u << 3,
  kSafetyEstop = 1u << 4,
  kSafetyStageError = 1u << 5,
};
std::string safety_cause_names(std::uint32_t causes);

struct SafetyConfig {
  std::int64_t frame_stale_ns = 500'000'000;
  int divergence_cycles = 20;
  double divergence_ratio = 1.5;
  double divergence_margin = 0.01;  // ... and at least this much above it (rmse on [0,1] intensities)
  double rmse_smoothing = 0.2;      // EMA weight of the newest error
};

struct SafetyInputs {
  std::int64_t now_ns = 0;
  std::int64_t last_good_frame_ns = -1;  // -1: never
  bool base_ready = false;
  bool servoing = false;  // divergence is watched only while servoing
  double rmse = 0;        // photometric error of this cycle (servoing only)
  bool rmse_valid = false;
  bool estop = false;
};

class SafetyMonitor {
 public:
  explicit SafetyMonitor(const SafetyConfig& cfg = {}) : cfg_(cfg) {}
  void configure(const SafetyConfig& cfg) { cfg_ = cfg; }
  [[nodiscard]] const SafetyConfig& config() const { return cfg_; }
  // Starts a new servoing run (divergence history cleared).
  void reset();
  // Causes active now (kSafetyOk when none).
  std::uint32_t check(const SafetyInputs& in);
  [[nodiscard]] double smoothed_rmse() const { return ema_; }
  [[nodiscard]] int rising_cycles() const { return rising_; }

 private:
  SafetyConfig cfg_;
  double ema_ = -1, min_ema_ = -1;
  int rising_ = 0;
};

// Saturates to the limits and zeroes a non-finite command; true when the command was non-finite.
bool sanitize(BaseCommand& c, const BaseLimits& lim);

}  // namespace msvs
