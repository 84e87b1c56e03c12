// msvs-ros2-bridge against a ROS 2 peer built from the same IDL with Cyclone DDS (the types a ROS 2
// node on rmw_cyclonedds puts on the wire: "rt/odom", "nav_msgs::msg::dds_::Odometry_"), over msvs
// run on sim.toml: /odom at 50 Hz with scout_ros2's frames and parameters, /tf, /scout_status,
// /msvs/state, /msvs/fused_image; /cmd_vel moves the base only while IDLE and stops with its
// publisher or its bridge; /msvs/command drives the loop.
#include <dds/dds.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <string>

#include "msvs_ros2_types.h"
#include "ros2_harness.hpp"

using namespace msvs_test;

namespace {

dds_qos_t* qos(bool reliable, int depth) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
  return q;
}

// A ROS 2 peer: one participant on the test's domain, readers and writers by ROS topic name.
struct Peer {
  dds_entity_t pp = 0;
  explicit Peer(int domain) {
    ::setenv("CYCLONEDDS_URI", kCycloneLoopback, 1);  // read when the domain is created; the bridge inherits it
    pp = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
  }
  ~Peer() {
    if (pp > 0) dds_delete(pp);
  }
  dds_entity_t topic(const dds_topic_descriptor_t* d, const std::string& ros_name) {
    return dds_create_topic(pp, d, ("rt" + ros_name).c_str(), nullptr, nullptr);
  }
  dds_entity_t reader(const dds_topic_descriptor_t* d, const std::string& name, bool reliable = true) {
    dds_qos_t* q = qos(reliable, 50);
    const dds_entity_t r = dds_create_reader(pp, topic(d, name), q, nullptr);
    dds_delete_qos(q);
    return r;
  }
  dds_entity_t writer(const dds_topic_descriptor_t* d, const std::string& name) {
    dds_qos_t* q = qos(true, 10);
    const dds_entity_t w = dds_create_writer(pp, topic(d, name), q, nullptr);
    dds_delete_qos(q);
    return w;
  }
};

// Every sample waiting on `r`, handed to `f` (the loaned sample, valid during the call).
template <typename T>
int take_all(dds_entity_t r, const std::function<void(const T&)>& f) {
  int got = 0;
  for (;;) {
    void* s[32] = {};
    dds_sample_info_t info[32];
    const dds_return_t n = dds_take(r, s, info, 32, 32);
    if (n <= 0) return got;
    for (int i = 0; i < n; ++i)
      if (info[i].valid_data) {
        f(*static_cast<const T*>(s[i]));
        ++got;
      }
    dds_return_loan(r, s, n);
  }
}

// Polls until `pred` (taking samples as it goes) holds or `ms` pass.
bool wait_for(int ms, const std::function<bool()>& pred) {
  const auto t = Clock::now();
  while (ms_since(t) < ms) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

void publish_twist(dds_entity_t w, double v, double omega) {
  geometry_msgs_msg_dds__Twist_ t{};
  t.linear.x = v;
  t.angular.z = omega;
  ASSERT_EQ(dds_write(w, &t), DDS_RETCODE_OK);
}

void publish_command(dds_entity_t w, const char* text) {
  std_msgs_msg_dds__String_ s{};
  std::string copy = text;
  s.data = copy.data();
  ASSERT_EQ(dds_write(w, &s), DDS_RETCODE_OK);
}

struct OdomSample {
  double v = 0, stamp = 0;
  std::string frame, child;
};

OdomSample odom_of(const nav_msgs_msg_dds__Odometry_& o) {
  return {o.twist.twist.linear.x, o.header.stamp.sec + 1e-9 * o.header.stamp.nanosec, o.header.frame_id,
          o.child_frame_id};
}

struct StateSample {
  std::string loop_state;
  double v_sent = 0;
  bool teleop = false;
};

// The newest /msvs/state, or nothing new.
bool latest_state(dds_entity_t r, StateSample& out) {
  return take_all<msvs_msgs_msg_dds__State_>(r, [&](const msvs_msgs_msg_dds__State_& s) {
           out = {s.loop_state, s.v_sent, s.teleop_active};
         }) > 0;
}

}  // namespace

