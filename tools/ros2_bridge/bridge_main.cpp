// msvs-ros2-bridge: msvs' ROS 2 face (docs/ros2-bridge.md). A separate, dynamically linked process
// (Cyclone DDS is a shared library; the static firmware links no DDS), run beside msvs by its own
// unit (msvs-ros2-bridge.service). DDS itself is set up as for any ROS 2 node on Cyclone DDS:
// ROS_DOMAIN_ID and CYCLONEDDS_URI.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "ros2_bridge.hpp"

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

bool parse_bool(const std::string& v, bool& out) {
  if (v == "true" || v == "True" || v == "1") return out = true, true;
  if (v == "false" || v == "False" || v == "0") return out = false, true;
  return false;
}

// `-p name:=value`, ROS 2's parameter syntax, onto the same parameters as the long options.
bool apply_param(const std::string& arg, msvs::ros2::BridgeParams& p, std::string& error) {
  const auto sep = arg.find(":=");
  if (sep == std::string::npos) {
    error = "-p " + arg + ": expected name:=value";
    return false;
  }
  const std::string name = arg.substr(0, sep), value = arg.substr(sep + 2);
  std::map<std::string, std::string*> text = {{"odom_frame", &p.odom_frame},
                                              {"base_frame", &p.base_frame},
                                              {"odom_topic_name", &p.odom_topic_name},
                                              {"camera_frame", &p.camera_frame},
                                              {"socket", &p.socket}};
  if (auto it = text.find(name); it != text.end()) {
    if (value.empty()) {
      error = "-p " + name + ": empty";
      return false;
    }
    *it->second = value;
    return true;
  }
  if (name == "publish_tf") {
    if (parse_bool(value, p.publish_tf)) return true;
    error = "-p publish_tf:=" + value + ": expected true or false";
    return false;
  }
  error =
      "-p " + name + ": unknown parameter (odom_frame, base_frame, odom_topic_name, camera_frame, publish_tf, socket)";
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  msvs::ros2::BridgeParams p;
  if (const char* d = std::getenv("ROS_DOMAIN_ID"); d != nullptr && *d != '\0') {
    char* end = nullptr;
    const long v = std::strtol(d, &end, 10);
    if (*end != '\0' || v < 0 || v > 232) {
      std::fprintf(stderr, "msvs-ros2-bridge: ROS_DOMAIN_ID=%s: expected 0..232\n", d);
      return 2;
    }
    p.domain = static_cast<int>(v);
  }
  CLI::App app{"msvs-ros2-bridge: the scout_ros2 topics (/odom, /tf, /scout_status, /cmd_vel) and msvs' own on ROS 2"};
  app.add_option("--socket", p.socket, "msvs' bridge link (its config's bridge.socket)")->capture_default_str();
  app.add_option("--domain", p.domain, "DDS domain (default: ROS_DOMAIN_ID, else 0)")->check(CLI::Range(0, 232));
  app.add_option("--odom_frame", p.odom_frame, "frame of /odom and the TF parent")->capture_default_str();
  app.add_option("--base_frame", p.base_frame, "the robot's frame, the TF child")->capture_default_str();
  app.add_option("--odom_topic_name", p.odom_topic_name, "the odometry topic")->capture_default_str();
  app.add_option("--camera_frame", p.camera_frame, "frame of /msvs/fused_image")->capture_default_str();
  app.add_option("--publish_tf", p.publish_tf, "publish odom -> base on /tf")->capture_default_str();
  std::vector<std::string> params;
  app.add_option("-p", params, "ROS 2 style parameter, name:=value (the names above)");
  app.allow_extras(false);
  CLI11_PARSE(app, argc, argv);
  for (const std::string& a : params) {
    std::string error;
    if (!apply_param(a, p, error)) {
      std::fprintf(stderr, "msvs-ros2-bridge: %s\n", error.c_str());
      return 2;
    }
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  msvs::ros2::Ros2Bridge bridge(p);
  std::string error;
  if (!bridge.open(error)) {
    std::fprintf(stderr, "msvs-ros2-bridge: %s\n", error.c_str());
    return 1;
  }
  std::fprintf(stderr, "msvs-ros2-bridge: domain %d, /%s in %s -> %s, link %s\n", p.domain, p.odom_topic_name.c_str(),
               p.odom_frame.c_str(), p.base_frame.c_str(), p.socket.c_str());
  bridge.run(g_stop);
  const msvs::ros2::BridgeStats s = bridge.stats();
  std::fprintf(stderr,
               "msvs-ros2-bridge: stopped; link connects %llu refused %llu, states %llu images %llu, cmd_vel %llu "
               "(dropped %llu), commands %llu (unknown %llu)\n",
               static_cast<unsigned long long>(s.link_connects), static_cast<unsigned long long>(s.link_refused),
               static_cast<unsigned long long>(s.states), static_cast<unsigned long long>(s.images),
               static_cast<unsigned long long>(s.cmd_vel_in), static_cast<unsigned long long>(s.cmd_vel_dropped),
               static_cast<unsigned long long>(s.commands_in), static_cast<unsigned long long>(s.commands_unknown));
  return 0;
}
