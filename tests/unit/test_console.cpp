// The serial console: line editing, suggestions, and a real pty round trip (as picocom would use it).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <thread>

#include "console.hpp"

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

}  // namespace
}  // namespace msvs
