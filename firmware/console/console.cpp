#include "console.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "config.hpp"  // edit_distance

namespace msvs {

namespace {

speed_t baud_constant(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 921600:
      return B921600;
    default:
      return B115200;
  }
}

void make_raw(int fd, int baud) {
  termios t{};
  if (tcgetattr(fd, &t) != 0) return;
  cfmakeraw(&t);
  if (baud > 0) {
    cfsetispeed(&t, baud_constant(baud));
    cfsetospeed(&t, baud_constant(baud));
  }
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  (void)tcsetattr(fd, TCSANOW, &t);
}

}  // namespace

Console::~Console() {
  if (own_fd_ && in_fd_ >= 0) ::close(in_fd_);
  if (!link_.empty()) {
    std::error_code ec;
    std::filesystem::remove(link_, ec);
  }
}

Status Console::open(const std::string& device, const std::string& link, int baud) {
  if (device == "stdio") {
    in_fd_ = STDIN_FILENO;
    out_fd_ = STDOUT_FILENO;
    echo_ = false;
  } else if (device == "pty") {
    const int m = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (m < 0 || ::grantpt(m) != 0 || ::unlockpt(m) != 0)
      return runtime_error(std::string("console: cannot create a pty: ") + std::strerror(errno));
    const char* name = ::ptsname(m);
    pty_path_ = name != nullptr ? name : "";
    // Our writes are the slave's input: without raw mode its line discipline would echo them back
    // to us (and a banner would read as a command). termios on the master sets the slave's.
    make_raw(m, 0);
    in_fd_ = out_fd_ = m;
    own_fd_ = true;
    echo_ = true;
    if (!link.empty()) {
      std::error_code ec;
      std::filesystem::remove(link, ec);
      std::filesystem::create_symlink(pty_path_, link, ec);
      if (ec) return runtime_error("console: cannot link " + link + " -> " + pty_path_ + ": " + ec.message());
      link_ = link;
    }
  } else {
    const int fd = ::open(device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd < 0) return runtime_error("console: cannot open " + device + ": " + std::strerror(errno));
    make_raw(fd, baud);
    in_fd_ = out_fd_ = fd;
    own_fd_ = true;
    echo_ = true;
  }
  if (in_fd_ != STDIN_FILENO) (void)::fcntl(in_fd_, F_SETFL, ::fcntl(in_fd_, F_GETFL) | O_NONBLOCK);
  write("msvs console: type help\r\nmsvs> ");
  return ok_status();
}

void Console::write(const std::string& text) {
  if (out_fd_ < 0) return;
  std::size_t off = 0;
  int spins = 0;
  while (off < text.size() && spins < 50) {
    const ssize_t n = ::write(out_fd_, text.data() + off, text.size() - off);
    if (n > 0) {
      off += static_cast<std::size_t>(n);
    } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
      // Nobody reads the pty (or the UART is slow): wait a little, then drop rather than block.
      pollfd p{out_fd_, POLLOUT, 0};
      (void)::poll(&p, 1, 10);
      ++spins;
    } else {
      return;
    }
  }
}

std::vector<std::string> Console::feed(const char* data, std::size_t n, std::string* echo) {
  std::vector<std::string> lines;
  for (std::size_t i = 0; i < n; ++i) {
    const char c = data[i];
    if (c == '\r' || c == '\n') {
      if (c == '\n' && !line_.empty() && line_.back() == '\r') line_.pop_back();
      if (echo != nullptr) *echo += "\r\n";
      lines.push_back(line_);
      line_.clear();
      // A CR LF pair ends one line, not two.
      if (c == '\r' && i + 1 < n && data[i + 1] == '\n') ++i;
    } else if (c == 0x7f || c == 0x08) {
      if (!line_.empty()) {
        line_.pop_back();
        if (echo != nullptr) *echo += "\b \b";
      }
    } else if (c == 0x03) {  // Ctrl-C: drop the line
      line_.clear();
      if (echo != nullptr) *echo += "^C\r\n";
      lines.emplace_back();
    } else if (static_cast<unsigned char>(c) >= 0x20 && line_.size() < 256) {
      line_ += c;
      if (echo != nullptr) *echo += c;
    }
  }
  return lines;
}

void Console::poll_once(int timeout_ms, const Handler& h) {
  if (in_fd_ < 0) return;
  pollfd p{in_fd_, POLLIN, 0};
  if (::poll(&p, 1, timeout_ms) <= 0) return;
  char buf[512];
  const ssize_t n = ::read(in_fd_, buf, sizeof buf);
  if (n <= 0) return;  // EAGAIN, or the other end of the pty closed (it may reopen)
  std::string echo;
  const auto lines = feed(buf, static_cast<std::size_t>(n), echo_ ? &echo : nullptr);
  if (!echo.empty()) write(echo);
  for (const std::string& l : lines) {
    std::string reply = h(l);
    std::string out;
    for (const char c : reply) {
      if (c == '\n') out += '\r';
      out += c;
    }
    if (!out.empty() && out.back() != '\n') out += "\r\n";
    write(out + "msvs> ");
  }
}

std::string suggest_command(const std::string& word, const std::vector<std::string>& known) {
  std::string best;
  std::size_t bd = 3;
  for (const std::string& k : known) {
    const std::size_t d = edit_distance(word, k);
    if (d < bd || (d == bd && best.empty() && k.rfind(word, 0) == 0)) {
      bd = d;
      best = k;
    }
  }
  return best;
}

}  // namespace msvs