TEST(Ros2Bridge, PublishesOdomAt50HzWithScoutRos2FramesTfStatusAndState) {
  const int domain = 61;
  Peer peer(domain);
  ASSERT_GT(peer.pp, 0);
  const dds_entity_t odom = peer.reader(&nav_msgs_msg_dds__Odometry__desc, "/wheel_odom");
  const dds_entity_t tf = peer.reader(&tf2_msgs_msg_dds__TFMessage__desc, "/tf");
  const dds_entity_t status = peer.reader(&scout_msgs_msg_dds__ScoutStatus__desc, "/scout_status");
  const dds_entity_t state = peer.reader(&msvs_msgs_msg_dds__State__desc, "/msvs/state");
  Msvs m("ros2_odom", 500);
  // scout_ros2's parameter names, in ROS 2's -p name:=value form.
  BridgeProcess b(m.sock, domain,
                  {"-p", "odom_frame:=odom_test", "-p", "base_frame:=base_test", "-p", "odom_topic_name:=wheel_odom"},
                  tmp_path("ros2_odom.bridge.log"));
  ASSERT_TRUE(wait_for(20000, [&] { return take_all<nav_msgs_msg_dds__Odometry_>(odom, [](const auto&) {}) > 0; }))
      << "no /wheel_odom within 20 s";
  std::vector<OdomSample> got;
  int tfs = 0, statuses = 0;
  take_all<tf2_msgs_msg_dds__TFMessage_>(tf, [](const auto&) {});
  take_all<scout_msgs_msg_dds__ScoutStatus_>(status, [](const auto&) {});
  const auto t0 = Clock::now();
  while (ms_since(t0) < 3000) {
    take_all<nav_msgs_msg_dds__Odometry_>(odom, [&](const auto& o) { got.push_back(odom_of(o)); });
    take_all<tf2_msgs_msg_dds__TFMessage_>(tf, [&](const tf2_msgs_msg_dds__TFMessage_& t) {
      ASSERT_EQ(t.transforms._length, 1u);
      EXPECT_STREQ(t.transforms._buffer[0].header.frame_id, "odom_test");
      EXPECT_STREQ(t.transforms._buffer[0].child_frame_id, "base_test");
      const auto& q = t.transforms._buffer[0].transform.rotation;
      EXPECT_NEAR(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w, 1.0, 1e-9);
      ++tfs;
    });
    take_all<scout_msgs_msg_dds__ScoutStatus_>(status, [&](const scout_msgs_msg_dds__ScoutStatus_& s) {
      EXPECT_GT(s.battery_voltage, 20.0);  // the emulated SCOUT MINI's 24 V pack
      EXPECT_EQ(s.actuator_states[3].motor_id, 3);
      ++statuses;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const double hz = static_cast<double>(got.size()) / 3.0;
  std::printf("/wheel_odom: %zu messages in 3 s (%.1f Hz)\n", got.size(), hz);
  EXPECT_GE(hz, 45.0);
  EXPECT_LE(hz, 55.0);
  ASSERT_FALSE(got.empty());
  EXPECT_EQ(got.back().frame, "odom_test");
  EXPECT_EQ(got.back().child, "base_test");
  for (std::size_t i = 1; i < got.size(); ++i) EXPECT_GE(got[i].stamp, got[i - 1].stamp);
  EXPECT_NEAR(got.back().stamp, static_cast<double>(std::time(nullptr)), 5.0) << "stamps in Unix time";

  EXPECT_GE(tfs, 135) << "/tf with every odometry message";
  EXPECT_GE(statuses, 135);
  StateSample st;
  ASSERT_TRUE(latest_state(state, st));
  EXPECT_EQ(st.loop_state, "IDLE");
  EXPECT_EQ(b.stop(), 0);
  m.stop();
}

TEST(Ros2Bridge, CmdVelDrivesTheBaseOnlyWhileIdleAndStopsWithItsPublisher) {
  const int domain = 62;
  Peer peer(domain);
  const dds_entity_t odom = peer.reader(&nav_msgs_msg_dds__Odometry__desc, "/odom");
  const dds_entity_t state = peer.reader(&msvs_msgs_msg_dds__State__desc, "/msvs/state");
  const dds_entity_t result = peer.reader(&std_msgs_msg_dds__String__desc, "/msvs/command_result");
  const dds_entity_t cmd_vel = peer.writer(&geometry_msgs_msg_dds__Twist__desc, "/cmd_vel");
  const dds_entity_t command = peer.writer(&std_msgs_msg_dds__String__desc, "/msvs/command");
  const dds_entity_t image = peer.reader(&sensor_msgs_msg_dds__Image__desc, "/msvs/fused_image", false);
  Msvs m("ros2_cmd", 500);
  BridgeProcess b(m.sock, domain, {}, tmp_path("ros2_cmd.bridge.log"));
  ASSERT_TRUE(wait_for(20000, [&] { return take_all<nav_msgs_msg_dds__Odometry_>(odom, [](const auto&) {}) > 0; }));
  // The bridge's /cmd_vel reader has matched the peer's writer.
  ASSERT_TRUE(wait_for(10000, [&] {
    dds_publication_matched_status_t s{};
    return dds_get_publication_matched_status(cmd_vel, &s) == DDS_RETCODE_OK && s.current_count > 0;
  }));

  // A zero /cmd_vel stream first, as a teleoperation node sends at rest: the publication is matched
  // at the writer before the bridge's reader knows the writer, and a reliable reader holds back a
  // sample it received before that until the next heartbeat.
  const auto rest = Clock::now();
  while (ms_since(rest) < 500) {
    publish_twist(cmd_vel, 0.0, 0.0);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // IDLE: a 20 Hz /cmd_vel is the base's measured twist within 100 ms.
  const auto sent = Clock::now();
  double first_motion_ms = -1, v_max = 0;
  while (ms_since(sent) < 1500) {
    publish_twist(cmd_vel, 0.2, 0.0);
    const auto tick = Clock::now();
    while (ms_since(tick) < 50) {
      take_all<nav_msgs_msg_dds__Odometry_>(odom, [&](const auto& o) {
        v_max = std::max(v_max, o.twist.twist.linear.x);
        if (first_motion_ms < 0 && o.twist.twist.linear.x > 0.02) first_motion_ms = ms_since(sent);
      });
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  std::printf("/cmd_vel -> measured motion on /odom: %.0f ms; peak %.3f m/s\n", first_motion_ms, v_max);
  EXPECT_GE(first_motion_ms, 0);
  EXPECT_LT(first_motion_ms, 100);
  EXPECT_GT(v_max, 0.15);
  // The publisher stops: the command is zero within the 500 ms timeout (to a state period).
  const auto quiet = Clock::now();
  StateSample st;
  double zero_ms = -1;
  wait_for(3000, [&] {
    if (latest_state(state, st) && !st.teleop && std::abs(st.v_sent) < 1e-9) zero_ms = ms_since(quiet);
    return zero_ms >= 0;
  });
  std::printf("publisher stopped -> zero command after %.0f ms (timeout 500 ms)\n", zero_ms);
  EXPECT_GE(zero_ms, 0);
  EXPECT_LT(zero_ms, 560);
  EXPECT_TRUE(wait_for(3000, [&] {
    bool still = false;
    take_all<nav_msgs_msg_dds__Odometry_>(odom,
                                          [&](const auto& o) { still = std::abs(o.twist.twist.linear.x) < 0.01; });
    return still;
  }));

  // /msvs/command: ref capture, then start; SERVOING ignores /cmd_vel (the docking law's own
  // commands stay within servo.dock_v_max, 0.12 m/s; the bridge's is -0.5 m/s). The loop fuses, so
  // /msvs/fused_image flows.
  publish_command(command, "ref capture");
  ASSERT_TRUE(wait_for(15000, [&] { return latest_state(state, st) && st.loop_state == "REFERENCE"; }));
  ASSERT_TRUE(wait_for(15000, [&] { return latest_state(state, st) && st.loop_state == "IDLE"; }));
  publish_command(command, "start");
  ASSERT_TRUE(wait_for(5000, [&] { return latest_state(state, st) && st.loop_state == "SERVOING"; }));
  publish_command(command, "dance");
  const auto servo = Clock::now();
  double v_min = 0;
  int images = 0;
  while (ms_since(servo) < 1500) {
    publish_twist(cmd_vel, -0.5, 0.8);
    const auto tick = Clock::now();
    while (ms_since(tick) < 50) {
      if (latest_state(state, st)) {
        EXPECT_FALSE(st.teleop);
        EXPECT_TRUE(st.loop_state == "SERVOING" || st.loop_state == "CONVERGED") << st.loop_state;
        EXPECT_LE(std::abs(st.v_sent), 0.13) << "the law's own command, never the bridge's -0.5 m/s";
      }
      take_all<sensor_msgs_msg_dds__Image_>(image, [&](const sensor_msgs_msg_dds__Image_& im) {
        EXPECT_STREQ(im.encoding, "mono8");
        EXPECT_EQ(im.step, im.width);
        EXPECT_EQ(im.data._length, im.width * im.height);
        EXPECT_EQ(im.width, 64u) << "sim.toml's 128 px, telemetry.image_decimate 2";
        ++images;
      });
      take_all<nav_msgs_msg_dds__Odometry_>(odom,
                                            [&](const auto& o) { v_min = std::min(v_min, o.twist.twist.linear.x); });
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  EXPECT_GT(v_min, -0.2);
  EXPECT_GE(images, 4) << "/msvs/fused_image at bridge.image_hz (5) for 1.5 s";
  std::vector<std::string> results;
  wait_for(2000, [&] {
    take_all<std_msgs_msg_dds__String_>(result, [&](const auto& s) { results.emplace_back(s.data); });
    return results.size() >= 3;
  });
  ASSERT_GE(results.size(), 3u);
  EXPECT_EQ(results[0], "ok: ref capture requested");
  EXPECT_EQ(results[1], "ok: start requested");
  EXPECT_NE(results[2].find("unknown command 'dance'"), std::string::npos) << results[2];
  EXPECT_EQ(b.stop(), 0);
  const nlohmann::json j = m.stop();
  ASSERT_TRUE(j.contains("bridge"));
  EXPECT_GE(j["bridge"]["cmd_vel_ignored"].get<int>(), 10);
  EXPECT_GE(j["bridge"]["teleop_expired"].get<int>(), 1);
  EXPECT_EQ(j["bridge"]["malformed"].get<int>(), 0);
}

TEST(Ros2Bridge, KillingTheBridgeMidCommandStopsTheBase) {
  const int domain = 63;
  Peer peer(domain);
  const dds_entity_t odom = peer.reader(&nav_msgs_msg_dds__Odometry__desc, "/odom");
  const dds_entity_t state = peer.reader(&msvs_msgs_msg_dds__State__desc, "/msvs/state");
  const dds_entity_t cmd_vel = peer.writer(&geometry_msgs_msg_dds__Twist__desc, "/cmd_vel");
  Msvs m("ros2_kill", 5000);  // a long timeout: the bridge's death, not the timeout, must stop the base
  auto b =
      std::make_unique<BridgeProcess>(m.sock, domain, std::vector<std::string>{}, tmp_path("ros2_kill.bridge.log"));
  ASSERT_TRUE(wait_for(20000, [&] { return take_all<nav_msgs_msg_dds__Odometry_>(odom, [](const auto&) {}) > 0; }));
  ASSERT_TRUE(wait_for(10000, [&] {
    dds_publication_matched_status_t s{};
    return dds_get_publication_matched_status(cmd_vel, &s) == DDS_RETCODE_OK && s.current_count > 0;
  }));
  double v = 0;
  ASSERT_TRUE(wait_for(3000, [&] {
    publish_twist(cmd_vel, 0.25, 0.0);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    take_all<nav_msgs_msg_dds__Odometry_>(odom, [&](const auto& o) { v = o.twist.twist.linear.x; });
    return v > 0.15;
  })) << "the base never moved";
  b->kill9();
  const auto killed = Clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  StateSample stale;
  latest_state(state, stale);  // what the dead bridge sent before it died
  // A new bridge: the first state it relays shows the base commanded to zero, long before the
  // 5 s timeout, and the base stopped.
  b = std::make_unique<BridgeProcess>(m.sock, domain, std::vector<std::string>{}, tmp_path("ros2_kill.bridge2.log"));
  StateSample st;
  ASSERT_TRUE(wait_for(20000, [&] { return latest_state(state, st); }));
  const double first_ms = ms_since(killed);
  std::printf("bridge killed -> a new bridge relays after %.0f ms: v_sent %.3f teleop %d\n", first_ms, st.v_sent,
              st.teleop);
  ASSERT_LT(first_ms, 4500) << "the new bridge came too late to tell the hang-up from the 5 s timeout";
  EXPECT_FALSE(st.teleop);
  EXPECT_LT(std::abs(st.v_sent), 1e-9);
  EXPECT_TRUE(wait_for(3000, [&] {
    take_all<nav_msgs_msg_dds__Odometry_>(odom, [&](const auto& o) { v = o.twist.twist.linear.x; });
    return std::abs(v) < 0.01;
  }));
  EXPECT_EQ(b->stop(), 0);
  const nlohmann::json j = m.stop();
  ASSERT_TRUE(j.contains("bridge"));
  EXPECT_GE(j["bridge"]["disconnects"].get<int>(), 2);
  EXPECT_EQ(j["bridge"]["teleop_expired"].get<int>(), 0) << "the hang-up ended the twist, not its timeout";
}
