#include "ros2_bridge.hpp"

#include <dds/dds.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <thread>
#include <vector>

#include "msvs_ros2_types.h"

namespace msvs::ros2 {

namespace {

// ROS 2's default QoS (rmw_qos_profile_default): reliable, keep last `depth`, volatile.
dds_qos_t* reliable_qos(std::int32_t depth) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, depth);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  return q;
}

// ROS 2's sensor-data QoS (rmw_qos_profile_sensor_data): best effort, keep last 5, volatile.
dds_qos_t* sensor_qos() {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 5);
  dds_qset_durability(q, DDS_DURABILITY_VOLATILE);
  return q;
}

builtin_interfaces_msg_dds__Time_ ros_time(std::int64_t unix_ns) {
  builtin_interfaces_msg_dds__Time_ t{};
  t.sec = static_cast<std::int32_t>(unix_ns / 1'000'000'000);
  t.nanosec = static_cast<std::uint32_t>(unix_ns % 1'000'000'000);
  return t;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return {};
  return s.substr(a, s.find_last_not_of(" \t\r\n") - a + 1);
}

void on_cmd_vel_cb(dds_entity_t, void* arg) { static_cast<Ros2Bridge*>(arg)->on_cmd_vel(); }
void on_command_cb(dds_entity_t, void* arg) { static_cast<Ros2Bridge*>(arg)->on_command(); }

}  // namespace

Ros2Bridge::~Ros2Bridge() {
  if (participant_ > 0) dds_delete(participant_);  // deletes every entity under it, listeners stop first
  std::lock_guard<std::mutex> l(m_);
  if (fd_ >= 0) ::close(fd_);
}

bool Ros2Bridge::open(std::string& error) {
  participant_ = dds_create_participant(static_cast<dds_domainid_t>(p_.domain), nullptr, nullptr);
  if (participant_ < 0) {
    error = std::string("DDS participant on domain ") + std::to_string(p_.domain) + ": " + dds_strretcode(participant_);
    return false;
  }
  struct TopicSpec {
    const dds_topic_descriptor_t* desc;
    std::string name;
  };
  auto topic = [&](const TopicSpec& t) {
    const dds_entity_t e = dds_create_topic(participant_, t.desc, ("rt/" + t.name).c_str(), nullptr, nullptr);
    if (e < 0) error = "DDS topic rt/" + t.name + ": " + dds_strretcode(e);
    return e;
  };
  auto writer = [&](const TopicSpec& t, dds_qos_t* q) {
    const dds_entity_t tp = topic(t);
    const dds_entity_t w = tp < 0 ? tp : dds_create_writer(participant_, tp, q, nullptr);
    if (w < 0 && error.empty()) error = "DDS writer rt/" + t.name + ": " + dds_strretcode(w);
    dds_delete_qos(q);
    return w;
  };
  auto reader = [&](const TopicSpec& t, dds_on_data_available_fn cb) {
    const dds_entity_t tp = topic(t);
    dds_listener_t* l = dds_create_listener(this);
    dds_lset_data_available(l, cb);
    dds_qos_t* q = reliable_qos(10);
    const dds_entity_t r = tp < 0 ? tp : dds_create_reader(participant_, tp, q, l);
    if (r < 0 && error.empty()) error = "DDS reader rt/" + t.name + ": " + dds_strretcode(r);
    dds_delete_qos(q);
    dds_delete_listener(l);
    return r;
  };
  std::string odom = p_.odom_topic_name;
  while (!odom.empty() && odom.front() == '/') odom.erase(0, 1);
  w_odom_ = writer({&nav_msgs_msg_dds__Odometry__desc, odom}, reliable_qos(10));
  w_tf_ = p_.publish_tf ? writer({&tf2_msgs_msg_dds__TFMessage__desc, "tf"}, reliable_qos(100)) : 0;  // tf2_ros' depth
  w_status_ = writer({&scout_msgs_msg_dds__ScoutStatus__desc, "scout_status"}, reliable_qos(10));
  w_state_ = writer({&msvs_msgs_msg_dds__State__desc, "msvs/state"}, reliable_qos(10));
  w_image_ = writer({&sensor_msgs_msg_dds__Image__desc, "msvs/fused_image"}, sensor_qos());
  w_result_ = writer({&std_msgs_msg_dds__String__desc, "msvs/command_result"}, reliable_qos(10));
  r_cmd_vel_ = reader({&geometry_msgs_msg_dds__Twist__desc, "cmd_vel"}, on_cmd_vel_cb);
  r_command_ = reader({&std_msgs_msg_dds__String__desc, "msvs/command"}, on_command_cb);
  return error.empty();
}

BridgeStats Ros2Bridge::stats() const {
  std::lock_guard<std::mutex> l(m_);
  return st_;
}

bool Ros2Bridge::send_link(const link::Message& m) {  // with m_ held
  if (fd_ < 0) return false;
  const std::vector<std::uint8_t> b = link::encode(m);
  return ::send(fd_, b.data(), b.size(), MSG_NOSIGNAL | MSG_DONTWAIT) == static_cast<ssize_t>(b.size());
}

void Ros2Bridge::on_cmd_vel() {
  void* samples[16] = {};
  dds_sample_info_t infos[16];
  const dds_return_t n = dds_take(r_cmd_vel_, samples, infos, 16, 16);
  if (n <= 0) return;
  std::lock_guard<std::mutex> l(m_);
  for (int i = 0; i < n; ++i) {
    if (!infos[i].valid_data) continue;
    const auto* t = static_cast<const geometry_msgs_msg_dds__Twist_*>(samples[i]);
    ++st_.cmd_vel_in;
    // msvs hangs up on a non-finite twist (a protocol error); here it is only a bad message.
    if (!std::isfinite(t->linear.x) || !std::isfinite(t->angular.z) ||
        !send_link(link::CmdVel{t->linear.x, t->angular.z}))
      ++st_.cmd_vel_dropped;
  }
  dds_return_loan(r_cmd_vel_, samples, n);
}

void Ros2Bridge::on_command() {
  void* samples[8] = {};
  dds_sample_info_t infos[8];
  const dds_return_t n = dds_take(r_command_, samples, infos, 8, 8);
  if (n <= 0) return;
  std::vector<std::string> replies;
  {
    std::lock_guard<std::mutex> l(m_);
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* s = static_cast<const std_msgs_msg_dds__String_*>(samples[i]);
      const std::string text = trim(s->data != nullptr ? s->data : "");
      ++st_.commands_in;
      link::Command c;
      if (text == "ref capture") {
        c.code = link::CommandCode::kRefCapture;
      } else if (text == "start") {
        c.code = link::CommandCode::kStart;
      } else if (text == "stop") {
        c.code = link::CommandCode::kStop;
      } else {
        ++st_.commands_unknown;
        replies.push_back("error: unknown command '" + text + "' (ref capture | start | stop)");
        continue;
      }
      c.id = next_id_++;
      if (!send_link(c)) replies.push_back("error: '" + text + "': msvs is not connected");
    }
  }
  dds_return_loan(r_command_, samples, n);
  for (const std::string& r : replies) publish_result(r);
}

