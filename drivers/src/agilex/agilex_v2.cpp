// AgileX protocol V2 codec. Byte layouts: AgileX's SCOUT MINI user manual and ugv_sdk; docs/robot-link.md (the manual's
// tables, checked against the SDK's parser P2). Big-endian fields are assembled with explicit shifts so the code is
// endian-neutral.
#include "msvs/drivers/agilex_v2.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace msvs::agilex {
namespace {

CanFrame frame(std::uint32_t id, std::uint8_t dlc) {
  CanFrame f;
  f.id = id;
  f.dlc = dlc;
  return f;
}

void put16(CanFrame& f, int at, std::int32_t v) {
  const auto u = static_cast<std::uint16_t>(v);
  f.data[static_cast<std::size_t>(at)] = static_cast<std::uint8_t>(u >> 8);
  f.data[static_cast<std::size_t>(at) + 1] = static_cast<std::uint8_t>(u & 0xFF);
}
void put32(CanFrame& f, int at, std::int32_t v) {
  const auto u = static_cast<std::uint32_t>(v);
  for (int i = 0; i < 4; ++i) f.data[static_cast<std::size_t>(at + i)] = static_cast<std::uint8_t>(u >> (24 - 8 * i));
}
std::uint16_t getu16(const CanFrame& f, int at) {
  return static_cast<std::uint16_t>((f.data[static_cast<std::size_t>(at)] << 8) |
                                    f.data[static_cast<std::size_t>(at) + 1]);
}
std::int16_t gets16(const CanFrame& f, int at) { return static_cast<std::int16_t>(getu16(f, at)); }
std::int32_t gets32(const CanFrame& f, int at) {
  std::uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u = (u << 8) | f.data[static_cast<std::size_t>(at + i)];
  return static_cast<std::int32_t>(u);
}

// value * scale rounded to the nearest integer, saturated to [-limit, limit] then to int16; NaN -> 0.
std::int16_t scaled16(double value, double scale, double limit) {
  if (!std::isfinite(value)) {
    if (std::isnan(value)) return 0;
    value = value > 0 ? limit : -limit;
  }
  if (limit > 0) value = std::clamp(value, -limit, limit);
  const double s = std::clamp(std::round(value * scale), double{std::numeric_limits<std::int16_t>::min()},
                              double{std::numeric_limits<std::int16_t>::max()});
  return static_cast<std::int16_t>(s);
}
std::int16_t scaled16(double value, double scale) {
  return scaled16(value, scale, std::numeric_limits<std::int16_t>::max() / scale);
}

CanFrame encode_lights(std::uint32_t id, const Lights& m) {
  CanFrame f = frame(id, 8);
  f.data[0] = m.enable ? 1 : 0;
  f.data[1] = m.front_mode;
  f.data[2] = m.front_brightness;
  f.data[3] = m.rear_mode;
  f.data[4] = m.rear_brightness;
  f.data[7] = m.counter;
  return f;
}
Lights decode_lights(const CanFrame& f) {
  Lights l;
  l.enable = f.data[0] != 0;
  l.front_mode = f.data[1];
  l.front_brightness = f.data[2];
  l.rear_mode = f.data[3];
  l.rear_brightness = f.data[4];
  l.counter = f.data[7];
  return l;
}

std::string hex_id(std::uint32_t id) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%03X", static_cast<unsigned>(id));
  return b;
}

DecodeFailure bad_dlc(const CanFrame& f, const char* what, const char* expected) {
  return {DecodeError::kBadDlc,
          "CAN frame " + hex_id(f.id) + " (" + what + ") has DLC " + std::to_string(f.dlc) + ", expected " + expected};
}

}  // namespace

CanFrame encode(const MotionCommand& m, const Limits& limits) {
  CanFrame f = frame(kIdMotionCommand, 8);
  put16(f, 0, scaled16(m.linear_mps, 1000.0, limits.max_linear_mps));
  put16(f, 2, scaled16(m.angular_radps, 1000.0, limits.max_angular_radps));
  put16(f, 4, scaled16(m.lateral_mps, 1000.0, limits.max_lateral_mps));
  // A limit of 0 means "this base has no steering": always 0.
  put16(f, 6, limits.max_steering_rad > 0 ? scaled16(m.steering_rad, 1000.0, limits.max_steering_rad) : 0);
  return f;
}
CanFrame encode(const LightCommand& m) { return encode_lights(kIdLightCommand, m); }
CanFrame encode(const LightState& m) { return encode_lights(kIdLightState, m); }

CanFrame encode(const SystemState& m) {
  CanFrame f = frame(kIdSystemState, 8);
  f.data[0] = m.vehicle_state;
  f.data[1] = m.control_mode;
  const long dv = std::clamp(std::lround(m.battery_v * 10.0), 0L, 65535L);
  put16(f, 2, static_cast<std::int32_t>(dv));
  f.data[4] = m.fault_byte4;
  f.data[5] = m.byte5;
  f.data[6] = m.byte6;
  f.data[7] = m.counter;
  return f;
}

