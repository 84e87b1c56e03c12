// SocketCAN raw-socket bus (Linux): works unchanged on can0 (a real controller, e.g. gs_usb) and on
// vcan0. Non-blocking socket, kernel receive timestamps (SO_TIMESTAMPNS), kernel drop counter
// (SO_RXQ_OVFL), all controller error classes delivered as error frames, optional ID filters.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "msvs/hal/can.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct SocketCanOptions {
  bool receive_own = false;      // CAN_RAW_RECV_OWN_MSGS
  int receive_buffer_bytes = 0;  // SO_RCVBUF (0: kernel default)
};

class SocketCan final : public CanBus {
 public:
  static Result<std::unique_ptr<SocketCan>> open(const std::string& interface, const SocketCanOptions& opt = {});
  ~SocketCan() override;
  SocketCan(const SocketCan&) = delete;
  SocketCan& operator=(const SocketCan&) = delete;

  Result<SendOutcome> send(const CanFrame& frame, std::int64_t deadline_mono_ns) override;
  Result<std::optional<CanRx>> receive(std::int64_t deadline_mono_ns) override;
  Status set_filters(std::span<const CanFilter> filters) override;
  [[nodiscard]] CanStats stats() const override { return stats_; }
  [[nodiscard]] const char* name() const override { return interface_.c_str(); }
  [[nodiscard]] int fd() const { return fd_; }

 private:
  SocketCan(int fd, std::string interface) : fd_(fd), interface_(std::move(interface)) {}
  int fd_ = -1;
  std::string interface_;
  CanStats stats_{};
  std::uint32_t last_drop_count_ = 0;
};

// CLOCK_MONOTONIC and CLOCK_REALTIME in nanoseconds.
std::int64_t monotonic_ns();
std::int64_t realtime_ns();

class LinuxClock final : public Clock {
 public:
  [[nodiscard]] std::int64_t now_ns() const override { return monotonic_ns(); }
};

// One line of can-utils' `candump -l` log format ("(1700000000.123456) vcan0 111#0096000000000000"),
// which `canplayer -I` replays and `log2asc` converts. Error frames carry the CAN_ERR_FLAG in the ID.
std::string candump_log_line(const CanRx& rx, const std::string& interface);

// Appends received frames to a candump log file (the firmware or a test runs it on its own socket).
class CandumpWriter {
 public:
  static Result<std::unique_ptr<CandumpWriter>> open(const std::string& path, std::string interface);
  ~CandumpWriter();
  CandumpWriter(const CandumpWriter&) = delete;
  CandumpWriter& operator=(const CandumpWriter&) = delete;
  void write(const CanRx& rx);
  [[nodiscard]] std::uint64_t lines() const { return lines_; }

 private:
  CandumpWriter(std::FILE* f, std::string interface) : f_(f), interface_(std::move(interface)) {}
  std::FILE* f_ = nullptr;
  std::string interface_;
  std::uint64_t lines_ = 0;
};

}  // namespace msvs
