// AgileX CAN protocol V2 (SCOUT MINI and relatives) as a pure codec: typed messages <-> CAN frames.
// Facts (AgileX's SCOUT MINI user manual and ugv_sdk; docs/robot-link.md): 500 kbit/s, 11-bit IDs, big-endian
// fields, no checksum, rolling counters in byte 7. Where the sources disagree (fault bits of 0x211,
// DLC of 0x421/0x441, version reply on 0x41A vs 0x4A1) the raw bytes are kept and both readings are
// offered; nothing is thrown away on decode.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <variant>

#include "msvs/hal/can.hpp"
#include "msvs/hal/status.hpp"

namespace msvs::agilex {

// Identifiers (the user manual's frame table).
inline constexpr std::uint32_t kIdMotionCommand = 0x111;
inline constexpr std::uint32_t kIdLightCommand = 0x121;
inline constexpr std::uint32_t kIdSystemState = 0x211;
inline constexpr std::uint32_t kIdMotionState = 0x221;
inline constexpr std::uint32_t kIdLightState = 0x231;
inline constexpr std::uint32_t kIdRcState = 0x241;
inline constexpr std::uint32_t kIdMotorHighSpeedBase = 0x251;  // 0x251..0x254
inline constexpr std::uint32_t kIdMotorLowSpeedBase = 0x261;   // 0x261..0x264
inline constexpr std::uint32_t kIdOdometry = 0x311;
inline constexpr std::uint32_t kIdVersionRequest = 0x411;
inline constexpr std::uint32_t kIdVersionResponse = 0x41A;
inline constexpr std::uint32_t kIdVersionText = 0x4A1;  // newer SDK: request (DLC 1) and ASCII reply
inline constexpr std::uint32_t kIdControlMode = 0x421;
inline constexpr std::uint32_t kIdErrorClear = 0x441;
inline constexpr std::uint32_t kIdV1MotionFeedback = 0x151;  // protocol V1 only (detection)

// SCOUT MINI limits (the user manual's physical parameters; ugv_sdk's limits 3.0 m/s, 2.5235 rad/s).
struct Limits {
  double max_linear_mps = 3.0;
  double max_angular_radps = 2.5235;
  double max_lateral_mps = 2.0;
  double max_steering_rad = 0.0;  // skid-steer: no steering
};

enum class ControlMode : std::uint8_t { kStandby = 0, kCan = 1, kUart = 2, kRc = 3 };
enum class VehicleState : std::uint8_t { kNormal = 0, kEstop = 1, kException = 2 };

// 0x111. Velocities in SI units; encoded as int16 mm/s and 0.001 rad/s, rounded, saturated.
struct MotionCommand {
  double linear_mps = 0;
  double angular_radps = 0;  // REP-103: positive turns counter-clockwise
  double lateral_mps = 0;    // Mini Omni only [S]
  double steering_rad = 0;   // Ackermann only [S]
};

// 0x121 / 0x231 share a layout.
struct Lights {
  bool enable = false;
  std::uint8_t front_mode = 0;  // 0 off, 1 on, 2 breathing, 3 custom
  std::uint8_t front_brightness = 0;
  std::uint8_t rear_mode = 0;
  std::uint8_t rear_brightness = 0;
  std::uint8_t counter = 0;
};
struct LightCommand : Lights {};
struct LightState : Lights {};

// 0x211 with every byte kept.
struct SystemState {
  std::uint8_t vehicle_state = 0;  // VehicleState
  std::uint8_t control_mode = 0;   // ControlMode
  double battery_v = 0;            // 0.1 V units on the wire
  std::uint8_t fault_byte4 = 0;
  std::uint8_t byte5 = 0;
  std::uint8_t byte6 = 0;
  std::uint8_t counter = 0;

