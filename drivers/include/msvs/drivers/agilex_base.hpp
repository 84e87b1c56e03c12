// SCOUT MINI base driver as an explicit state machine over the AgileX V2 codec. Pure: frames and the
// monotonic time come in as arguments, frames to send go out; BaseLink (below) wires it to a CanBus.
//
//   kDetecting --V2 frame (0x221/0x241) seen--> kEnabling --0x211 says CAN mode--> kReady
//   kDetecting --V1 frame (0x151) or timeout--> kUnsupported (never sends motion)
//   kEnabling  --no confirmation within enable_timeout--> kFault (kEnableTimeout)
//   kReady     --fault (e-stop, battery, RC override/loss, motor driver, stale feedback, bus-off)--> kFault
//   kFault     --clear_errors() and every cause gone--> kEnabling
//
// In every state but kReady the driver sends zero motion (once it knows the base speaks V2), at the
// command rate: safety never relies on the base's own 500 ms command timeout (the SCOUT MINI
// user manual's CAN protocol section). Feedback is stale when a stream has been silent for `stale_periods` of its
// period; next_deadline() includes those instants so a caller that sleeps until then reacts on time.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "msvs/drivers/agilex_v2.hpp"
#include "msvs/hal/can.hpp"

namespace msvs::agilex {

enum class BaseState { kDetecting, kEnabling, kReady, kFault, kUnsupported };
const char* to_string(BaseState s);

// Fault causes (bit set).
enum Fault : std::uint32_t {
  kFaultNone = 0,
  kFaultEstop = 1u << 0,
  kFaultBatteryFault = 1u << 1,
  kFaultRcLost = 1u << 2,
  kFaultRcOverride = 1u << 3,  // base reports a control mode other than CAN after we enabled it
  kFaultMotorDriver = 1u << 4,
  kFaultSystemException = 1u << 5,
  kFaultFeedbackStale = 1u << 6,
  kFaultBusOff = 1u << 7,
  kFaultEnableTimeout = 1u << 8,
};
std::string fault_names(std::uint32_t faults);

// Feedback streams whose freshness is tracked.
enum Stream : int { kStreamSystem = 0, kStreamMotion, kStreamOdometry, kStreamMotorHigh, kStreamCount };

struct BaseConfig {
  std::int64_t detect_timeout_ns = 2'000'000'000;
  std::int64_t enable_timeout_ns = 2'000'000'000;
  std::int64_t enable_retry_ns = 100'000'000;   // resend 0x421 while enabling
  std::int64_t command_period_ns = 20'000'000;  // 50 Hz motion frames (SC2)
  std::array<std::int64_t, kStreamCount> stream_period_ns{100'000'000, 20'000'000, 20'000'000, 20'000'000};
  int stale_periods = 3;
  std::int64_t command_max_age_ns = 200'000'000;  // a set_command older than this is treated as zero
  Limits limits{};
  bool battery_warning_is_fault = false;
  std::uint8_t control_mode_dlc = 1;  // 1 per the manual; 8 as the SDK and PX4 send
};

struct BaseFeedback {
  SystemState system{};
  MotionState motion{};
  Odometry odometry{};
  std::array<MotorHighSpeed, 4> motor_high{};
  std::array<MotorLowSpeed, 4> motor_low{};
  RcState rc{};
  VersionResponse version{};
  std::string version_text;
  bool have_system = false;
  bool have_odometry = false;
};

struct BaseCounters {
  std::uint64_t frames = 0;  // every frame offered to on_frame
  std::uint64_t decoded = 0;
  std::uint64_t unknown_id = 0;  // not an AgileX V2 frame (counted, not fatal)
  std::uint64_t bad_dlc = 0;
  std::uint64_t bad_format = 0;
  std::uint64_t not_data = 0;      // error, RTR or extended frames
  std::uint64_t counter_gaps = 0;  // system-state rolling counter jumps
  std::uint64_t motion_sent = 0;
  std::uint64_t mode_requests = 0;
  std::uint64_t error_clears = 0;
  std::uint64_t fault_entries = 0;
};

class ScoutMiniBase {
 public:
  explicit ScoutMiniBase(const BaseConfig& cfg = {});

