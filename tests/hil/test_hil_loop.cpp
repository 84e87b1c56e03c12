// Closed-loop HIL: msvs (real SocketCAN on vcan0) drives the emulated SCOUT MINI (its own process),
// whose true pose feeds the simulated camera rendering the wall into the shared-memory ring the
// firmware reads. The test is the operator: it drives the serial console over the firmware's pty
// (ref capture, start, status), moves the base to the start pose, and finally kills the base
// mid-run. Paths: MSVS_FIRMWARE, MSVS_SCOUT_EMU, MSVS_HIL_CONFIG (defaults: next to this program).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <termios.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <regex>
#include <thread>

#include "hil_process.hpp"
#include "msvs/drivers/agilex_v2.hpp"
#include "msvs/drivers/socketcan.hpp"

namespace msvs::agilex {
namespace {

std::string field(const std::string& status, const std::string& key) {
  std::smatch m;
  const std::regex re(key + " ([^ \n]+)");
  return std::regex_search(status, m, re) ? m[1].str() : "";
}

// Polls `status` every 0.5 s until pred holds; with `progress`, prints the state line every 30 s
// (the VM's console is the only window into a long run).
bool wait_for(ConsoleClient& c, const std::function<bool(const std::string&)>& pred, int timeout_s, std::string& last,
              bool progress = false) {
  for (int i = 0; i < timeout_s * 2; ++i) {
    last = c.ask("status");
    if (pred(last)) return true;
    if (progress && i % 60 == 59)
      std::printf("HIL progress %d s: %s\n", (i + 1) / 2, last.substr(0, last.find('\n')).c_str());
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  return false;
}

TEST(HilLoop, ServoesTheEmulatedBaseThenFaultsWhenTheBaseDies) {
  const std::string dir = self_dir();
  const std::string fw_exe = env_or("MSVS_FIRMWARE", dir + "/msvs");
  const std::string emu_exe = env_or("MSVS_SCOUT_EMU", dir + "/msvs-scout-emu");
  const std::string config = env_or("MSVS_HIL_CONFIG", dir + "/hil.toml");
  const std::string logdir = env_or("MSVS_HIL_LOG_DIR", "/tmp");
  const std::string iface = env_or("MSVS_HIL_IFACE", "vcan0");

  EmuProcess emu;
  ASSERT_TRUE(emu.start(emu_exe, iface, {"--world", config, "--rt-priority", "20"})) << "emulator did not start";
  Firmware fw;
  ASSERT_TRUE(fw.start(fw_exe, config, logdir + "/msvs-run.log"));
  ConsoleClient con;
  ASSERT_TRUE(con.open("/tmp/msvs-console", 20000)) << "no console pty";

  std::string st;
  ASSERT_TRUE(wait_for(
      con, [](const std::string& s) { return s.find("base READY") != std::string::npos && field(s, "frame") != "0"; },
      30, st))
      << st;
  EXPECT_NE(con.ask("stauts").find("did you mean 'status'"), std::string::npos);
  EXPECT_NE(con.ask("param set servo.v_max 9").find("out of range"), std::string::npos);
  // Operator: capture the reference at the desired pose (20 fused captures: ~16 s in the VM), carry
  // the robot to the start, servo.
  EXPECT_NE(con.ask("ref capture").find("ok"), std::string::npos);
  ASSERT_TRUE(wait_for(
      con, [](const std::string& s) { return s.find("reference ready") != std::string::npos; }, 90, st))
      << st;
  EXPECT_EQ(emu.ask("teleport -0.5 0.1 10"), "ok");
  EXPECT_NE(con.ask("start").find("ok"), std::string::npos);
  const auto t0 = std::chrono::steady_clock::now();
  const bool converged = wait_for(
      con,
      [](const std::string& s) {
        return s.find("state CONVERGED") != std::string::npos || s.find("state FAULT") != std::string::npos;
      },
      900, st, true);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const EmuProcess::Pose p = emu.pose();
  const double t_err = std::hypot(p.x, p.y), r_err = std::abs(p.yaw) * 180 / M_PI;
  std::printf("HIL closed loop: %s after %.0f s; true error %.1f mm (x %.1f, y %.1f), %.2f deg\n%s\n",
              converged ? "ended" : "timed out", secs, 1000 * t_err, 1000 * p.x, 1000 * p.y, r_err, st.c_str());
  std::printf("%s\n%s\n%s\n", con.ask("perf").c_str(), con.ask("can stats").c_str(), con.ask("camera stats").c_str());
  ASSERT_TRUE(converged);
  EXPECT_NE(st.find("state CONVERGED"), std::string::npos);
  // The acceptance on ground truth: the paper's 2-DoF law to its fixed point, then docking
  // (hil.toml: servo.dock = true) for the lateral offset that law cannot remove.
  EXPECT_LT(t_err, 0.01) << "within 1 cm of the reference pose";
  EXPECT_LT(r_err, 0.5) << "within 0.5 deg of the reference heading";

  // Servo again from a new offset, then the base dies mid-run.
  EXPECT_EQ(emu.ask("teleport -0.3 0 0"), "ok");
  EXPECT_NE(con.ask("start").find("ok"), std::string::npos);
  ASSERT_TRUE(wait_for(
      con, [](const std::string& s) { return s.find("state SERVOING") != std::string::npos; }, 10, st));
  std::this_thread::sleep_for(std::chrono::seconds(2));
  emu.kill_now();
  ASSERT_TRUE(wait_for(
      con, [](const std::string& s) { return s.find("state FAULT") != std::string::npos; }, 10, st))
      << st;
  EXPECT_NE(st.find("command v +0.0000 m/s w +0.0000 rad/s"), std::string::npos) << st;
  // What is on the bus now: the firmware's motion frames, all zero.
  auto bus = SocketCan::open(iface);
  ASSERT_TRUE(bus.ok());
  int motion = 0, nonzero = 0;
  const std::int64_t end = monotonic_ns() + 500'000'000;
  while (monotonic_ns() < end) {
    auto rx = (*bus)->receive(end);
    if (!rx || !rx->has_value()) continue;
    const CanFrame& f = (*rx)->frame;
    if (f.id != kIdMotionCommand) continue;
    ++motion;
    for (int k = 0; k < f.dlc; ++k) nonzero += f.data[static_cast<std::size_t>(k)] != 0 ? 1 : 0;
  }
  std::printf("after the base died: %d motion frames in 500 ms, %d non-zero bytes\n%s\n", motion, nonzero, st.c_str());
  EXPECT_GT(motion, 0) << "the driver keeps sending (zero) motion frames";
  EXPECT_EQ(nonzero, 0);
  EXPECT_EQ(fw.stop(), 0) << "SIGTERM: clean exit";
}

}  // namespace
}  // namespace msvs::agilex
