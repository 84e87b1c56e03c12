// The SCOUT MINI driver on its own thread (`msvs run`): the loop hands over commands and reads
// snapshots; the thread sends the 50 Hz commands, takes the feedback, judges its freshness and keeps
// dead-reckoned odometry with its history for latency compensation.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "msvs/drivers/agilex_base.hpp"
#include "msvs/drivers/pi_mutex.hpp"
#include "msvs/hal/can.hpp"
#include "odom_history.hpp"
#include "servo_loop.hpp"
#include "spsc_ring.hpp"
#include "thread_class.hpp"

namespace msvs {

// The base and its bus for telemetry (/msvs/base).
struct BaseTelemetry {
  const char* state = "unknown";
  std::uint32_t faults = 0;
  std::string fault_names;
  bool have_system = false;
  double battery_v = 0;
  int control_mode = 0, vehicle_state = 0;
  double v_measured = 0, w_measured = 0, v_sent = 0, w_sent = 0;
  CanStats bus{};
  std::uint64_t decoded = 0, unknown_id = 0, bad_dlc = 0, bad_format = 0, fault_entries = 0;
};

class CanWorker final : public BaseCommander {
 public:
  CanWorker(CanBus& bus, const agilex::BaseConfig& cfg, const Clock& clock) : bus_(bus), base_(cfg), clock_(clock) {
    out_.reserve(16);
  }
  ~CanWorker() override { stop(); }
  CanWorker(const CanWorker&) = delete;
  CanWorker& operator=(const CanWorker&) = delete;

  // The thread runs in `cls` (thread_class.hpp): SCHED_FIFO above the loop where allowed, so the
  // 50 Hz commands, the feedback freshness and the command-age cut-off never wait for a fusion stage.
  void start(const ThreadClass& cls);
  // Joins the thread; its last word on the bus is a zero command.
  void stop();
  // The thread's scheduling as granted (after start()).
  [[nodiscard]] const std::string& sched() const { return sched_; }

  void command(double v, double w, std::int64_t now) override;
  void allow_teleop(bool allowed, std::int64_t now) override;
  // A teleoperation twist, valid until `expires_ns`: sent at once when the loop allows it (IDLE),
  // refused (false) otherwise. The CAN thread zeroes it at expiry; teleop_end() at once.
  bool teleop(double v, double w, std::int64_t now_ns, std::int64_t expires_ns);
  void teleop_end(std::int64_t now_ns);
  struct TeleopCounters {
    std::uint64_t accepted = 0, refused = 0, expired = 0;
    bool allowed = false, active = false;
  };
  [[nodiscard]] TeleopCounters teleop_counters() const;
  [[nodiscard]] BaseSnapshot snapshot(std::int64_t) const override;
  void clear_errors(std::int64_t now) override;
  [[nodiscard]] std::optional<OdomSample> odometry_at(std::int64_t t) const override;

  [[nodiscard]] std::uint64_t heartbeat() const { return beat_.load(); }
  // The bus tap (log.candump): every frame sent and received, for the operator thread to drain.
  void enable_tap() { tap_on_ = true; }
  SpscRing<CanRx, 4096>& tap() { return tap_; }
  [[nodiscard]] const std::string& error() const { return err_; }
  // Bus and driver counters, the base's state and the last twist sent and measured (console `can`).
  [[nodiscard]] std::string report() const;
  [[nodiscard]] BaseTelemetry telemetry() const;

 private:
  void run();
  bool take(std::int64_t deadline);
  void integrate(std::int64_t t);

  std::int64_t odom_t_ = 0;
  double ox_ = 0, oy_ = 0, oyaw_ = 0;
  OdomHistory history_;

  CanBus& bus_;
  agilex::ScoutMiniBase base_;
  const Clock& clock_;
  mutable PiMutex m_;  // shared with the SCHED_FIFO CAN thread
  std::vector<CanFrame> out_;
  std::thread t_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> beat_{0};
  std::string err_;
  std::string sched_;
  std::atomic<bool> started_{false};
  bool tap_on_ = false;
  SpscRing<CanRx, 4096> tap_;
  // Teleoperation, under m_: allowed by the loop until (renewed every cycle), the twist's expiry
  // (0: none active).
  std::int64_t teleop_allowed_until_ = 0;
  std::int64_t teleop_until_ = 0;
  TeleopCounters teleop_{};
};

}  // namespace msvs