  // Call once at start (the detection window runs from here).
  void start(std::int64_t now_ns);
  // Feed every received frame (data or error), in order. A frame's content (e-stop, RC, motor
  // faults, the mode's confirmation) takes effect at once; silence and timeouts are judged in poll(),
  // so feed what is queued before polling.
  void on_frame(const CanRx& rx);
  // Bus-level state from the CanBus counters.
  void on_bus(const CanStats& stats, std::int64_t now_ns);
  // The desired twist (m/s, rad/s); clamped to the limits when encoded. Ignored unless kReady.
  void set_command(double linear_mps, double angular_radps, std::int64_t now_ns);
  // Ask the base to clear its errors (0x441 0x00) and leave kFault when every cause is gone.
  void clear_errors(std::int64_t now_ns);
  // Version query on both IDs (0x411 and 0x4A1); replies land in feedback().
  void request_version();

  // Frames due at `now` are appended to `out` (capacity reused by the caller).
  void poll(std::int64_t now_ns, std::vector<CanFrame>& out);
  // The next instant poll() has something to do or a staleness check falls due.
  [[nodiscard]] std::int64_t next_deadline() const;

  [[nodiscard]] BaseState state() const { return state_; }
  // When the current state was entered (monotonic ns).
  [[nodiscard]] std::int64_t state_since() const { return state_since_; }
  [[nodiscard]] std::uint32_t faults() const { return faults_; }
  [[nodiscard]] const BaseFeedback& feedback() const { return fb_; }
  [[nodiscard]] const BaseCounters& counters() const { return counters_; }
  // Age of a feedback stream at `now` (-1 when never seen).
  [[nodiscard]] std::int64_t age_ns(Stream s, std::int64_t now_ns) const;
  // The command last sent in a motion frame (zero when not kReady).
  [[nodiscard]] const MotionCommand& last_sent() const { return last_sent_; }
  [[nodiscard]] const std::string& last_decode_error() const { return last_decode_error_; }
  [[nodiscard]] const BaseConfig& config() const { return cfg_; }

 private:
  void enter(BaseState s, std::int64_t now_ns);
  void raise(std::uint32_t faults, std::int64_t now_ns);
  // judge_time: also the time-based causes (a silent stream, the detection and enable timeouts).
  void evaluate(std::int64_t now_ns, bool judge_time);
  [[nodiscard]] std::uint32_t active_causes(std::int64_t now_ns, bool judge_time = true) const;
  [[nodiscard]] std::int64_t stale_deadline(Stream s) const;

  BaseConfig cfg_;
  BaseState state_ = BaseState::kDetecting;
  std::uint32_t faults_ = 0;
  std::int64_t state_since_ = 0;
  std::int64_t next_motion_ = 0;
  std::int64_t next_mode_request_ = 0;
  std::array<std::int64_t, kStreamCount> last_rx_{-1, -1, -1, -1};
  bool v2_seen_ = false;
  bool v1_seen_ = false;
  bool bus_off_ = false;
  bool clear_pending_ = false;
  bool version_pending_ = false;
  MotionCommand wanted_{};
  std::int64_t wanted_at_ = -1;
  MotionCommand last_sent_{};
  BaseFeedback fb_{};
  BaseCounters counters_{};
  std::string last_decode_error_;
  int last_counter_ = -1;
};

// Wires a ScoutMiniBase to a CanBus: drains received frames until the machine's next deadline (or
// `until`), then sends what is due. The firmware or a test owns the thread that calls it.
class BaseLink {
 public:
  BaseLink(CanBus& bus, ScoutMiniBase& base) : bus_(bus), base_(base) { out_.reserve(16); }
  // Runs until `until_mono_ns`; returns a runtime error only when the bus itself fails.
  Status spin_until(std::int64_t until_mono_ns, const Clock& clock);
  [[nodiscard]] std::uint64_t send_full() const { return send_full_; }

 private:
  CanBus& bus_;
  ScoutMiniBase& base_;
  std::vector<CanFrame> out_;
  std::uint64_t send_full_ = 0;
};

}  // namespace msvs::agilex
