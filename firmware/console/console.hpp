// Serial debug console: a line-oriented shell on a tty (or a pty, or stdio) served by the low-
// priority operator thread, never by the loop. Non-blocking I/O with poll(); the input line is edited
// in place (backspace), characters are echoed on ttys so picocom/screen show what is typed, replies
// end with CR LF, a prompt follows every reply. Pure line handling is split from the fd so it can
// be tested without a terminal.
#pragma once

#include <functional>
#include <string>

#include "msvs/hal/status.hpp"

namespace msvs {

class Console {
 public:
  using Handler = std::function<std::string(const std::string& line)>;
  ~Console();
  // device: "stdio", "pty" (creates one; its path in pty_path(), a symlink at `link` when given) or
  // a tty path (raw mode at `baud`).
  Status open(const std::string& device, const std::string& link, int baud);
  // Waits up to timeout_ms for input and answers every complete line.
  void poll_once(int timeout_ms, const Handler& h);
  void write(const std::string& text);
  [[nodiscard]] const std::string& pty_path() const { return pty_path_; }
  [[nodiscard]] bool is_open() const { return in_fd_ >= 0; }

  // Feeds raw input bytes; returns the completed lines (exposed for tests).
  std::vector<std::string> feed(const char* data, std::size_t n, std::string* echo);

 private:
  int in_fd_ = -1, out_fd_ = -1;
  bool echo_ = false, own_fd_ = false;
  std::string line_, pty_path_, link_;
};

// The first word of a console line and its suggestion when unknown ("" when nothing is close).
std::string suggest_command(const std::string& word, const std::vector<std::string>& known);

}  // namespace msvs
