// Helpers of the HIL tests: the emulated SCOUT MINI (msvs-scout-emu) as a child process with its
// stdin/stdout as a command channel.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace msvs::agilex {

// An environment variable, or the fallback when it is unset or empty.
inline std::string env_or(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != 0 ? v : fallback;
}

// The folder of the running test program (the other HIL programs are built next to it).
inline std::string self_dir() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return ".";
  std::string p(buf, static_cast<std::size_t>(n));
  return p.substr(0, p.rfind('/'));
}

// The emulator process with its stdin/stdout as a command channel.
class EmuProcess {
 public:
  bool start(const std::string& exe, const std::string& iface, const std::vector<std::string>& extra = {}) {
    int in[2], out[2];
    if (::pipe(in) != 0 || ::pipe(out) != 0) return false;
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(in[0], STDIN_FILENO);
      ::dup2(out[1], STDOUT_FILENO);
      ::close(in[1]);
      ::close(out[0]);
      std::vector<std::string> args = {exe, "--iface", iface};
      args.insert(args.end(), extra.begin(), extra.end());
      std::vector<char*> argv;
      for (auto& x : args) argv.push_back(x.data());
      argv.push_back(nullptr);
      ::execv(exe.c_str(), argv.data());
      std::_Exit(127);
    }
    ::close(in[0]);
    ::close(out[1]);
    to_ = in[1];
    from_ = out[0];
    // Under software emulation the world (scene texture) takes a while to build.
    return pid_ > 0 && read_line(extra.empty() ? 5000 : 90000) == "ready";
  }
  ~EmuProcess() { stop(); }
  // Kills it at once (the base losing power).
  void kill_now() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int st = 0;
      ::waitpid(pid_, &st, 0);
      ::close(to_);
      ::close(from_);
      pid_ = -1;
    }
  }
  void stop() {
    if (pid_ > 0) {
      (void)ask("quit");
      ::close(to_);
      int st = 0;
      for (int i = 0; i < 100 && ::waitpid(pid_, &st, WNOHANG) == 0; ++i) ::usleep(10'000);
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, &st, 0);
      ::close(from_);
      pid_ = -1;
    }
  }
  std::string ask(const std::string& cmd) {
    const std::string l = cmd + "\n";
    if (::write(to_, l.data(), l.size()) != static_cast<ssize_t>(l.size())) return "";
    return read_line(2000);
  }
  struct Pose {
    double x = 0, y = 0, yaw = 0, v = 0, w = 0;
    int mode = -1, estop = 0;
    unsigned long long accepted = 0, ignored = 0;
    double cmd_v = 0, cmd_w = 0;
    long long cmd_age_ms = -1;
    double left = 0, right = 0;
  };
  Pose pose() {
    Pose p;
    std::istringstream s(ask("pose"));
    std::string tag;
    s >> tag >> p.x >> p.y >> p.yaw >> p.v >> p.w >> p.mode >> p.estop >> p.accepted >> p.ignored >> p.cmd_v >>
        p.cmd_w >> p.cmd_age_ms >> p.left >> p.right;
    return p;
  }

 private:
  std::string read_line(int timeout_ms) {
    for (;;) {
      const std::size_t nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return l;
      }
      pollfd p{from_, POLLIN, 0};
      if (::poll(&p, 1, timeout_ms) <= 0) return "";
      char b[512];
      const ssize_t n = ::read(from_, b, sizeof b);
      if (n <= 0) return "";
      buf_.append(b, static_cast<std::size_t>(n));
    }
  }
  pid_t pid_ = -1;
  int to_ = -1, from_ = -1;
  std::string buf_;
};

// The firmware as a child process (stderr to a log file).
class Firmware {
 public:
  bool start(const std::string& exe, const std::string& config, const std::string& log,
             const std::string& json = "/tmp/hil-run.json") {
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(fd, STDERR_FILENO);
      ::dup2(fd, STDOUT_FILENO);
      ::execl(exe.c_str(), exe.c_str(), "run", "--config", config.c_str(), "--json", json.c_str(),
              static_cast<char*>(nullptr));
      std::_Exit(127);
    }
    return pid_ > 0;
  }
  [[nodiscard]] pid_t pid() const { return pid_; }
  int stop() {
    if (pid_ <= 0) return -1;
    ::kill(pid_, SIGTERM);
    int st = 0;
    ::waitpid(pid_, &st, 0);
    pid_ = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }
  ~Firmware() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }

 private:
  pid_t pid_ = -1;
};

// The serial console seen from the operator's side of the pty (as picocom would).
class ConsoleClient {
 public:
  bool open(const std::string& path, int timeout_ms) {
    for (int t = 0; t < timeout_ms; t += 100) {
      fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY);
      if (fd_ >= 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (fd_ < 0) return false;
    termios t{};
    tcgetattr(fd_, &t);
    cfmakeraw(&t);
    tcsetattr(fd_, TCSANOW, &t);
    (void)read_until_prompt(3000);  // banner
    return true;
  }
  ~ConsoleClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  // Sends a line; returns the reply (echo removed).
  std::string ask(const std::string& cmd) {
    const std::string l = cmd + "\r";
    if (::write(fd_, l.data(), l.size()) != static_cast<ssize_t>(l.size())) return "";
    std::string r = read_until_prompt(5000);
    std::string out;
    for (char c : r)
      if (c != '\r') out += c;
    const auto nl = out.find('\n');  // the first line is the echo of the command
    return nl == std::string::npos ? out : out.substr(nl + 1);
  }

 private:
  std::string read_until_prompt(int timeout_ms) {
    std::string s;
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < end) {
      if (s.size() >= 6 && s.compare(s.size() - 6, 6, "msvs> ") == 0) {
        s.resize(s.size() - 6);
        return s;
      }
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      char b[1024];
      const ssize_t n = ::read(fd_, b, sizeof b);
      if (n > 0) s.append(b, static_cast<std::size_t>(n));
    }
    return s;
  }
  int fd_ = -1;
};

}  // namespace msvs::agilex
