// AgileX V2 codec against the byte examples and layouts of the SCOUT MINI user manual's CAN protocol V2
// (docs/robot-link.md).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "msvs/drivers/agilex_v2.hpp"

namespace msvs::agilex {
namespace {

CanFrame raw(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  CanFrame f;
  f.id = id;
  f.dlc = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (auto b : bytes) f.data[i++] = b;
  return f;
}

template <typename T>
T decode_as(const CanFrame& f) {
  auto d = decode(f);
  const auto* m = std::get_if<Message>(&d);
  EXPECT_NE(m, nullptr) << (m ? "" : std::get<DecodeFailure>(d).message);
  if (m == nullptr) return T{};
  const T* t = std::get_if<T>(m);
  EXPECT_NE(t, nullptr) << "decoded to another message type";
  return t ? *t : T{};
}

DecodeError fail_kind(const CanFrame& f) {
  auto d = decode(f);
  const auto* e = std::get_if<DecodeFailure>(&d);
  EXPECT_NE(e, nullptr);
  return e ? e->kind : DecodeError::kBadFormat;
}

TEST(AgilexCodec, MotionCommandManualExamples) {
  // SC2: 0.15 m/s forward = 00 96 00 00 00 00 00 00; 0.05 rad/s = 00 00 00 32 00 00 00 00.
  EXPECT_EQ(to_string(encode(MotionCommand{0.15, 0, 0, 0})), "111#0096000000000000");
  EXPECT_EQ(to_string(encode(MotionCommand{0, 0.05, 0, 0})), "111#0000003200000000");
  // Negative values are two's complement, big-endian: -0.15 m/s = FF 6A.
  EXPECT_EQ(to_string(encode(MotionCommand{-0.15, -0.05, 0, 0})), "111#FF6AFFCE00000000");
  const auto m = decode_as<MotionCommand>(raw(0x111, {0x00, 0x96, 0x00, 0x32, 0, 0, 0, 0}));
  EXPECT_DOUBLE_EQ(m.linear_mps, 0.15);
  EXPECT_DOUBLE_EQ(m.angular_radps, 0.05);
}

TEST(AgilexCodec, MotionCommandSaturatesAndRounds) {
  const Limits lim{};  // SCOUT MINI: 3.0 m/s, 2.5235 rad/s
  auto m = decode_as<MotionCommand>(encode(MotionCommand{10.0, -9.0, 0, 0.3}, lim));
  EXPECT_DOUBLE_EQ(m.linear_mps, 3.0);
  EXPECT_DOUBLE_EQ(m.angular_radps, -2.524);  // 2.5235 rounds to 2524 mrad/s
  EXPECT_DOUBLE_EQ(m.steering_rad, 0.0);      // skid steer: no steering
  m = decode_as<MotionCommand>(encode(MotionCommand{std::nan(""), std::numeric_limits<double>::infinity(), 0, 0}, lim));
  EXPECT_DOUBLE_EQ(m.linear_mps, 0.0);
  EXPECT_DOUBLE_EQ(m.angular_radps, 2.524);
  // Without a limit the int16 range is the bound.
  Limits wide{};
  wide.max_linear_mps = 1e9;
  m = decode_as<MotionCommand>(encode(MotionCommand{100.0, 0, 0, 0}, wide));
  EXPECT_DOUBLE_EQ(m.linear_mps, 32.767);
  m = decode_as<MotionCommand>(encode(MotionCommand{0.0004, 0.0006, 0, 0}, lim));
  EXPECT_DOUBLE_EQ(m.linear_mps, 0.0);
  EXPECT_DOUBLE_EQ(m.angular_radps, 0.001);
}

TEST(AgilexCodec, SystemStateKeepsRawBytesAndBothReadings) {
  // Normal, CAN mode, 25.3 V, SC2 byte 4 = battery warning + RC lost, counter 7.
  const auto s = decode_as<SystemState>(raw(0x211, {0x00, 0x01, 0x00, 0xFD, 0x06, 0x00, 0x00, 0x07}));
  EXPECT_EQ(s.vehicle_state, 0);
  EXPECT_EQ(s.control_mode, 1);
  EXPECT_DOUBLE_EQ(s.battery_v, 25.3);
  EXPECT_FALSE(s.sc2_battery_fault());
  EXPECT_TRUE(s.sc2_battery_warning());
  EXPECT_TRUE(s.sc2_rc_lost());
  EXPECT_EQ(s.sdk_error_word(), 0x0600);  // the SDK's reading of the same bytes
  EXPECT_EQ(s.counter, 7);
  EXPECT_EQ(to_string(encode(s)), "211#000100FD06000007");
}

TEST(AgilexCodec, MotionStateAndOdometry) {
  const auto ms = decode_as<MotionState>(raw(0x221, {0x01, 0xF4, 0xFE, 0x0C, 0, 0, 0, 0}));
  EXPECT_DOUBLE_EQ(ms.linear_mps, 0.5);
  EXPECT_DOUBLE_EQ(ms.angular_radps, -0.5);
  EXPECT_EQ(to_string(encode(ms)), "221#01F4FE0C00000000");
  // int32 BE left / right in mm; right negative.
  const auto o = decode_as<Odometry>(raw(0x311, {0x00, 0x01, 0x86, 0xA0, 0xFF, 0xFF, 0xFC, 0x18}));
  EXPECT_EQ(o.left_mm, 100000);
  EXPECT_EQ(o.right_mm, -1000);
  EXPECT_EQ(to_string(encode(o)), "311#000186A0FFFFFC18");
}

TEST(AgilexCodec, MotorFeedback) {
  const auto h = decode_as<MotorHighSpeed>(raw(0x253, {0x05, 0xDC, 0xFF, 0xF6, 0x00, 0x00, 0x10, 0x00}));
  EXPECT_EQ(h.motor, 2);
  EXPECT_EQ(h.rpm, 1500);
  EXPECT_DOUBLE_EQ(h.current_a, -1.0);
  EXPECT_EQ(h.pulses, 4096);
  EXPECT_EQ(to_string(encode(h)), "253#05DCFFF600001000");
  const auto l = decode_as<MotorLowSpeed>(raw(0x264, {0x00, 0xF8, 0x00, 0x23, 0xF6, 0x04, 0, 0}));
  EXPECT_EQ(l.motor, 3);
  EXPECT_DOUBLE_EQ(l.driver_voltage_v, 24.8);
  EXPECT_EQ(l.driver_temp_c, 35);
  EXPECT_EQ(l.motor_temp_c, -10);
  EXPECT_TRUE(l.any_fault());
  EXPECT_EQ(to_string(encode(l)), "264#00F80023F6040000");
}

TEST(AgilexCodec, LightsRcAndVersion) {
  LightCommand lc;
  lc.enable = true;
  lc.front_mode = 3;
  lc.front_brightness = 80;
  lc.rear_mode = 2;
  lc.counter = 9;
  EXPECT_EQ(to_string(encode(lc)), "121#0103500200000009");
  const auto ls = decode_as<LightState>(raw(0x231, {0x01, 0x01, 0x00, 0x00, 0x00, 0, 0, 0x11}));
  EXPECT_TRUE(ls.enable);
  EXPECT_EQ(ls.front_mode, 1);
  EXPECT_EQ(ls.counter, 0x11);
  // RC: SWA up (10), SWB middle (01), SWC down (11), SWD up (10) -> 0b10'11'01'10 = 0xB6.
  const auto rc = decode_as<RcState>(raw(0x241, {0xB6, 0x64, 0x9C, 0x00, 0x01, 0xFF, 0x00, 0x03}));
  EXPECT_EQ(rc.swa, 2);
  EXPECT_EQ(rc.swb, 1);
  EXPECT_EQ(rc.swc, 3);
  EXPECT_EQ(rc.swd, 2);
  EXPECT_EQ(rc.sticks[0], 100);
  EXPECT_EQ(rc.sticks[1], -100);
  EXPECT_EQ(rc.vra, -1);
  EXPECT_EQ(to_string(encode(rc)), "241#B6649C0001FF0003");
  const auto v = decode_as<VersionResponse>(raw(0x41A, {0x01, 0x02, 0x01, 0x03, 0x02, 0x08, 0x01, 0x05}));
  EXPECT_EQ(v.controller_sw, 0x0208);
  EXPECT_EQ(to_string(encode(v)), "41A#0102010302080105");
  const auto vt = decode_as<VersionText>(raw(0x4A1, {'S', 'C', 'O', 'U', 'T', ' ', 'V', '2'}));
  EXPECT_EQ(std::string(vt.chunk.data(), 8), "SCOUT V2");
}

TEST(AgilexCodec, HostRequestsBothDlcs) {
  EXPECT_EQ(to_string(encode(ControlModeSelect{ControlMode::kCan, 1})), "421#01");
  EXPECT_EQ(to_string(encode(ControlModeSelect{ControlMode::kCan, 8})), "421#0100000000000000");
  EXPECT_EQ(decode_as<ControlModeSelect>(raw(0x421, {0x01, 0, 0, 0, 0, 0, 0, 0})).mode, ControlMode::kCan);
  EXPECT_EQ(decode_as<ControlModeSelect>(raw(0x421, {0x00})).mode, ControlMode::kStandby);
  EXPECT_EQ(fail_kind(raw(0x421, {0x07})), DecodeError::kBadFormat);
  EXPECT_EQ(to_string(encode(ErrorClear{0x00, 1})), "441#00");
  EXPECT_EQ(decode_as<ErrorClear>(raw(0x441, {0x03})).code, 3);
  EXPECT_EQ(to_string(encode(VersionRequest{false, 1})), "411#01");
  EXPECT_EQ(to_string(encode(VersionRequest{true, 1})), "4A1#01");
  EXPECT_TRUE(decode_as<VersionRequest>(raw(0x4A1, {0x01})).text_id);
  EXPECT_FALSE(decode_as<VersionRequest>(raw(0x411, {0x01, 0, 0, 0, 0, 0, 0, 0})).text_id);
}

TEST(AgilexCodec, RejectsWrongDlcUnknownIdsAndNonDataFrames) {
  for (std::uint32_t id :
       {0x111u, 0x121u, 0x211u, 0x221u, 0x231u, 0x241u, 0x251u, 0x254u, 0x261u, 0x264u, 0x311u, 0x41Au}) {
    for (int dlc : {0, 1, 7}) {
      CanFrame f;
      f.id = id;
      f.dlc = static_cast<std::uint8_t>(dlc);
      EXPECT_EQ(fail_kind(f), DecodeError::kBadDlc) << std::hex << id << " dlc " << dlc;
    }
  }
  EXPECT_EQ(fail_kind(raw(0x421, {1, 0})), DecodeError::kBadDlc);
  EXPECT_EQ(fail_kind(raw(0x4A1, {1, 0, 0})), DecodeError::kBadDlc);
  EXPECT_EQ(fail_kind(raw(0x255, {0, 0, 0, 0, 0, 0, 0, 0})), DecodeError::kUnknownId);
  EXPECT_EQ(fail_kind(raw(0x130, {0, 0, 0, 0, 0, 0, 0, 0})), DecodeError::kUnknownId);  // V1 frame
  CanFrame ext = raw(0x111, {0, 0, 0, 0, 0, 0, 0, 0});
  ext.extended = true;
  EXPECT_EQ(fail_kind(ext), DecodeError::kNotData);
  CanFrame rtr = raw(0x221, {});
  rtr.rtr = true;
  EXPECT_EQ(fail_kind(rtr), DecodeError::kNotData);
  CanFrame big = raw(0x221, {});
  big.dlc = 12;
  EXPECT_EQ(fail_kind(big), DecodeError::kBadDlc);
  // The message names the frame and the problem.
  auto d = decode(raw(0x221, {1, 2, 3}));
  EXPECT_NE(std::get<DecodeFailure>(d).message.find("0x221"), std::string::npos);
  EXPECT_NE(std::get<DecodeFailure>(d).message.find("DLC 3"), std::string::npos);
}

TEST(AgilexCodec, EveryFrameRoundTrips) {
  // encode -> decode -> encode is byte-identical for every message type.
  SystemState s{1, 3, 22.1, 0x05, 0x00, 0x01, 200};
  MotorHighSpeed h{1, -1234, 12.3, -99999};
  MotorLowSpeed l{2, 25.5, -5, 40, 0x12};
  RcState rc{2, 1, 3, 3, {1, -2, 3, -4}, 5, 6};
  LightCommand lc;
  lc.enable = true;
  lc.rear_mode = 1;
  const std::vector<CanFrame> frames = {encode(MotionCommand{-1.234, 2.0, 0, 0}),
                                        encode(lc),
                                        encode(LightState{}),
                                        encode(s),
                                        encode(MotionState{1.5, -2.5, 0.1, 0.2}),
                                        encode(rc),
                                        encode(h),
                                        encode(l),
                                        encode(Odometry{-5, 123456789}),
                                        encode(ControlModeSelect{ControlMode::kUart, 8}),
                                        encode(ErrorClear{4, 1}),
                                        encode(VersionRequest{}),
                                        encode(VersionResponse{1, 2, 3, 4}),
                                        encode(VersionText{{'a', 'b', 'c', 'd', 'e', 'f', 'g', 'h'}})};
  for (const CanFrame& f : frames) {
    auto d = decode(f);
    ASSERT_TRUE(std::holds_alternative<Message>(d)) << to_string(f);
    const CanFrame again = std::visit(
        [](const auto& m) -> CanFrame {
          using T = std::decay_t<decltype(m)>;
          if constexpr (std::is_same_v<T, MotionCommand>) {
            return encode(m, Limits{});
          } else {
            return encode(m);
          }
        },
        std::get<Message>(d));
    EXPECT_EQ(to_string(again), to_string(f));
  }
}

}  // namespace
}  // namespace msvs::agilex
