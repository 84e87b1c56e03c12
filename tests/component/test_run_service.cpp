// `msvs run` as systemd sees it: the sd_notify protocol on a datagram socket (READY=1 once every
// stage makes progress, WATCHDOG=1 only while they do, STOPPING=1 on SIGTERM, exit 0), and no
// READY/WATCHDOG while a stage is unhealthy (here: no camera frames).
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace {

struct Notify {
  int fd = -1;
  std::string path;
  explicit Notify(const std::string& p) : path(p) {
    ::unlink(p.c_str());
    fd = ::socket(AF_UNIX, SOCK_DGRAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, p.c_str(), sizeof a.sun_path - 1);
    EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  }
  ~Notify() {
    ::close(fd);
    ::unlink(path.c_str());
  }
  // Messages received within the timeout.
  std::vector<std::string> collect(int ms) {
    std::vector<std::string> out;
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      char b[512];
      const ssize_t n = ::recv(fd, b, sizeof b, 0);
      if (n > 0) out.emplace_back(b, static_cast<std::size_t>(n));
    }
    return out;
  }
};

pid_t start(const std::string& config, const std::string& sock) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::setenv("NOTIFY_SOCKET", sock.c_str(), 1);
    ::setenv("WATCHDOG_USEC", "600000", 1);
    ::execl(MSVS_BIN, MSVS_BIN, "run", "--config", config.c_str(), static_cast<char*>(nullptr));
    std::_Exit(127);
  }
  return pid;
}

int count(const std::vector<std::string>& m, const std::string& what) {
  int n = 0;
  for (const auto& s : m) n += s.find(what) != std::string::npos ? 1 : 0;
  return n;
}

std::string write_config(const std::string& name, const std::string& text) {
  const std::string p = ::testing::TempDir() + "/" + name;
  std::ofstream(p) << text;
  return p;
}

TEST(RunService, NotifiesReadyWatchdogAndStopping) {
  Notify n(::testing::TempDir() + "/msvs-notify-ok");
  const std::string cfg = write_config("svc_ok.toml", "[camera]\nsize = 32\n[fusion]\nmethod = \"mean\"\n");
  const pid_t pid = start(cfg, n.path);
  // 6 s: READY can take seconds under ASan on a loaded 2-core machine (a 4 s window once saw 2 pings).
  const auto msgs = n.collect(6000);
  EXPECT_GE(count(msgs, "READY=1"), 1);
  EXPECT_GE(count(msgs, "WATCHDOG=1"), 3) << "about every 300 ms";
  EXPECT_GE(count(msgs, "STATUS=IDLE"), 1);
  ::kill(pid, SIGTERM);
  const auto last = n.collect(1500);
  EXPECT_GE(count(last, "STOPPING=1"), 1);
  int st = 0;
  ::waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 0);
}

TEST(RunService, NoWatchdogWhileTheCameraIsSilent) {
  Notify n(::testing::TempDir() + "/msvs-notify-bad");
  const std::string cfg = write_config(
      "svc_bad.toml",
      "[camera]\ntransport = \"shm\"\nring = \"msvs-test-no-such-ring\"\nsize = 32\n[fusion]\nmethod = \"mean\"\n");
  const pid_t pid = start(cfg, n.path);
  const auto msgs = n.collect(3000);
  EXPECT_EQ(count(msgs, "READY=1"), 0);
  EXPECT_EQ(count(msgs, "WATCHDOG=1"), 0);
  EXPECT_GE(count(msgs, "unhealthy"), 1);
  ::kill(pid, SIGTERM);
  int st = 0;
  ::waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFEXITED(st));
}

}  // namespace