CanFrame encode(const MotionState& m) {
  CanFrame f = frame(kIdMotionState, 8);
  put16(f, 0, scaled16(m.linear_mps, 1000.0));
  put16(f, 2, scaled16(m.angular_radps, 1000.0));
  put16(f, 4, scaled16(m.lateral_mps, 1000.0));
  put16(f, 6, scaled16(m.steering_rad, 1000.0));
  return f;
}

CanFrame encode(const RcState& m) {
  CanFrame f = frame(kIdRcState, 8);
  f.data[0] = static_cast<std::uint8_t>((m.swa & 3) | ((m.swb & 3) << 2) | ((m.swc & 3) << 4) | ((m.swd & 3) << 6));
  for (int i = 0; i < 4; ++i)
    f.data[static_cast<std::size_t>(1 + i)] = static_cast<std::uint8_t>(m.sticks[static_cast<std::size_t>(i)]);
  f.data[5] = static_cast<std::uint8_t>(m.vra);
  f.data[7] = m.counter;
  return f;
}

CanFrame encode(const MotorHighSpeed& m) {
  CanFrame f = frame(kIdMotorHighSpeedBase + static_cast<std::uint32_t>(std::clamp(m.motor, 0, 3)), 8);
  put16(f, 0, m.rpm);
  put16(f, 2, scaled16(m.current_a, 10.0));
  put32(f, 4, m.pulses);
  return f;
}

CanFrame encode(const MotorLowSpeed& m) {
  CanFrame f = frame(kIdMotorLowSpeedBase + static_cast<std::uint32_t>(std::clamp(m.motor, 0, 3)), 8);
  put16(f, 0, static_cast<std::int32_t>(std::clamp(std::lround(m.driver_voltage_v * 10.0), 0L, 65535L)));
  put16(f, 2, m.driver_temp_c);
  f.data[4] = static_cast<std::uint8_t>(m.motor_temp_c);
  f.data[5] = m.driver_state;
  return f;
}

CanFrame encode(const Odometry& m) {
  CanFrame f = frame(kIdOdometry, 8);
  put32(f, 0, m.left_mm);
  put32(f, 4, m.right_mm);
  return f;
}

CanFrame encode(const ControlModeSelect& m) {
  CanFrame f = frame(kIdControlMode, m.dlc == 8 ? 8 : 1);
  f.data[0] = static_cast<std::uint8_t>(m.mode);
  return f;
}

CanFrame encode(const ErrorClear& m) {
  CanFrame f = frame(kIdErrorClear, m.dlc == 8 ? 8 : 1);
  f.data[0] = m.code;
  return f;
}

CanFrame encode(const VersionRequest& m) {
  CanFrame f = frame(m.text_id ? kIdVersionText : kIdVersionRequest, m.dlc == 8 ? 8 : 1);
  f.data[0] = 0x01;
  return f;
}

CanFrame encode(const VersionResponse& m) {
  CanFrame f = frame(kIdVersionResponse, 8);
  put16(f, 0, m.controller_hw);
  put16(f, 2, m.driver_hw);
  put16(f, 4, m.controller_sw);
  put16(f, 6, m.driver_sw);
  return f;
}

CanFrame encode(const VersionText& m) {
  CanFrame f = frame(kIdVersionText, 8);
  for (std::size_t i = 0; i < 8; ++i) f.data[i] = static_cast<std::uint8_t>(m.chunk[i]);
  return f;
}