  // SCOUT 2.0 V2 manual reading (byte 4): bit0 battery fault, bit1 battery warning, bit2 RC lost.
  [[nodiscard]] bool sc2_battery_fault() const { return (fault_byte4 & 0x01) != 0; }
  [[nodiscard]] bool sc2_battery_warning() const { return (fault_byte4 & 0x02) != 0; }
  [[nodiscard]] bool sc2_rc_lost() const { return (fault_byte4 & 0x04) != 0; }
  // ugv_sdk reading [S]: 16-bit word byte4<<8 | byte5.
  [[nodiscard]] std::uint16_t sdk_error_word() const { return static_cast<std::uint16_t>((fault_byte4 << 8) | byte5); }
};

// 0x221.
struct MotionState {
  double linear_mps = 0;
  double angular_radps = 0;
  double lateral_mps = 0;
  double steering_rad = 0;
};

// 0x251..0x254.
struct MotorHighSpeed {
  int motor = 0;  // 0..3
  std::int16_t rpm = 0;
  double current_a = 0;  // signed 0.1 A
  std::int32_t pulses = 0;
};

// 0x261..0x264.
struct MotorLowSpeed {
  int motor = 0;
  double driver_voltage_v = 0;
  std::int16_t driver_temp_c = 0;
  std::int8_t motor_temp_c = 0;
  std::uint8_t driver_state = 0;  // SC2: bit0 low supply, bit1 motor over-temp, bit2 over-current,
                                  // bit3 driver over-temp, bit4 CAN lost; SDK masks differ [S]
  [[nodiscard]] bool any_fault() const { return (driver_state & 0x1F) != 0; }
};

// 0x311: wheel distances in mm.
struct Odometry {
  std::int32_t left_mm = 0;
  std::int32_t right_mm = 0;
};

// 0x241 [S].
struct RcState {
  std::uint8_t swa = 0, swb = 0, swc = 0, swd = 0;  // raw 2-bit fields: 0b10 up, 0b01 middle, 0b11 down
  std::array<std::int8_t, 4> sticks{};              // right-h, right-v, left-v, left-h
  std::int8_t vra = 0;
  std::uint8_t counter = 0;
};

// 0x421. The manual sends DLC 1; the SDK and PX4 send DLC 8 with zeros (both are decoded).
struct ControlModeSelect {
  ControlMode mode = ControlMode::kCan;
  std::uint8_t dlc = 1;
};

// 0x441. SCOUT 2.0 codes: 0x00 all, 0x01..0x04 motor n.
struct ErrorClear {
  std::uint8_t code = 0x00;
  std::uint8_t dlc = 1;
};

// 0x411 (manual) or 0x4A1 (newer SDK), DLC 1, byte 0 = 0x01.
struct VersionRequest {
  bool text_id = false;  // true: 0x4A1
  std::uint8_t dlc = 1;
};

// 0x41A: four uint16 (major<<8 | minor).
struct VersionResponse {
  std::uint16_t controller_hw = 0, driver_hw = 0, controller_sw = 0, driver_sw = 0;
};

// 0x4A1 DLC 8: one chunk of ASCII version text (non-printables kept raw here).
struct VersionText {
  std::array<char, 8> chunk{};
};

using Message =
    std::variant<MotionCommand, LightCommand, SystemState, MotionState, LightState, RcState, MotorHighSpeed,
                 MotorLowSpeed, Odometry, ControlModeSelect, ErrorClear, VersionRequest, VersionResponse, VersionText>;

// Encoding. Out-of-range values saturate (motion against `limits`, then to int16); NaN encodes 0.
CanFrame encode(const MotionCommand& m, const Limits& limits = {});
CanFrame encode(const LightCommand& m);
CanFrame encode(const LightState& m);
CanFrame encode(const SystemState& m);
CanFrame encode(const MotionState& m);
CanFrame encode(const RcState& m);
CanFrame encode(const MotorHighSpeed& m);
CanFrame encode(const MotorLowSpeed& m);
CanFrame encode(const Odometry& m);
CanFrame encode(const ControlModeSelect& m);
CanFrame encode(const ErrorClear& m);
CanFrame encode(const VersionRequest& m);
CanFrame encode(const VersionResponse& m);
CanFrame encode(const VersionText& m);

enum class DecodeError { kUnknownId, kBadDlc, kBadFormat, kNotData };
struct DecodeFailure {
  DecodeError kind;
  std::string message;  // names the ID and what is wrong
};

// Decode one frame. Never throws, never reads past the DLC; a frame whose DLC does not match the
// reference is rejected (kBadDlc), as are extended, RTR and error frames (kNotData).
std::variant<Message, DecodeFailure> decode(const CanFrame& f);

// Human-readable frame, candump style: "111#0096000000000000".
std::string to_string(const CanFrame& f);

}  // namespace msvs::agilex
