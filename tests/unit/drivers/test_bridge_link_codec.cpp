// The msvs <-> ROS 2 bridge link protocol (msvs/drivers/bridge_link.hpp): every message round-trips,
// and every malformed one is refused with its reason.
#include <gtest/gtest.h>

#include <cmath>

#include "msvs/drivers/bridge_link.hpp"

using namespace msvs;

namespace {
link::Message round_trip(const link::Message& m) {
  const auto b = link::encode(m);
  auto r = link::decode(b.data(), b.size());
  EXPECT_TRUE(r) << r.error().message;
  return r ? r.value() : link::Message{};
}
std::string refusal(std::vector<std::uint8_t> b) {
  auto r = link::decode(b.data(), b.size());
  EXPECT_FALSE(r);
  return r ? "" : r.error().message;
}
}  // namespace

TEST(BridgeLinkCodec, EveryMessageRoundTrips) {
  const auto h = std::get<link::Hello>(round_trip(link::Hello{1, 3, "msvs-ros2-bridge"}));
  EXPECT_EQ(h.max_version, 3);
  EXPECT_EQ(h.name, "msvs-ros2-bridge");
  const auto w = std::get<link::Welcome>(round_trip(link::Welcome{1, 50, 77}));
  EXPECT_EQ(w.state_hz, 50);
  EXPECT_EQ(w.session, 77u);
  EXPECT_EQ(std::get<link::Refused>(round_trip(link::Refused{"another bridge is connected"})).reason,
            "another bridge is connected");
  const auto v = std::get<link::CmdVel>(round_trip(link::CmdVel{-0.25, 1.5}));
  EXPECT_EQ(v.v, -0.25);
  EXPECT_EQ(v.w, 1.5);
  const auto c = std::get<link::Command>(round_trip(link::Command{link::CommandCode::kStart, 9}));
  EXPECT_EQ(c.code, link::CommandCode::kStart);
  EXPECT_EQ(c.id, 9u);
  const auto cr = std::get<link::CommandResult>(round_trip(link::CommandResult{9, true, "start requested"}));
  EXPECT_TRUE(cr.ok);
  EXPECT_EQ(cr.text, "start requested");
  link::State s;
  s.stamp_ns = 1'700'000'000'123'456'789;
  s.odom_valid = true;
  s.odom_x = 1.25;
  s.odom_yaw = -0.5;
  s.w_measured = 0.125;
  s.loop_state = 2;
  s.loop_state_name = "SERVOING";
  s.phase = "approach";
  s.base_state = "READY";
  s.goal_y = 0.01;
  s.faults = 0x11;
  s.battery_v = 25.3;
  s.control_mode = 1;
  s.teleop_active = true;
  const auto s2 = std::get<link::State>(round_trip(s));
  EXPECT_EQ(s2.stamp_ns, s.stamp_ns);
  EXPECT_EQ(s2.odom_x, 1.25);
  EXPECT_EQ(s2.odom_yaw, -0.5);
  EXPECT_EQ(s2.w_measured, 0.125);
  EXPECT_EQ(s2.loop_state_name, "SERVOING");
  EXPECT_EQ(s2.phase, "approach");
  EXPECT_EQ(s2.base_state, "READY");
  EXPECT_EQ(s2.goal_y, 0.01);
  EXPECT_EQ(s2.faults, 0x11u);
  EXPECT_EQ(s2.battery_v, 25.3);
  EXPECT_TRUE(s2.teleop_active && s2.odom_valid);
  link::ImageMono8 im{5, 3, 2, {1, 2, 3, 4, 5, 6}};
  EXPECT_EQ(std::get<link::ImageMono8>(round_trip(im)).data, im.data);
  // Long texts are cut at their field's size, never overflow it.
  EXPECT_EQ(std::get<link::Hello>(round_trip(link::Hello{1, 1, std::string(100, 'x')})).name.size(), 32u);
}

TEST(BridgeLinkCodec, MalformedMessagesAreRefusedWithTheirReason) {
  const auto good = link::encode(link::CmdVel{0.1, 0.2});
  EXPECT_NE(refusal({'M', 'S'}).find("header"), std::string::npos);
  auto b = good;
  b[0] = 'X';
  EXPECT_NE(refusal(b).find("magic"), std::string::npos);
  b = good;
  b[4] = 2;
  EXPECT_NE(refusal(b).find("version 2"), std::string::npos);
  b = good;
  b[6] = 99;
  EXPECT_NE(refusal(b).find("unknown message type 99"), std::string::npos);
  b = good;
  b.pop_back();
  EXPECT_NE(refusal(b).find("payload length"), std::string::npos);
  b = good;
  b.push_back(0);
  b[8] = 17;
  EXPECT_NE(refusal(b).find("expected 16"), std::string::npos);
  EXPECT_NE(refusal(link::encode(link::CmdVel{std::nan(""), 0})).find("non-finite"), std::string::npos);
  EXPECT_NE(refusal(link::encode(link::CmdVel{0, INFINITY})).find("non-finite"), std::string::npos);
  b = link::encode(link::Command{link::CommandCode::kStop, 1});
  b[12] = 7;
  EXPECT_NE(refusal(b).find("unknown code 7"), std::string::npos);
  b = link::encode(link::ImageMono8{0, 4, 4, std::vector<std::uint8_t>(15)});
  EXPECT_NE(refusal(b).find("4x4 but 15"), std::string::npos);
  EXPECT_NE(refusal(link::encode(link::Hello{3, 1, ""})).find("min version"), std::string::npos);
}
