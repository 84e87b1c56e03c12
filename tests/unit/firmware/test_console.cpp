// The serial console: line editing, suggestions, and a real pty round trip (as picocom would use it).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <thread>

#include "console.hpp"
#include "console_verbs.hpp"

namespace msvs {
namespace {

TEST(Console, LineEditing) {
  Console c;
  std::string echo;
  auto lines = c.feed("stx\x7fop\r\nsta", 11, &echo);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "stop");
  EXPECT_EQ(echo, "stx\b \bop\r\nsta");
  lines = c.feed("tus\n", 4, nullptr);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "status");
  lines = c.feed("junk\x03", 5, nullptr);  // Ctrl-C drops the line
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0], "");
}

TEST(Console, Suggestions) {
  const std::vector<std::string> k = {"help", "status", "start", "stop", "param"};
  EXPECT_EQ(suggest_command("stauts", k), "status");
  EXPECT_EQ(suggest_command("hlep", k), "help");
  EXPECT_EQ(suggest_command("parm", k), "param");
  EXPECT_EQ(suggest_command("xyzzyx", k), "");
}

TEST(Console, PtyRoundTrip) {
  const std::string link = ::testing::TempDir() + "/msvs-console-test";
  Console c;
  ASSERT_TRUE(c.open("pty", link, 0).ok());
  const int fd = ::open(link.c_str(), O_RDWR | O_NOCTTY);
  ASSERT_GE(fd, 0);
  termios t{};
  tcgetattr(fd, &t);
  cfmakeraw(&t);
  tcsetattr(fd, TCSANOW, &t);
  ASSERT_EQ(::write(fd, "ping\r", 5), 5);
  std::string got;
  for (int i = 0; i < 20 && got.find("msvs> ") == std::string::npos; ++i) {
    c.poll_once(50, [](const std::string& l) { return l == "ping" ? std::string("pong\nline 2") : "?"; });
    pollfd p{fd, POLLIN, 0};
    while (::poll(&p, 1, 20) > 0) {
      char b[256];
      const ssize_t n = ::read(fd, b, sizeof b);
      if (n <= 0) break;
      got.append(b, static_cast<std::size_t>(n));
    }
  }
  ::close(fd);
  EXPECT_EQ(got, "msvs console: type help\r\nmsvs> ping\r\npong\r\nline 2\r\nmsvs> ");
}

// The verb table without threads or hardware: a fake service records what the console asked.
struct FakeTarget final : ConsoleTarget {
  RunConfig cfg;
  std::vector<Request> posted;
  std::vector<std::pair<std::string, std::string>> params;
  void read_status(LoopStatus& s, LoopPerf& p) const override {
    s = LoopStatus{};
    s.state = LoopState::kServoing;
    s.iteration = 7;
    p = LoopPerf{};
    p.cycles = 42;
  }
  [[nodiscard]] RunConfig config() const override { return cfg; }
  void post(Request r) override { posted.push_back(r); }
  Status post_param(const std::string& k, const std::string& v) override {
    RunConfig c = cfg;
    if (auto st = set_param(c, k, v, true); !st) return st;
    params.emplace_back(k, v);
    return ok_status();
  }
  [[nodiscard]] std::string can_report() const override { return "bus fake"; }
  [[nodiscard]] std::string camera_report() const override { return "camera fake"; }
  [[nodiscard]] std::string version() const override { return "msvs test"; }
};

TEST(ConsoleVerbs, EveryVerbAnswersAndHelpComesFromTheTable) {
  FakeTarget t;
  const std::string help = console_dispatch(t, "help");
  for (const ConsoleVerb& v : console_verbs()) EXPECT_NE(help.find(v.usage), std::string::npos) << v.name;
  EXPECT_EQ(console_dispatch(t, ""), "");
  EXPECT_NE(console_dispatch(t, "status").find("state SERVOING reference none iteration 7"), std::string::npos);
  EXPECT_NE(console_dispatch(t, "perf").find("cycles 42"), std::string::npos);
  EXPECT_EQ(console_dispatch(t, "version"), "msvs test");
  EXPECT_EQ(console_dispatch(t, "can stats"), "bus fake");
  EXPECT_EQ(console_dispatch(t, "camera stats"), "camera fake");
  EXPECT_EQ(console_dispatch(t, "telemetry stats"), "telemetry: off");
  EXPECT_NE(console_dispatch(t, "telemetry").find("usage: telemetry stats"), std::string::npos);
  EXPECT_EQ(console_dispatch(t, "can"), "error: usage: can stats");
  EXPECT_EQ(console_dispatch(t, "ref"), "error: usage: ref capture");
  for (const char* c : {"start", "stop", "estop", "clear", "ref capture"})
    EXPECT_EQ(console_dispatch(t, c).rfind("ok:", 0), 0u) << c;
  EXPECT_EQ(t.posted, (std::vector<Request>{Request::kStart, Request::kStop, Request::kEstop, Request::kClear,
                                            Request::kRefCapture}));
}

TEST(ConsoleVerbs, ParametersAndTyposNameTheProblem) {
  FakeTarget t;
  EXPECT_EQ(console_dispatch(t, "param get servo.gain_v"), "servo.gain_v = 0.1");
  EXPECT_NE(console_dispatch(t, "param get servo.gian_v").find("did you mean 'servo.gain_v'"), std::string::npos);
  EXPECT_EQ(console_dispatch(t, "param set servo.gain_v 0.2"), "ok: servo.gain_v = 0.2 (applied at the next cycle)");
  EXPECT_NE(console_dispatch(t, "param set servo.v_max 9").find("out of range"), std::string::npos);
  EXPECT_EQ(console_dispatch(t, "param set servo.gain_v"), "error: usage: param set KEY VALUE");
  EXPECT_NE(console_dispatch(t, "param list").find("servo.gain_v = 0.1  (live)"), std::string::npos);
  EXPECT_EQ(t.params, (std::vector<std::pair<std::string, std::string>>{{"servo.gain_v", "0.2"}}));
  EXPECT_EQ(console_dispatch(t, "stauts"), "error: unknown command 'stauts' (did you mean 'status'?); type help");
  EXPECT_EQ(console_dispatch(t, "log level"), "log.level = info");
  EXPECT_EQ(console_dispatch(t, "log level debug"), "ok: log level debug");
  EXPECT_NE(console_dispatch(t, "log level loud").find("error:"), std::string::npos);
}
}  // namespace
}  // namespace msvs
