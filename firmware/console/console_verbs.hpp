// The serial console's verbs as one table: each verb's usage line (the `help` text is made from it)
// and its handler. The handlers see the running service through ConsoleTarget only, so unit tests
// and the fuzzer drive every verb without threads or hardware (run.cpp adapts the loop, the CAN and
// camera threads to it).
#pragma once

#include <string>
#include <vector>

#include "servo_loop.hpp"

namespace msvs {

class ConsoleTarget {
 public:
  virtual ~ConsoleTarget() = default;
  virtual void read_status(LoopStatus& s, LoopPerf& p) const = 0;
  [[nodiscard]] virtual RunConfig config() const = 0;
  virtual void post(Request r) = 0;
  virtual Status post_param(const std::string& key, const std::string& value) = 0;
  [[nodiscard]] virtual std::string can_report() const = 0;
  [[nodiscard]] virtual std::string camera_report() const = 0;
  // The MCAP recorder's and the live view's counters (docs/telemetry.md).
  [[nodiscard]] virtual std::string telemetry_report() const { return "telemetry: off"; }
  // The ROS 2 bridge link's counters and the teleoperation state (docs/ros2-bridge.md).
  [[nodiscard]] virtual std::string bridge_report() const { return "bridge: off"; }
  // The simulated world's true pose ("" on real hardware).
  [[nodiscard]] virtual std::string truth() const { return ""; }
  [[nodiscard]] virtual std::string version() const = 0;
  // Simulated hardware only (the desk's soak and fault tests): "busoff", "teleport X Y YAW_DEG".
  virtual std::string sim(const std::string& what, const std::string& rest) {
    (void)what;
    (void)rest;
    return "error: no simulated hardware in this configuration";
  }
};

struct ConsoleVerb {
  const char* name;
  const char* usage;  // one help line
  std::string (*run)(ConsoleTarget& t, const std::string& a, const std::string& rest);
};

// The table, in help order.
const std::vector<ConsoleVerb>& console_verbs();
// The help text (one line per verb, from the table).
std::string console_help();
// printf into a std::string (at most 511 characters).
std::string fmt(const char* f, ...) __attribute__((format(printf, 1, 2)));

// Answers one console line ("" for an empty line; "error: ..." for a typo, with a suggestion).
std::string console_dispatch(ConsoleTarget& t, const std::string& line);

}  // namespace msvs
