// `msvs run` with the ROS 2 bridge's link (bridge.socket) on the simulated base, driven by a test
// bridge speaking the link protocol (msvs/drivers/bridge_link.hpp): teleoperation reaches the base
// only while IDLE and stops at its timeout, when the loop servos, and when the bridge dies; garbage
// and floods are counted, never obeyed. (The ROS 2 side, the bridge process itself, is tested
// against DDS peers in tests/ros2.)
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "msvs/drivers/bridge_link.hpp"

using namespace msvs;
using Clock = std::chrono::steady_clock;

namespace {

std::string tmp(const std::string& name) { return ::testing::TempDir() + "/" + name; }

struct Msvs {
  pid_t pid = -1;
  std::string sock, json;
  explicit Msvs(const std::string& name, int timeout_ms) {
    sock = tmp(name + ".sock");
    json = tmp(name + ".json");
    const std::string cfg = tmp(name + ".toml");
    std::ofstream(cfg) << "[loop]\nrate_hz = 10\nreference_frames = 2\n[can]\ninterface = \"sim\"\n"
                       << "[camera]\nsize = 32\n[fusion]\nmethod = \"mean\"\n[bridge]\nsocket = \"" << sock
                       << "\"\ncmd_vel_timeout_ms = " << timeout_ms << "\n"
                       << "[world]\ndisplace_after_reference = false\n";
    ::unlink(sock.c_str());
    pid = ::fork();
    if (pid == 0) {
      ::execl(MSVS_BIN, MSVS_BIN, "run", "--config", cfg.c_str(), "--json", json.c_str(), static_cast<char*>(nullptr));
      std::_Exit(127);
    }
  }
  // SIGTERM, the exit code and the --json summary.
  nlohmann::json stop() {
    ::kill(pid, SIGTERM);
    int st = 0;
    ::waitpid(pid, &st, 0);
    pid = -1;
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << st;
    std::ifstream f(json);
    return nlohmann::json::parse(f, nullptr, false);
  }
  ~Msvs() {
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
  }
};

struct Bridge {
  int fd = -1;
  explicit Bridge(const std::string& path) {
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    for (int k = 0; k < 300; ++k) {  // msvs binds the socket once its graph is up
      fd = ::socket(AF_UNIX, SOCK_SEQPACKET, 0);
      if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) return;
      ::close(fd);
      fd = -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  ~Bridge() { close(); }
  void close() {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
  bool send(const link::Message& m) {
    const auto b = link::encode(m);
    return ::send(fd, b.data(), b.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(b.size());
  }
  // The next message within `ms`; nullopt on timeout or hang-up.
  std::optional<link::Message> next(int ms = 2000) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, ms) <= 0) return std::nullopt;
    std::uint8_t b[link::kMaxMessageBytes];
    const ssize_t n = ::recv(fd, b, sizeof b, 0);
    if (n <= 0) return std::nullopt;
    auto r = link::decode(b, static_cast<std::size_t>(n));
    EXPECT_TRUE(r) << r.error().message;
    if (!r) return std::nullopt;
    return r.value();
  }
  std::optional<link::State> state(int ms = 2000) {
    const auto end = Clock::now() + std::chrono::milliseconds(ms);
    while (Clock::now() < end)
      if (auto m = next(ms); m && std::holds_alternative<link::State>(*m)) return std::get<link::State>(*m);
    return std::nullopt;
  }
  // States until `pred` holds (true) or `ms` pass (false).
  template <typename P>
  bool until(int ms, P pred) {
    const auto end = Clock::now() + std::chrono::milliseconds(ms);
    while (Clock::now() < end)
      if (auto s = state(200); s && pred(*s)) return true;
    return false;
  }
  bool hello() {
    if (!send(link::Hello{1, 1, "test-bridge"})) return false;
    auto m = next();
    return m && std::holds_alternative<link::Welcome>(*m);
  }
};

// A bridge that reconnects until it is welcomed (the server refuses one while the previous session
// is still being wound down).
std::unique_ptr<Bridge> welcomed(const std::string& path, int ms) {
  const auto end = Clock::now() + std::chrono::milliseconds(ms);
  while (Clock::now() < end) {
    auto b = std::make_unique<Bridge>(path);
    if (b->fd >= 0 && b->hello()) return b;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return nullptr;
}

double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

}  // namespace

TEST(BridgeLink, TeleoperationOnlyWhileIdleAndUntilItsTimeout) {
  Msvs m("bridge_teleop", 300);
  Bridge b(m.sock);
  ASSERT_GE(b.fd, 0) << "no bridge socket at " << m.sock;
  ASSERT_TRUE(b.hello());
  // The state stream at bridge.state_hz (50).
  ASSERT_TRUE(b.until(10000, [](const link::State& s) { return s.base_state == "READY" && s.odom_valid; }));
  const auto t0 = Clock::now();
  int states = 0;
  while (ms_since(t0) < 2000)
    if (b.state(200)) ++states;
  EXPECT_GE(states, 80) << "2 s at 50 Hz";
  EXPECT_LE(states, 120);

  // IDLE: a cmd_vel at 20 Hz drives the base; the first motion is measured within 150 ms.
  auto sent = Clock::now();
  double first_motion_ms = -1;
  double v_max = 0;
  while (ms_since(sent) < 1500) {
    b.send(link::CmdVel{0.2, 0.0});
    const auto tick = Clock::now();
    while (ms_since(tick) < 50)
      if (auto s = b.state(50)) {
        v_max = std::max(v_max, s->v_measured);
        if (first_motion_ms < 0 && s->v_measured > 0.02) first_motion_ms = ms_since(sent);
        EXPECT_EQ(s->loop_state_name, "IDLE");
      }
  }
  std::printf("first measured motion %.0f ms after the first cmd_vel; peak %.3f m/s\n", first_motion_ms, v_max);
  EXPECT_GE(first_motion_ms, 0);
  EXPECT_LT(first_motion_ms, 150);
  EXPECT_GT(v_max, 0.15);
  // Silence: zero within the 300 ms timeout (plus the base's deceleration).
  const auto quiet = Clock::now();
  EXPECT_TRUE(b.until(1500, [](const link::State& s) { return !s.teleop_active && std::abs(s.v_sent) < 1e-9; }));
  EXPECT_LT(ms_since(quiet), 450);
  EXPECT_TRUE(b.until(2000, [](const link::State& s) { return std::abs(s.v_measured) < 0.01; }));

  // Capture the reference and servo: the loop commands the base, cmd_vel is ignored.
  b.send(link::Command{link::CommandCode::kRefCapture, 1});
  ASSERT_TRUE(b.until(15000, [](const link::State& s) { return s.loop_state_name == "REFERENCE"; }));
  ASSERT_TRUE(b.until(15000, [](const link::State& s) { return s.loop_state_name == "IDLE"; }));
  b.send(link::Command{link::CommandCode::kStart, 2});
  ASSERT_TRUE(b.until(5000, [](const link::State& s) { return s.loop_state_name == "SERVOING"; }));
  const auto servo = Clock::now();
  while (ms_since(servo) < 1000) {
    b.send(link::CmdVel{0.3, 0.5});
    if (auto s = b.state(50)) {
      // The base stands at the goal (no displacement after the capture): the law commands about
      // zero, never the bridge's (0.3, 0.5).
      EXPECT_FALSE(s->teleop_active);
      EXPECT_TRUE(s->loop_state_name == "SERVOING" || s->loop_state_name == "CONVERGED") << s->loop_state_name;
      EXPECT_LT(std::abs(s->v_sent), 0.05);
      EXPECT_LT(std::abs(s->w_sent), 0.1);
    }
  }
  const nlohmann::json j = m.stop();
  ASSERT_TRUE(j.contains("bridge"));
  EXPECT_GE(j["bridge"]["cmd_vel_ignored"].get<int>(), 10);
  EXPECT_GE(j["bridge"]["teleop_expired"].get<int>(), 1);
  EXPECT_EQ(j["bridge"]["malformed"].get<int>(), 0);
}

TEST(BridgeLink, ADeadBridgeStopsTheBaseAndGarbageOrFloodsAreCounted) {
  Msvs m("bridge_dead", 5000);  // a long timeout: the hang-up, not the timeout, must stop the base
  {
    Bridge b(m.sock);
    ASSERT_GE(b.fd, 0);
    ASSERT_TRUE(b.hello());
    ASSERT_TRUE(b.until(10000, [](const link::State& s) { return s.base_state == "READY"; }));
    // A second bridge is refused while one is connected.
    Bridge other(m.sock);
    auto r = other.next();
    ASSERT_TRUE(r && std::holds_alternative<link::Refused>(*r));
    EXPECT_NE(std::get<link::Refused>(*r).reason.find("another bridge"), std::string::npos);
    const auto t = Clock::now();
    while (ms_since(t) < 800) {
      b.send(link::CmdVel{0.25, 0.0});
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_TRUE(b.until(1000, [](const link::State& s) { return s.v_measured > 0.15; }));
    // A flood: far above bridge.max_rate_hz (200) in one second.
    for (int k = 0; k < 1000; ++k) b.send(link::CmdVel{0.25, 0.0});
  }  // the bridge dies mid-command (its socket closes)
  const auto t = Clock::now();
  const auto w = welcomed(m.sock, 3000);
  ASSERT_TRUE(w);
  Bridge& watch = *w;
  EXPECT_TRUE(watch.until(2000, [](const link::State& s) { return !s.teleop_active && std::abs(s.v_sent) < 1e-9; }));
  EXPECT_LT(ms_since(t), 500) << "the hang-up ends the twist, not its 5 s timeout";
  EXPECT_TRUE(watch.until(2000, [](const link::State& s) { return std::abs(s.v_measured) < 0.01; }));
  // Garbage: counted, hung up on; the next bridge is served.
  const std::uint8_t junk[] = {'M', 'S', 'V', 'B', 9, 0, 10, 0, 16, 0, 0, 0};
  ASSERT_EQ(::send(watch.fd, junk, sizeof junk, MSG_NOSIGNAL), static_cast<ssize_t>(sizeof junk));
  bool hung_up = false;
  for (int k = 0; k < 200 && !hung_up; ++k) {
    pollfd p{watch.fd, POLLIN, 0};
    if (::poll(&p, 1, 50) > 0) {
      std::uint8_t buf[link::kMaxMessageBytes];
      hung_up = ::recv(watch.fd, buf, sizeof buf, 0) == 0;
    }
  }
  EXPECT_TRUE(hung_up);
  EXPECT_TRUE(welcomed(m.sock, 3000));
  const nlohmann::json j = m.stop();
  ASSERT_TRUE(j.contains("bridge"));
  EXPECT_GE(j["bridge"]["flooded"].get<int>(), 500);
  EXPECT_EQ(j["bridge"]["malformed"].get<int>(), 1);
  EXPECT_GE(j["bridge"]["refused"].get<int>(), 1);
  EXPECT_GE(j["bridge"]["disconnects"].get<int>(), 3);
}
