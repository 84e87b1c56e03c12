#include "camera_worker.hpp"

#include <chrono>
#include <sstream>

namespace msvs {

std::string CameraWorker::report() const {
  std::lock_guard<std::mutex> l(m_);
  std::ostringstream o;
  o << "camera: frames " << h_.frames << " good " << h_.good << " dropped " << h_.dropped << " duplicated "
    << h_.duplicated << " truncated " << h_.truncated << " late " << h_.late << " saturated " << h_.saturated
    << " reconnects " << h_.reconnects << " transport_errors " << st_.transport_errors
    << (st_.connected ? " connected" : " disconnected");
  o << "\nexposure " << st_.exposure_ms << " ms, level " << st_.mean_level << ", auto-exposure changes "
    << st_.exposure_changes << ", held back " << h_.exposure;
  if (!st_.last_error.empty()) o << "\nlast error: " << st_.last_error;
  return o.str();
}

void CameraWorker::run() {
  std::int64_t next = clock_.now_ns();
  while (!stop_) {
    const std::int64_t now = clock_.now_ns();
    auto r = svc_.next(buf_[static_cast<std::size_t>(write_)], now, now + 100'000'000);
    const bool good = r.ok() && *r;
    if (good) {
      stamp_[static_cast<std::size_t>(write_)] = svc_.last_frame().timestamp_ns;
      seq_[static_cast<std::size_t>(write_)] = svc_.last_frame().sequence;
      write_ = latest_.exchange(write_ | kFresh, std::memory_order_acq_rel) & 3;
      frames_.fetch_add(1);
      last_ns_.store(clock_.now_ns());
    }
    {
      std::lock_guard<std::mutex> l(m_);
      h_ = svc_.health();
      st_ = svc_.status();
      if (!r.ok()) st_.last_error = r.error().message;
    }
    if (pace_) {
      next += period_ns_;
      const std::int64_t t = clock_.now_ns();
      if (next < t) next = t;
      std::this_thread::sleep_for(std::chrono::nanoseconds(next - t));
    } else if (!good && !svc_.status().connected) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));  // reconnect back-off
    }
  }
}

}  // namespace msvs
