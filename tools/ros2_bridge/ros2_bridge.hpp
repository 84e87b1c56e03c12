// msvs-ros2-bridge: speaks the scout_ros2 driver's ROS 2 contract on the DDS wire (Eclipse Cyclone
// DDS, as rmw_cyclonedds does: topics "rt/<name>", types "<pkg>::msg::dds_::<Type>_") and msvs'
// bridge link (msvs/drivers/bridge_link.hpp) on the other side. It holds no robot state: the link is
// the only way it affects the base, and msvs decides (IDLE only, timeouts, hang-up = stop).
//
//   out: <odom_topic_name> nav_msgs/Odometry, /tf tf2_msgs/TFMessage (odom_frame -> base_frame),
//        /scout_status scout_msgs/ScoutStatus, at the link's state rate (50 Hz);
//        /msvs/state msvs_msgs/State; /msvs/fused_image sensor_msgs/Image (mono8, sensor-data QoS);
//        /msvs/command_result std_msgs/String.
//   in:  /cmd_vel geometry_msgs/Twist (reliable), /msvs/command std_msgs/String
//        ("ref capture" | "start" | "stop").
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>

#include "msvs/drivers/bridge_link.hpp"

namespace msvs::ros2 {

struct BridgeParams {
  std::string socket = "/run/msvs/bridge.sock";
  int domain = 0;  // ROS_DOMAIN_ID
  // scout_ros2's parameter names and defaults
  std::string odom_frame = "odom";
  std::string base_frame = "base_link";
  std::string odom_topic_name = "odom";
  std::string camera_frame = "camera";
  bool publish_tf = true;
  int reconnect_ms = 500;
};

struct BridgeStats {
  std::uint64_t link_connects = 0, link_refused = 0, states = 0, images = 0;
  std::uint64_t cmd_vel_in = 0, cmd_vel_dropped = 0, commands_in = 0, commands_unknown = 0;
};

class Ros2Bridge {
 public:
  explicit Ros2Bridge(BridgeParams p) : p_(std::move(p)) {}
  ~Ros2Bridge();
  Ros2Bridge(const Ros2Bridge&) = delete;
  Ros2Bridge& operator=(const Ros2Bridge&) = delete;

  // Creates the participant, topics, writers and readers; false with `error` set when DDS refuses.
  bool open(std::string& error);
  // Connects to msvs (again and again while it is absent) and relays until `stop`.
  void run(const std::atomic<bool>& stop);
  [[nodiscard]] BridgeStats stats() const;

  // Called from Cyclone's listener threads.
  void on_cmd_vel();
  void on_command();

 private:
  int connect_link();  // the connected, greeted socket, or -1
  void serve(int fd, const std::atomic<bool>& stop);
  void publish_state(const link::State& s);
  void publish_image(const link::ImageMono8& m);
  void publish_result(const std::string& text);
  bool send_link(const link::Message& m);

  BridgeParams p_;
  int participant_ = 0;
  int w_odom_ = 0, w_tf_ = 0, w_status_ = 0, w_state_ = 0, w_image_ = 0, w_result_ = 0;
  int r_cmd_vel_ = 0, r_command_ = 0;
  mutable std::mutex m_;  // the link socket (listeners send on it) and the stats
  int fd_ = -1;
  std::uint32_t next_id_ = 1;
  int last_connect_errno_ = -1;  // the bridge's thread only
  BridgeStats st_;
};

}  // namespace msvs::ros2
