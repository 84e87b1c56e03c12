// The ROS 2 tests' processes: msvs run on firmware/config/sim.toml (the emulated SCOUT MINI and the
// simulated camera) with the bridge link, and msvs-ros2-bridge on a DDS domain of the test's own,
// all DDS traffic on 127.0.0.1 with multicast off (the peers name each other in CYCLONEDDS_URI or
// Fast DDS' initial peers).
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace msvs_test {

using Clock = std::chrono::steady_clock;
inline double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

// Cyclone DDS on loopback only, unicast discovery to 127.0.0.1's participant ports.
inline const char* kCycloneLoopback =
    "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>9</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery>"
    "</Domain></CycloneDDS>";

inline std::string tmp_path(const std::string& name) { return std::string(MSVS_TEST_TMP) + "/" + name; }

inline pid_t spawn(const std::vector<std::string>& argv, const std::string& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (!log.empty()) {
      std::FILE* f = std::freopen(log.c_str(), "w", stderr);
      (void)f;
    }
    std::vector<char*> a;
    for (const std::string& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    ::execv(a[0], a.data());
    std::_Exit(127);
  }
  return pid;
}

// msvs run on sim.toml, held IDLE (no autostart, no exit on convergence, no displacement after the
// reference: the base stands at the goal), with the bridge link at `sock`.
struct Msvs {
  pid_t pid = -1;
  std::string sock, json;
  Msvs(const std::string& name, int cmd_vel_timeout_ms) {
    sock = tmp_path(name + ".sock");
    json = tmp_path(name + ".json");
    std::ifstream in(MSVS_SIM_TOML);
    std::stringstream ss;
    ss << in.rdbuf();
    std::string cfg = ss.str();
    auto set = [&cfg](const std::string& from, const std::string& to) {
      const auto at = cfg.find(from);
      if (at != std::string::npos) cfg.replace(at, from.size(), to);
    };
    set("autostart = true", "autostart = false");
    set("exit_on_converged = true", "exit_on_converged = false");
    set("max_cycles = 1500", "max_cycles = 0");
    set("[world]\n", "[world]\ndisplace_after_reference = false\n");
    cfg += "\n[bridge]\nsocket = \"" + sock + "\"\ncmd_vel_timeout_ms = " + std::to_string(cmd_vel_timeout_ms) +
           "\nimage_hz = 5\n";
    const std::string path = tmp_path(name + ".toml");
    std::ofstream(path) << cfg;
    ::unlink(sock.c_str());
    pid = spawn({MSVS_BIN, "run", "--config", path, "--json", json}, tmp_path(name + ".msvs.log"));
  }
  nlohmann::json stop() {
    ::kill(pid, SIGTERM);
    int st = 0;
    ::waitpid(pid, &st, 0);
    pid = -1;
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

struct BridgeProcess {
  pid_t pid = -1;
  BridgeProcess(const std::string& sock, int domain, std::vector<std::string> extra, const std::string& log) {
    std::vector<std::string> argv = {MSVS_ROS2_BRIDGE_BIN, "--socket", sock, "--domain", std::to_string(domain)};
    for (auto& e : extra) argv.push_back(std::move(e));
    pid = spawn(argv, log);
  }
  void kill9() {
    if (pid <= 0) return;
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
    pid = -1;
  }
  int stop() {
    ::kill(pid, SIGTERM);
    int st = 0;
    ::waitpid(pid, &st, 0);
    pid = -1;
    return st;
  }
  ~BridgeProcess() { kill9(); }
};

}  // namespace msvs_test
