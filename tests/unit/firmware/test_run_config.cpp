// The run config: every key typed and ranged, unknown keys named with a suggestion, the dump is a
// valid config that reads back to the same values, live parameters.
#include <gtest/gtest.h>

#include "config.hpp"

namespace msvs {
namespace {

TEST(RunConfig, DefaultsAndOverrides) {
  auto c = parse_run_config("[loop]\nrate_hz = 15\n[fusion]\nmethod = \"mean\"\n[servo]\nv_max = 0.2\n", "t.toml");
  ASSERT_TRUE(c.ok()) << c.error().message;
  EXPECT_EQ(c->loop_rate_hz, 15.0);
  EXPECT_EQ(c->fusion_method, "mean");
  EXPECT_EQ(c->servo_v_max, 0.2);
  EXPECT_EQ(c->camera_size, RunConfig{}.camera_size);
}

TEST(RunConfig, ErrorsNameFileLineAndKey) {
  auto c = parse_run_config("[servo]\nv_max = 0.2\nvmax = 0.1\n", "robot.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().message, "robot.toml:3: unknown key 'servo.vmax' (did you mean 'servo.v_max'?)");
  c = parse_run_config("[servo]\nv_max = 7\n", "r.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("'servo.v_max' = 7.0 is out of range [0.001, 3] m/s"), std::string::npos)
      << c.error().message;
  c = parse_run_config("[camera]\nsize = \"big\"\n", "r.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("r.toml:2: 'camera.size' must be an integer"), std::string::npos);
  c = parse_run_config("[fusion]\nmethod = \"lbb\"\n", "r.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("is not one of lb|ps|mean|snr|pca"), std::string::npos);
  c = parse_run_config("rate_hz = 3\n", "r.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("did you mean 'loop.rate_hz'"), std::string::npos) << c.error().message;
  c = parse_run_config("[loop\n", "r.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().message.rfind("r.toml:1: ", 0), 0u) << c.error().message;
  c = parse_run_config("[camera]\ntransport = \"replay\"\n", "r.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("needs camera.replay_files"), std::string::npos);
}

// Configuration text is ASCII (drivers/ascii_text.hpp: toml++ 3.3 has undefined behaviour on some
// non-ASCII code points; the fuzzer found one): a non-ASCII byte is named with its line.
TEST(RunConfig, NonAsciiBytesAreRefusedWithTheirLine) {
  auto c = parse_run_config(
      "[servo]\ngain_v = 0.2\n[ca\xef\xba\xbf"
      "an_v = 1\n",
      "robot.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().message, "robot.toml:3: byte 0xEF is not printable ASCII (msvs reads ASCII text only)");
  RunConfig r;
  auto st = set_param(r, "log.telemetry_csv",
                      "/tmp/t\xc3\xa9"
                      "l.csv",
                      false);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("byte 0xC3 is not printable ASCII"), std::string::npos);
}

TEST(RunConfig, DumpReadsBackIdentically) {
  RunConfig a;
  a.servo_gain_v = 0.75;
  a.camera_replay_files = {"a.tif", "b.tif"};
  a.camera_transport = "replay";
  const std::string text = dump_run_config(a);
  auto b = parse_run_config(text, "dump");
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_EQ(dump_run_config(*b), text);
  EXPECT_NE(text.find("# linear velocity limit (SCOUT MINI: 3 m/s); m/s; [0.001, 3]; live\nv_max = 0.3"),
            std::string::npos);
}

TEST(RunConfig, LiveParameters) {
  RunConfig c;
  EXPECT_TRUE(set_param(c, "servo.gain_v", "0.5", true).ok());
  EXPECT_EQ(c.servo_gain_v, 0.5);
  EXPECT_TRUE(set_param(c, "log.level", "debug", true).ok());
  EXPECT_EQ(c.log_level, "debug");
  auto st = set_param(c, "can.interface", "can1", true);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("fixed at start-up"), std::string::npos);
  st = set_param(c, "servo.adaptive_gain_at_zero", "0.5", true);  // below the gain at infinity
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(c.servo_adaptive_gain_at_zero, RunConfig{}.servo_adaptive_gain_at_zero)
      << "a refused change leaves the config as it was";
  EXPECT_EQ(get_param(c, "servo.gain_v").value(), "0.5");
  EXPECT_FALSE(get_param(c, "servo.nope").ok());
  EXPECT_EQ(closest_key("sevro.mu"), "servo.mu");
  EXPECT_EQ(closest_key("zzzzzzzz"), "");
}

}  // namespace
}  // namespace msvs
