#include "msvs/drivers/sim_can_bus.hpp"

#include <linux/can/error.h>

#include <algorithm>
#include <thread>

namespace msvs {

SimulatedCanBus::SimulatedCanBus(const Clock& clock, const agilex::EmulatorConfig& cfg) : clock_(clock), emu_(cfg) {
  emu_.start(clock.now_ns());
  scratch_.reserve(32);
}

void SimulatedCanBus::step_locked(std::int64_t now) {
  scratch_.clear();
  emu_.step(now, scratch_);
  for (const CanFrame& f : scratch_) {
    if (to_host_.size() >= 256) {
      ++stats_.overflow;  // as a kernel receive queue would drop
      continue;
    }
    to_host_.push_back(f);
  }
}

Result<SendOutcome> SimulatedCanBus::send(const CanFrame& frame, std::int64_t) {
  std::lock_guard<PiMutex> l(m_);
  const std::int64_t now = clock_.now_ns();
  step_locked(now);
  emu_.on_frame(frame, now);
  ++stats_.tx;
  return SendOutcome::kSent;
}

Result<std::optional<CanRx>> SimulatedCanBus::receive(std::int64_t deadline) {
  for (;;) {
    std::int64_t wake = 0;
    {
      std::lock_guard<PiMutex> l(m_);
      const std::int64_t now = clock_.now_ns();
      step_locked(now);
      if (!to_host_.empty()) {
        CanRx rx;
        rx.frame = to_host_.front();
        to_host_.pop_front();
        rx.mono_time_ns = now;
        ++stats_.rx;
        return std::optional<CanRx>(rx);
      }
      if (now >= deadline) return std::optional<CanRx>{};
      wake = std::min(deadline, emu_.next_deadline());
    }
    const std::int64_t d = wake - clock_.now_ns();
    if (d > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<std::int64_t>(d, 5'000'000)));
  }
}

Status SimulatedCanBus::set_filters(std::span<const CanFilter>) { return ok_status(); }

CanStats SimulatedCanBus::stats() const {
  std::lock_guard<PiMutex> l(m_);
  return stats_;
}

agilex::GroundTruth SimulatedCanBus::truth() const {
  std::lock_guard<PiMutex> l(m_);
  return emu_.truth();
}

void SimulatedCanBus::teleport(double x, double y, double yaw) {
  std::lock_guard<PiMutex> l(m_);
  emu_.teleport(x, y, yaw);
}

void SimulatedCanBus::set_faults(const agilex::EmulatorFaults& f) {
  std::lock_guard<PiMutex> l(m_);
  emu_.faults() = f;
}

void SimulatedCanBus::inject_bus_off() {
  std::lock_guard<PiMutex> l(m_);
  CanFrame e;
  e.error = true;
  e.id = CAN_ERR_BUSOFF;
  e.dlc = 8;
  to_host_.push_back(e);
  ++stats_.bus_off;
}

}  // namespace msvs
