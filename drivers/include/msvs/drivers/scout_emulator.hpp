// Emulated AgileX SCOUT MINI: speaks protocol V2 as the base does (AgileX's SCOUT MINI user manual and ugv_sdk;
// docs/robot-link.md), pure like the driver (frames and time in, frames out), so the same code runs in unit tests over
// a loopback bus and as the static `msvs-scout-emu` peer on vcan in the HIL VM.
//
// Behaviour: starts in standby and ignores motion until 0x421 selects CAN mode; a motion command
// lapses after 500 ms (treated as zero); skid-steer kinematics with the SCOUT MINI's speed limits
// and acceleration limits; publishes 0x211 every 100 ms, 0x221/0x251-0x254/0x311 every 20 ms and
// 0x261-0x264 every 100 ms, with a rolling counter in 0x211; answers version requests on 0x411
// (binary reply on 0x41A) and 0x4A1 (ASCII reply on 0x4A1). Fault injection: e-stop, battery
// fault, RC override (RC takes authority: mode 3, CAN commands ignored), RC link lost, motor driver
// fault, feedback silence. The odometry may differ from the truth (EmulatorConfig::odometry: scale,
// slip, noise), as a real base's does.
//
// Assumptions where the sources are silent (stated, not facts): motors 1-2 drive the right side,
// 3-4 the left; 4.3:1 gearing (WRD) and 4096 encoder pulses per motor turn; acceleration limits
// 1.5 m/s^2 and 3 rad/s^2; RC override released -> standby (the host must select CAN again).
#pragma once

#include <cstdint>
#include <vector>

#include "msvs/drivers/agilex_v2.hpp"
#include "msvs/drivers/odometry_errors.hpp"
#include "msvs/hal/can.hpp"

namespace msvs::agilex {

struct EmulatorConfig {
  double track_m = 0.49;           // URDF
  double wheel_radius_m = 0.0875;  // URDF
  double gear_ratio = 4.3;         // WRD
  double pulses_per_motor_rev = 4096;
  Limits limits{};
  double max_linear_accel = 1.5;
  double max_angular_accel = 3.0;
  std::int64_t command_timeout_ns = 500'000'000;
  std::int64_t system_period_ns = 100'000'000;
  std::int64_t fast_period_ns = 20'000'000;
  std::int64_t slow_period_ns = 100'000'000;
  double battery_v = 25.2;
  // The odometry against the truth (drivers/odometry_errors.hpp; default: perfect).
  OdometryErrors odometry{};
};

struct EmulatorFaults {
  bool estop = false;
  bool battery_fault = false;
  bool rc_override = false;
  bool rc_lost = false;
  bool motor_fault = false;
  bool silence = false;  // publish nothing (commands still obeyed)
};

struct EmulatorCounters {
  std::uint64_t rx = 0;
  std::uint64_t commands_accepted = 0;
  std::uint64_t commands_ignored = 0;  // motion frames while not allowed to move
  std::uint64_t mode_requests = 0;
  std::uint64_t error_clears = 0;
  std::uint64_t version_requests = 0;
  std::uint64_t undecodable = 0;
  std::uint64_t tx = 0;
};

struct GroundTruth {
  double x_m = 0, y_m = 0, yaw_rad = 0;  // true pose in the start frame (REP-103)
  double v_mps = 0, w_radps = 0;         // true body velocities
  double left_m = 0, right_m = 0;        // wheel distances (the encoders')
  double wheel_v = 0, wheel_w = 0;       // the drive's velocities (what the encoders measure)
};

class ScoutMiniEmulator {
 public:
  explicit ScoutMiniEmulator(const EmulatorConfig& cfg = {});
  void start(std::int64_t now_ns);
  void on_frame(const CanFrame& f, std::int64_t now_ns);
  // Integrates to `now` and appends the feedback frames that fall due.
  void step(std::int64_t now_ns, std::vector<CanFrame>& out);
  [[nodiscard]] std::int64_t next_deadline() const;

  EmulatorFaults& faults() { return faults_; }
  [[nodiscard]] const GroundTruth& truth() const { return truth_; }
  // Simulation only: place the base (a person carrying the robot); velocities drop to zero.
  void teleport(double x_m, double y_m, double yaw_rad);
  [[nodiscard]] ControlMode mode() const { return mode_; }
  [[nodiscard]] const EmulatorCounters& counters() const { return counters_; }
  // Last motion command received (as decoded) and when (-1: never).
  [[nodiscard]] const MotionCommand& last_command() const { return last_cmd_; }
  [[nodiscard]] std::int64_t last_command_ns() const { return last_cmd_ns_; }

 private:
  void integrate(std::int64_t now_ns);
  [[nodiscard]] bool may_move(std::int64_t now_ns) const;
  void publish_fast(std::vector<CanFrame>& out);
  void publish_slow(std::vector<CanFrame>& out);
  void publish_system(std::vector<CanFrame>& out);

  EmulatorConfig cfg_;
  EmulatorFaults faults_{};
  EmulatorCounters counters_{};
  GroundTruth truth_{};
  ControlMode mode_ = ControlMode::kStandby;
  MotionCommand last_cmd_{};
  std::int64_t last_cmd_ns_ = -1;
  std::int64_t t_ = 0;
  std::int64_t next_system_ = 0, next_fast_ = 0, next_slow_ = 0;
  std::uint8_t counter_ = 0;
  bool rc_was_on_ = false;
  std::vector<CanFrame> pending_replies_;
  OdometryErrorModel odom_;
};

}  // namespace msvs::agilex
