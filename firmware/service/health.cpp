#include "health.hpp"

namespace msvs {

void HealthMonitor::check(const HealthSample& s, std::vector<std::string>& notes) {
  const bool loop_ok = s.loop_cycles > last_cycles_;
  const bool can_ok = s.can_beats > last_beats_;
  const bool cam_ok = s.last_frame_ns > 0 && s.now_ns - s.last_frame_ns < kCameraSilenceNs;
  healthy_ = loop_ok && can_ok && cam_ok;
  last_cycles_ = s.loop_cycles;
  last_beats_ = s.can_beats;
  last_check_ns_ = s.now_ns;
  if (healthy_ && !ready_sent_) {
    notes.push_back("READY=1\nSTATUS=" + std::string(to_string(s.state)));
    ready_sent_ = true;
  }
  if (s.state != last_state_ || !healthy_) {
    std::string st = std::string("STATUS=") + to_string(s.state);
    if (!healthy_)
      st += " (unhealthy: loop " + std::to_string(int{loop_ok}) + " can " + std::to_string(int{can_ok}) + " camera " +
            std::to_string(int{cam_ok}) + ")";
    notes.push_back(st);
    last_state_ = s.state;
  }
}

void HealthMonitor::ping(std::int64_t now_ns, std::vector<std::string>& notes) {
  if (healthy_ && ping_period_ns_ > 0 && now_ns - last_ping_ns_ > ping_period_ns_) {
    notes.emplace_back("WATCHDOG=1");
    last_ping_ns_ = now_ns;
  }
}

}  // namespace msvs
