// An in-process CAN bus with the emulated SCOUT MINI behind it: `can.interface = "sim"` of
// `msvs run`, for desk runs without a kernel CAN stack. Frames go through the real V2 codec in both
// directions (the driver cannot tell it from a bus); the emulator is stepped on the monotonic clock
// whenever the bus is used. Thread-safe: the CAN thread sends and receives, the simulated camera
// reads the true pose.
#pragma once

#include <deque>
#include <mutex>

#include "msvs/drivers/pi_mutex.hpp"
#include "msvs/drivers/scout_emulator.hpp"
#include "msvs/hal/can.hpp"

namespace msvs {

class SimulatedCanBus final : public CanBus {
 public:
  SimulatedCanBus(const Clock& clock, const agilex::EmulatorConfig& cfg = {});
  Result<SendOutcome> send(const CanFrame& frame, std::int64_t deadline_mono_ns) override;
  Result<std::optional<CanRx>> receive(std::int64_t deadline_mono_ns) override;
  Status set_filters(std::span<const CanFilter> filters) override;
  [[nodiscard]] CanStats stats() const override;
  [[nodiscard]] const char* name() const override { return "sim"; }

  [[nodiscard]] agilex::GroundTruth truth() const;
  void teleport(double x_m, double y_m, double yaw_rad);
  // Fault injection (tests): the base goes silent / e-stop.
  void set_faults(const agilex::EmulatorFaults& f);
  // The controller reports bus-off (an error frame, as SocketCAN delivers it); the bus is up again
  // with the next frame that gets through, as after the controller's automatic restart.
  void inject_bus_off();

 private:
  void step_locked(std::int64_t now);
  const Clock& clock_;
  mutable PiMutex m_;  // shared with the SCHED_FIFO CAN thread
  agilex::ScoutMiniEmulator emu_;
  std::deque<CanFrame> to_host_;
  std::vector<CanFrame> scratch_;
  CanStats stats_{};
};

}  // namespace msvs