void Ros2Bridge::publish_result(const std::string& text) {
  std_msgs_msg_dds__String_ s{};
  std::string copy = text;
  s.data = copy.data();
  dds_write(w_result_, &s);
}

void Ros2Bridge::publish_state(const link::State& s) {
  std_msgs_msg_dds__Header_ h{};
  h.stamp = ros_time(s.stamp_ns);
  std::string odom_frame = p_.odom_frame, base_frame = p_.base_frame;
  h.frame_id = odom_frame.data();
  if (s.odom_valid) {
    const double qz = std::sin(s.odom_yaw / 2), qw = std::cos(s.odom_yaw / 2);
    nav_msgs_msg_dds__Odometry_ o{};
    o.header = h;
    o.child_frame_id = base_frame.data();
    o.pose.pose.position = {s.odom_x, s.odom_y, 0.0};
    o.pose.pose.orientation = {0.0, 0.0, qz, qw};
    o.twist.twist.linear = {s.v_measured, 0.0, 0.0};
    o.twist.twist.angular = {0.0, 0.0, s.w_measured};
    // A planar base: x, y, yaw observed by dead reckoning; z, roll, pitch not observed.
    for (int i = 0; i < 6; ++i) {
      const double var = (i == 2 || i == 3 || i == 4) ? 1e6 : 1e-3;
      o.pose.covariance[i * 7] = var;
      o.twist.covariance[i * 7] = var;
    }
    dds_write(w_odom_, &o);
    if (w_tf_ > 0) {
      geometry_msgs_msg_dds__TransformStamped_ t{};
      t.header = h;
      t.child_frame_id = base_frame.data();
      t.transform.translation = {s.odom_x, s.odom_y, 0.0};
      t.transform.rotation = {0.0, 0.0, qz, qw};
      tf2_msgs_msg_dds__TFMessage_ m{};
      m.transforms._length = m.transforms._maximum = 1;
      m.transforms._buffer = &t;
      m.transforms._release = false;
      dds_write(w_tf_, &m);
    }
  }
  scout_msgs_msg_dds__ScoutStatus_ st{};
  std::string empty;
  st.header = h;
  st.header.frame_id = empty.data();
  st.linear_velocity = s.v_measured;
  st.angular_velocity = s.w_measured;
  st.vehicle_state = s.vehicle_state;
  st.control_mode = s.control_mode;
  st.error_code = static_cast<std::uint16_t>(s.faults & 0xFFFFu);
  st.battery_voltage = s.battery_v;
  for (std::uint8_t i = 0; i < 4; ++i) st.actuator_states[i].motor_id = i;
  dds_write(w_status_, &st);
  msvs_msgs_msg_dds__State_ ms{};
  std::string ls = s.loop_state_name, ph = s.phase, bs = s.base_state;
  ms.header = st.header;
  ms.loop_state = ls.data();
  ms.phase = ph.data();
  ms.base_state = bs.data();
  ms.photometric_error = s.photometric_error;
  ms.goal_x = s.goal_x;
  ms.goal_y = s.goal_y;
  ms.goal_yaw = s.goal_yaw;
  ms.v_sent = s.v_sent;
  ms.w_sent = s.w_sent;
  ms.teleop_active = s.teleop_active;
  ms.faults = s.faults;
  dds_write(w_state_, &ms);
}

