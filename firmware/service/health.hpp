// The service's health for systemd (`msvs run`, operator thread): the loop, the CAN thread and the
// camera must each make progress. No threads and no clock of its own: the operator thread passes the
// time and the counters, and sends what comes back with sd_notify (READY=1 once healthy, STATUS= on
// a state change or while unhealthy, WATCHDOG=1 at half the unit's WatchdogSec while healthy, so a
// stalled stage lets systemd restart the service).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "servo_loop.hpp"

namespace msvs {

struct HealthSample {
  std::int64_t now_ns = 0;
  std::uint64_t loop_cycles = 0;    // cycles the loop has run
  std::uint64_t can_beats = 0;      // passes of the CAN thread
  std::int64_t last_frame_ns = -1;  // the camera thread's last good frame (-1: none yet)
  LoopState state = LoopState::kIdle;
};

class HealthMonitor {
 public:
  static constexpr std::int64_t kCheckPeriodNs = 1'000'000'000;
  static constexpr std::int64_t kCameraSilenceNs = 2'000'000'000;

  // watchdog_usec: $WATCHDOG_USEC (0: no watchdog); start_ns: now.
  HealthMonitor(std::int64_t watchdog_usec, std::int64_t start_ns)
      : ping_period_ns_(watchdog_usec * 1000 / 2), last_check_ns_(start_ns) {}

  // True when a progress check is due (once a second).
  [[nodiscard]] bool check_due(std::int64_t now_ns) const { return now_ns - last_check_ns_ > kCheckPeriodNs; }
  // The progress check: each stage advanced since the last check, the camera spoke within 2 s.
  void check(const HealthSample& s, std::vector<std::string>& notes);
  // Every pass of the operator thread: the watchdog ping when one is due and the service is healthy.
  void ping(std::int64_t now_ns, std::vector<std::string>& notes);
  [[nodiscard]] bool healthy() const { return healthy_; }

 private:
  std::int64_t ping_period_ns_;
  std::int64_t last_check_ns_;
  std::int64_t last_ping_ns_ = 0;
  std::uint64_t last_cycles_ = 0, last_beats_ = 0;
  LoopState last_state_ = LoopState::kIdle;
  bool ready_sent_ = false;
  bool healthy_ = false;
};

}  // namespace msvs
