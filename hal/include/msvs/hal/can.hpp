// CAN bus interface (interface and value types only; SocketCAN lives in drivers/).
// Shaped after libcanard's media layer (OpenCyphal/libcanard, canard.h) and Zephyr's CAN API: a transmit with a
// deadline where a full queue is an outcome, not an error; a receive that carries the kernel's
// timestamp; per-bus counters that a console can print.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>

#include "msvs/hal/status.hpp"

namespace msvs {

struct CanFrame {
  std::uint32_t id = 0;  // 11-bit (or 29-bit when extended) identifier, no flag bits
  std::uint8_t dlc = 0;  // 0..8 (classic CAN)
  bool extended = false;
  bool rtr = false;
  bool error = false;  // an error frame reported by the controller (id holds CAN_ERR_* class bits)
  std::array<std::uint8_t, 8> data{};

  [[nodiscard]] std::span<const std::uint8_t> payload() const { return {data.data(), dlc}; }
};

struct CanRx {
  CanFrame frame;
  std::int64_t kernel_time_ns = 0;  // CLOCK_REALTIME stamp the kernel put on the frame (0 if none)
  std::int64_t mono_time_ns = 0;    // CLOCK_MONOTONIC when the driver took it from the socket
};

struct CanStats {
  std::uint64_t tx = 0;         // frames handed to the kernel
  std::uint64_t tx_full = 0;    // sends that met a full queue until their deadline (not errors)
  std::uint64_t rx = 0;         // data frames received
  std::uint64_t errors = 0;     // error frames received (any class)
  std::uint64_t overflow = 0;   // frames the kernel dropped because our receive queue was full
  std::uint64_t bus_off = 0;    // bus-off events
  std::uint64_t io_errors = 0;  // failed system calls other than "queue full"
  bool bus_off_now = false;     // latched until a frame is received again after a restart
};

struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;  // 0 accepts everything
};

enum class SendOutcome { kSent, kFull };

class CanBus {
 public:
  virtual ~CanBus() = default;
  // Queue one frame, waiting at most until `deadline_mono_ns` (CLOCK_MONOTONIC) for room.
  // kFull when the queue stayed full: the caller decides whether the frame still matters.
  virtual Result<SendOutcome> send(const CanFrame& frame, std::int64_t deadline_mono_ns) = 0;
  // Next received frame (data or error frame), waiting at most until the deadline; nullopt on timeout.
  virtual Result<std::optional<CanRx>> receive(std::int64_t deadline_mono_ns) = 0;
  // Accept only frames matching one of the filters (an empty list accepts all). Error frames are
  // always delivered.
  virtual Status set_filters(std::span<const CanFilter> filters) = 0;
  [[nodiscard]] virtual CanStats stats() const = 0;
  [[nodiscard]] virtual const char* name() const = 0;
};

// Monotonic time source (interface; the Linux clock lives in drivers/). Pure code takes `now` as an
// argument instead.
class Clock {
 public:
  virtual ~Clock() = default;
  [[nodiscard]] virtual std::int64_t now_ns() const = 0;
};

}  // namespace msvs