void Ros2Bridge::publish_image(const link::ImageMono8& m) {
  sensor_msgs_msg_dds__Image_ im{};
  std::string frame = p_.camera_frame, enc = "mono8";
  im.header.stamp = ros_time(m.stamp_ns);
  im.header.frame_id = frame.data();
  im.height = m.height;
  im.width = m.width;
  im.encoding = enc.data();
  im.step = m.width;
  std::vector<std::uint8_t> data = m.data;
  im.data._length = im.data._maximum = static_cast<std::uint32_t>(data.size());
  im.data._buffer = data.data();
  im.data._release = false;
  dds_write(w_image_, &im);
}

int Ros2Bridge::connect_link() {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (p_.socket.size() >= sizeof a.sun_path) return -1;
  std::memcpy(a.sun_path, p_.socket.c_str(), p_.socket.size());
  const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    const int e = errno;
    if (e != last_connect_errno_)  // each new reason once, not every retry
      std::fprintf(stderr, "msvs-ros2-bridge: waiting for msvs at %s (%s)\n", p_.socket.c_str(), std::strerror(e));
    last_connect_errno_ = e;
    ::close(fd);
    return -1;
  }
  last_connect_errno_ = 0;
  const auto hello = link::encode(link::Hello{link::kVersion, link::kVersion, "msvs-ros2-bridge"});
  pollfd pf{fd, POLLIN, 0};
  std::vector<std::uint8_t> b(link::kMaxMessageBytes);
  ssize_t n = -1;
  if (::send(fd, hello.data(), hello.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(hello.size()) &&
      ::poll(&pf, 1, 2000) == 1)
    n = ::recv(fd, b.data(), b.size(), 0);
  auto r = n > 0 ? link::decode(b.data(), static_cast<std::size_t>(n)) : Result<link::Message>(bad_input("no answer"));
  if (r && std::holds_alternative<link::Welcome>(r.value())) return fd;
  std::string why = !r                                                 ? r.error().message
                    : std::holds_alternative<link::Refused>(r.value()) ? std::get<link::Refused>(r.value()).reason
                                                                       : "an unexpected first message";
  std::fprintf(stderr, "msvs-ros2-bridge: msvs at %s refused the link: %s\n", p_.socket.c_str(), why.c_str());
  std::lock_guard<std::mutex> l(m_);
  ++st_.link_refused;
  ::close(fd);
  return -1;
}

void Ros2Bridge::serve(int fd, const std::atomic<bool>& stop) {
  std::vector<std::uint8_t> b(link::kMaxMessageBytes);
  while (!stop) {
    pollfd pf{fd, POLLIN, 0};
    const int k = ::poll(&pf, 1, 100);
    if (k == 0 || (k < 0 && errno == EINTR)) continue;
    if (k < 0) return;
    const ssize_t n = ::recv(fd, b.data(), b.size(), 0);
    if (n <= 0) return;  // msvs stopped
    auto r = link::decode(b.data(), static_cast<std::size_t>(n));
    if (!r) {
      std::fprintf(stderr, "msvs-ros2-bridge: a malformed message from msvs: %s\n", r.error().message.c_str());
      return;
    }
    if (const auto* s = std::get_if<link::State>(&r.value())) {
      publish_state(*s);
      std::lock_guard<std::mutex> l(m_);
      ++st_.states;
    } else if (const auto* im = std::get_if<link::ImageMono8>(&r.value())) {
      publish_image(*im);
      std::lock_guard<std::mutex> l(m_);
      ++st_.images;
    } else if (const auto* c = std::get_if<link::CommandResult>(&r.value())) {
      publish_result(std::string(c->ok ? "ok: " : "error: ") + c->text);
    }
  }
}

void Ros2Bridge::run(const std::atomic<bool>& stop) {
  while (!stop) {
    const int fd = connect_link();
    if (fd < 0) {
      for (int t = 0; t < p_.reconnect_ms && !stop; t += 50) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      continue;
    }
    std::fprintf(stderr, "msvs-ros2-bridge: connected to msvs at %s\n", p_.socket.c_str());
    {
      std::lock_guard<std::mutex> l(m_);
      fd_ = fd;
      ++st_.link_connects;
    }
    serve(fd, stop);
    std::lock_guard<std::mutex> l(m_);
    ::close(fd_);
    fd_ = -1;
    if (!stop) std::fprintf(stderr, "msvs-ros2-bridge: msvs hung up\n");
  }
}

}  // namespace msvs::ros2