std::variant<Message, DecodeFailure> decode(const CanFrame& f) {
  if (f.error || f.rtr || f.extended) {
    return DecodeFailure{DecodeError::kNotData, "CAN frame " + hex_id(f.id) + " is an " +
                                                    (f.error ? "error"
                                                     : f.rtr ? "RTR"
                                                             : "extended-ID") +
                                                    " frame, not an AgileX V2 data frame"};
  }
  if (f.dlc > 8) return DecodeFailure{DecodeError::kBadDlc, "CAN frame " + hex_id(f.id) + " has DLC > 8"};
  const std::uint32_t id = f.id;
  const bool full = f.dlc == 8;
  switch (id) {
    case kIdMotionCommand: {
      if (!full) return bad_dlc(f, "motion command", "8");
      return Message{
          MotionCommand{gets16(f, 0) / 1000.0, gets16(f, 2) / 1000.0, gets16(f, 4) / 1000.0, gets16(f, 6) / 1000.0}};
    }
    case kIdLightCommand:
      if (!full) return bad_dlc(f, "light command", "8");
      return Message{LightCommand{decode_lights(f)}};
    case kIdLightState:
      if (!full) return bad_dlc(f, "light state", "8");
      return Message{LightState{decode_lights(f)}};
    case kIdSystemState: {
      if (!full) return bad_dlc(f, "system state", "8");
      SystemState s;
      s.vehicle_state = f.data[0];
      s.control_mode = f.data[1];
      s.battery_v = getu16(f, 2) / 10.0;
      s.fault_byte4 = f.data[4];
      s.byte5 = f.data[5];
      s.byte6 = f.data[6];
      s.counter = f.data[7];
      return Message{s};
    }
    case kIdMotionState:
      if (!full) return bad_dlc(f, "motion state", "8");
      return Message{
          MotionState{gets16(f, 0) / 1000.0, gets16(f, 2) / 1000.0, gets16(f, 4) / 1000.0, gets16(f, 6) / 1000.0}};
    case kIdRcState: {
      if (!full) return bad_dlc(f, "RC state", "8");
      RcState r;
      r.swa = f.data[0] & 3;
      r.swb = (f.data[0] >> 2) & 3;
      r.swc = (f.data[0] >> 4) & 3;
      r.swd = (f.data[0] >> 6) & 3;
      for (std::size_t i = 0; i < 4; ++i) r.sticks[i] = static_cast<std::int8_t>(f.data[1 + i]);
      r.vra = static_cast<std::int8_t>(f.data[5]);
      r.counter = f.data[7];
      return Message{r};
    }
    case kIdOdometry:
      if (!full) return bad_dlc(f, "odometry", "8");
      return Message{Odometry{gets32(f, 0), gets32(f, 4)}};
    case kIdControlMode:
      if (f.dlc != 1 && f.dlc != 8) return bad_dlc(f, "control-mode select", "1 or 8");
      if (f.data[0] > 3) {
        return DecodeFailure{DecodeError::kBadFormat, "CAN frame 0x421 (control-mode select) has mode " +
                                                          std::to_string(f.data[0]) + ", expected 0..3"};
      }
      return Message{ControlModeSelect{static_cast<ControlMode>(f.data[0]), f.dlc}};
    case kIdErrorClear:
      if (f.dlc != 1 && f.dlc != 8) return bad_dlc(f, "error clear", "1 or 8");
      return Message{ErrorClear{f.data[0], f.dlc}};
    case kIdVersionRequest:
      if (f.dlc != 1 && f.dlc != 8) return bad_dlc(f, "version request", "1 or 8");
      return Message{VersionRequest{false, f.dlc}};
    case kIdVersionResponse:
      if (!full) return bad_dlc(f, "version response", "8");
      return Message{VersionResponse{getu16(f, 0), getu16(f, 2), getu16(f, 4), getu16(f, 6)}};
    case kIdVersionText: {
      if (f.dlc == 1) return Message{VersionRequest{true, 1}};
      if (!full) return bad_dlc(f, "version text", "1 (request) or 8 (reply)");
      VersionText t;
      for (std::size_t i = 0; i < 8; ++i) t.chunk[i] = static_cast<char>(f.data[i]);
      return Message{t};
    }
    default:
      break;
  }
  if (id >= kIdMotorHighSpeedBase && id < kIdMotorHighSpeedBase + 4) {
    if (!full) return bad_dlc(f, "motor high-speed feedback", "8");
    MotorHighSpeed m;
    m.motor = static_cast<int>(id - kIdMotorHighSpeedBase);
    m.rpm = gets16(f, 0);
    m.current_a = gets16(f, 2) / 10.0;
    m.pulses = gets32(f, 4);
    return Message{m};
  }
  if (id >= kIdMotorLowSpeedBase && id < kIdMotorLowSpeedBase + 4) {
    if (!full) return bad_dlc(f, "motor low-speed feedback", "8");
    MotorLowSpeed m;
    m.motor = static_cast<int>(id - kIdMotorLowSpeedBase);
    m.driver_voltage_v = getu16(f, 0) / 10.0;
    m.driver_temp_c = gets16(f, 2);
    m.motor_temp_c = static_cast<std::int8_t>(f.data[4]);
    m.driver_state = f.data[5];
    return Message{m};
  }
  return DecodeFailure{DecodeError::kUnknownId, "CAN frame " + hex_id(id) + " is not an AgileX V2 frame"};
}

std::string to_string(const CanFrame& f) {
  char b[48];
  int n = f.extended || f.error
              ? std::snprintf(b, sizeof b, "%08X#", static_cast<unsigned>(f.id | (f.error ? 0x20000000u : 0u)))
              : std::snprintf(b, sizeof b, "%03X#", static_cast<unsigned>(f.id));
  if (f.rtr) {
    std::snprintf(b + n, sizeof b - static_cast<std::size_t>(n), "R");
    return b;
  }
  for (int i = 0; i < f.dlc && i < 8; ++i)
    n += std::snprintf(b + n, sizeof b - static_cast<std::size_t>(n), "%02X", f.data[static_cast<std::size_t>(i)]);
  return b;
}

}  // namespace msvs::agilex
