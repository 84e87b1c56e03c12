#include "bridge_server.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>
#include <vector>

namespace msvs {

namespace {

std::int64_t unix_now_ns() {
  timespec t{};
  ::clock_gettime(CLOCK_REALTIME, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

Request request_of(link::CommandCode c) {
  switch (c) {
    case link::CommandCode::kRefCapture:
      return Request::kRefCapture;
    case link::CommandCode::kStart:
      return Request::kStart;
    case link::CommandCode::kStop:
      return Request::kStop;
  }
  return Request::kStop;
}

}  // namespace

Status BridgeServer::start() {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (opt_.socket.empty() || opt_.socket.size() >= sizeof a.sun_path)
    return bad_input("bridge.socket: '" + opt_.socket + "' is not a usable socket path");
  std::memcpy(a.sun_path, opt_.socket.c_str(), opt_.socket.size());
  listen_fd_ = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (listen_fd_ < 0) return runtime_error(std::string("bridge.socket: socket: ") + std::strerror(errno));
  ::unlink(opt_.socket.c_str());  // a socket left by a crashed msvs
  if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_fd_, 2) != 0) {
    const std::string e = std::strerror(errno);
    ::close(listen_fd_);
    listen_fd_ = -1;
    return runtime_error("bridge.socket: cannot listen on " + opt_.socket + ": " + e);
  }
  th_ = std::thread([this] { run(); });
  return ok_status();
}

void BridgeServer::stop() {
  if (!th_.joinable()) return;
  stop_ = true;
  th_.join();
  ::close(listen_fd_);
  listen_fd_ = -1;
  ::unlink(opt_.socket.c_str());
  can_.teleop_end(clock_.now_ns());
}

BridgeCounters BridgeServer::counters() const {
  std::lock_guard<std::mutex> l(m_);
  return c_;
}

std::string BridgeServer::report() const {
  const BridgeCounters c = counters();
  const CanWorker::TeleopCounters t = can_.teleop_counters();
  std::ostringstream o;
  o << "bridge " << opt_.socket << ": " << (c.connected ? "connected" : "not connected") << ", connections "
    << c.connections << " refused " << c.refused << " disconnects " << c.disconnects << "; received " << c.received
    << " malformed " << c.malformed << " flooded " << c.flooded << "; cmd_vel " << c.cmd_vel << " ignored (not IDLE) "
    << c.cmd_vel_ignored << " commands " << c.commands << "; states sent " << c.states_sent << " images sent "
    << c.images_sent << "\n"
    << "teleop: " << (t.allowed ? "allowed (IDLE)" : "not allowed") << (t.active ? ", active" : "") << "; accepted "
    << t.accepted << " refused " << t.refused << " expired (timeout) " << t.expired;
  if (!c.last_error.empty()) o << "\nlast error: " << c.last_error;
  return o.str();
}

bool BridgeServer::send(int fd, const link::Message& m) {
  const std::vector<std::uint8_t> b = link::encode(m);
  const ssize_t k = ::send(fd, b.data(), b.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
  if (k == static_cast<ssize_t>(b.size())) return true;
  std::lock_guard<std::mutex> l(m_);
  ++c_.send_errors;  // a full socket buffer: the bridge reads too slowly, this state is dropped
  return k >= 0 || errno == EAGAIN || errno == EWOULDBLOCK;
}

link::State BridgeServer::state_message() const {
  const BaseSnapshot b = can_.snapshot(clock_.now_ns());
  const BaseTelemetry bt = can_.telemetry();
  LoopStatus s;
  LoopPerf p;
  loop_.read_status(s, p);
  link::State m;
  m.stamp_ns = unix_now_ns();
  m.odom_valid = b.odom_valid;
  m.odom_x = b.odom_x;
  m.odom_y = b.odom_y;
  m.odom_yaw = b.odom_yaw;
  m.v_measured = b.v_measured;
  m.w_measured = b.w_measured;
  m.v_sent = b.v_sent;
  m.w_sent = b.w_sent;
  m.loop_state = static_cast<std::uint8_t>(s.state);
  m.loop_state_name = to_string(s.state);
  m.phase = s.dock_phase;
  m.base_state = bt.state;
  m.photometric_error = s.rmse;
  m.goal_x = s.goal(0);
  m.goal_y = s.goal(1);
  m.goal_yaw = s.goal(2);
  m.faults = bt.faults;
  m.battery_v = bt.battery_v;
  m.control_mode = static_cast<std::uint8_t>(bt.control_mode);
  m.vehicle_state = static_cast<std::uint8_t>(bt.vehicle_state);
  m.teleop_active = can_.teleop_counters().active;
  return m;
}

bool BridgeServer::image_message(link::ImageMono8& out) {
  int w = 0, h = 0;
  std::int64_t t = 0;
  if (!loop_.fused_tap().take(image_seen_, image_px_, w, h, t)) return false;
  int k = 1;
  while (static_cast<std::size_t>(w / k) * static_cast<std::size_t>(h / k) + 64 > link::kMaxMessageBytes) k *= 2;
  out.width = static_cast<std::uint16_t>(w / k);
  out.height = static_cast<std::uint16_t>(h / k);
  out.stamp_ns = unix_now_ns();
  out.data.resize(static_cast<std::size_t>(out.width) * out.height);
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x) {
      const float v = image_px_[static_cast<std::size_t>(y * k * w + x * k)];
      const float c = std::isfinite(v) ? std::min(1.0F, std::max(0.0F, v)) : 0.0F;
      out.data[static_cast<std::size_t>(y * out.width + x)] = static_cast<std::uint8_t>(std::lround(255.0F * c));
    }
  return true;
}

bool BridgeServer::on_message(int fd, const std::uint8_t* p, std::size_t n, bool& greeted, std::int64_t& window_start,
                              int& window_count) {
  auto r = link::decode(p, n);
  std::lock_guard<std::mutex> l(m_);
  ++c_.received;
  if (!r) {
    ++c_.malformed;
    c_.last_error = r.error().message;
    return false;
  }
  const link::Message& msg = r.value();
  if (!greeted) {
    const auto* h = std::get_if<link::Hello>(&msg);
    if (h == nullptr || h->min_version > link::kVersion || h->max_version < link::kVersion) {
      ++c_.refused;
      c_.last_error = h == nullptr ? "the first message is not a hello" : "no common protocol version";
      const auto b = link::encode(link::Refused{c_.last_error});
      (void)!::send(fd, b.data(), b.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      return false;
    }
    greeted = true;
    const auto b = link::encode(link::Welcome{link::kVersion, static_cast<std::uint16_t>(opt_.state_hz), 1});
    (void)!::send(fd, b.data(), b.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    return true;
  }
  const std::int64_t now = clock_.now_ns();
  if (const auto* v = std::get_if<link::CmdVel>(&msg)) {
    if (now - window_start >= 1'000'000'000) {
      window_start = now;
      window_count = 0;
    }
    if (++window_count > opt_.max_rate_hz) {
      ++c_.flooded;  // the newest twist of a flood is dropped; the one in force times out as usual
      return true;
    }
    ++c_.cmd_vel;
    if (!can_.teleop(v->v, v->w, now, now + static_cast<std::int64_t>(opt_.cmd_vel_timeout_ms) * 1'000'000))
      ++c_.cmd_vel_ignored;
    return true;
  }
  if (const auto* k = std::get_if<link::Command>(&msg)) {
    ++c_.commands;
    loop_.post(request_of(k->code));
    static const char* const kNames[] = {"", "ref capture", "start", "stop"};
    const auto b =
        link::encode(link::CommandResult{k->id, true, std::string(kNames[static_cast<int>(k->code)]) + " requested"});
    (void)!::send(fd, b.data(), b.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    return true;
  }
  ++c_.malformed;
  c_.last_error = "a message the bridge does not send";
  return false;
}

// One connected bridge, until it hangs up, breaks the protocol or msvs stops.
void BridgeServer::serve(int fd) {
  std::vector<std::uint8_t> buf(link::kMaxMessageBytes + 1);
  const std::int64_t period = 1'000'000'000 / std::max(1, opt_.state_hz);
  const std::int64_t image_period = opt_.image_hz > 0 ? 1'000'000'000 / opt_.image_hz : 0;
  std::int64_t next_state = clock_.now_ns(), next_image = next_state, window_start = 0;
  link::ImageMono8 img;
  int window_count = 0;
  bool greeted = false;
  while (!stop_) {
    const std::int64_t now = clock_.now_ns();
    if (greeted && now >= next_state) {
      if (send(fd, state_message())) {
        std::lock_guard<std::mutex> l(m_);
        ++c_.states_sent;
      }
      next_state = std::max(next_state + period, now);
    }
    if (greeted && image_period > 0 && now >= next_image) {
      next_image = now + image_period;
      if (image_message(img) && send(fd, img)) {
        std::lock_guard<std::mutex> l(m_);
        ++c_.images_sent;
      }
    }
    pollfd pf[2] = {{fd, POLLIN, 0}, {listen_fd_, POLLIN, 0}};
    const int wait_ms = static_cast<int>(std::max<std::int64_t>(1, (next_state - clock_.now_ns()) / 1'000'000));
    if (::poll(pf, 2, std::min(wait_ms, 100)) < 0 && errno != EINTR) break;
    if ((pf[1].revents & POLLIN) != 0) {  // one bridge at a time
      const int other = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (other >= 0) {
        const auto b = link::encode(link::Refused{"another bridge is connected"});
        (void)!::send(other, b.data(), b.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        ::close(other);
        std::lock_guard<std::mutex> l(m_);
        ++c_.refused;
      }
    }
    if ((pf[0].revents & (POLLIN | POLLHUP | POLLERR)) == 0) continue;
    const ssize_t k = ::recv(fd, buf.data(), buf.size(), MSG_DONTWAIT | MSG_TRUNC);
    if (k == 0 || (k < 0 && errno != EAGAIN && errno != EINTR)) break;  // hung up
    if (k < 0) continue;
    if (static_cast<std::size_t>(k) > link::kMaxMessageBytes) {
      std::lock_guard<std::mutex> l(m_);
      ++c_.malformed;
      c_.last_error = "a message of " + std::to_string(k) + " bytes";
      break;
    }
    if (!on_message(fd, buf.data(), static_cast<std::size_t>(k), greeted, window_start, window_count)) break;
  }
  can_.teleop_end(clock_.now_ns());  // whatever ended the session, its twist ends with it
}

void BridgeServer::run() {
  while (!stop_) {
    pollfd pf{listen_fd_, POLLIN, 0};
    if (::poll(&pf, 1, 100) <= 0) continue;
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (fd < 0) continue;
    {
      std::lock_guard<std::mutex> l(m_);
      ++c_.connections;
      c_.connected = true;
    }
    serve(fd);
    ::close(fd);
    std::lock_guard<std::mutex> l(m_);
    ++c_.disconnects;
    c_.connected = false;
  }
}

}  // namespace msvs
