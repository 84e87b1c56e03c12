// HIL scenarios: the real SocketCAN driver and the SCOUT MINI driver on a kernel CAN interface
// (vcan0 in the VM that tests/hil/run_vm.sh boots, or natively where the host has vcan), against the
// emulated base running as its own process (msvs-scout-emu). Every scenario records the bus in
// candump -l format (MSVS_HIL_LOG_DIR/<scenario>.log), as a second listener on the same interface.
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "hil_process.hpp"
#include "msvs/drivers/agilex_base.hpp"
#include "msvs/drivers/socketcan.hpp"

namespace msvs::agilex {
namespace {

constexpr std::int64_t kMs = 1'000'000;

// candump -l equivalent on its own socket.
class Recorder {
 public:
  void start(const std::string& iface, const std::string& path) {
    auto bus = SocketCan::open(iface);
    auto w = CandumpWriter::open(path, iface);
    if (!bus || !w) return;
    bus_ = std::move(bus.value());
    writer_ = std::move(w.value());
    thread_ = std::thread([this] {
      while (!stop_.load()) {
        auto rx = bus_->receive(monotonic_ns() + 20 * kMs);
        if (rx && rx->has_value()) writer_->write(**rx);
      }
    });
  }
  ~Recorder() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
  }
  std::uint64_t lines() const { return writer_ ? writer_->lines() : 0; }

 private:
  std::unique_ptr<SocketCan> bus_;
  std::unique_ptr<CandumpWriter> writer_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
};

class Hil : public ::testing::Test {
 protected:
  void SetUp() override {
    iface_ = env_or("MSVS_CAN_IFACE", "vcan0");
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    log_path_ = env_or("MSVS_HIL_LOG_DIR", "/tmp") + "/" + name + ".log";
    recorder_.start(iface_, log_path_);
    ASSERT_TRUE(emu_.start(env_or("MSVS_SCOUT_EMU", self_dir() + "/msvs-scout-emu"), iface_))
        << "emulator did not start on " << iface_;
    auto bus = SocketCan::open(iface_);
    ASSERT_TRUE(bus.ok()) << bus.error().message;
    bus_ = std::move(bus.value());
    link_ = std::make_unique<BaseLink>(*bus_, base_);
    base_.start(clock_.now_ns());
  }

  // Runs the link for `ms`, commanding (v, w) every 10 ms when `command`.
  void spin(std::int64_t ms, double v = 0, double w = 0, bool command = false) {
    const std::int64_t end = clock_.now_ns() + ms * kMs;
    while (clock_.now_ns() < end) {
      if (command) base_.set_command(v, w, clock_.now_ns());
      const Status s = link_->spin_until(std::min(end, clock_.now_ns() + 10 * kMs), clock_);
      ASSERT_TRUE(s.ok()) << s.error().message;
    }
  }
  bool spin_until(BaseState want, std::int64_t max_ms, double v = 0, double w = 0, bool command = false) {
    const std::int64_t end = clock_.now_ns() + max_ms * kMs;
    while (base_.state() != want && clock_.now_ns() < end) spin(5, v, w, command);
    return base_.state() == want;
  }
  void ready() {
    ASSERT_TRUE(spin_until(BaseState::kReady, 3000))
        << to_string(base_.state()) << " faults " << fault_names(base_.faults());
  }
  void clear_and_ready() {
    base_.clear_errors(clock_.now_ns());
    ASSERT_TRUE(spin_until(BaseState::kReady, 3000))
        << to_string(base_.state()) << " faults " << fault_names(base_.faults());
  }

  std::string iface_, log_path_;
  Recorder recorder_;
  EmuProcess emu_;
  LinuxClock clock_;
  std::unique_ptr<SocketCan> bus_;
  ScoutMiniBase base_;
  std::unique_ptr<BaseLink> link_;
};

TEST_F(Hil, ModeEnable) {
  EXPECT_EQ(emu_.pose().mode, 0);  // standby at power-up
  ready();
  EXPECT_EQ(emu_.pose().mode, 1);
  EXPECT_GE(base_.counters().mode_requests, 1u);
  EXPECT_TRUE(base_.feedback().have_system);
  EXPECT_GT(base_.feedback().system.battery_v, 20.0);
}

TEST_F(Hil, DriveOdometryAndStop) {
  ready();
  spin(2000, 0.5, 0.3, true);
  EmuProcess::Pose p = emu_.pose();
  EXPECT_NEAR(p.v, 0.5, 1e-6);
  EXPECT_NEAR(base_.feedback().motion.linear_mps, 0.5, 1e-3);
  EXPECT_NEAR(base_.feedback().motion.angular_radps, 0.3, 1e-3);
  spin(1000, 0, 0, true);
  p = emu_.pose();
  EXPECT_EQ(p.v, 0.0);
  EXPECT_EQ(p.w, 0.0);
  spin(100);
  // Odometry read back over CAN agrees with the emulator's truth.
  const auto& o = base_.feedback().odometry;
  EXPECT_NEAR(o.left_mm * 1e-3, p.left, 2e-3);
  EXPECT_NEAR(o.right_mm * 1e-3, p.right, 2e-3);
  const double yaw_odo = (o.right_mm - o.left_mm) * 1e-3 / 0.49;
  EXPECT_NEAR(yaw_odo, p.yaw, 0.01);
  EXPECT_GT(0.5 * (p.left + p.right), 0.8);
  const double still = p.x;
  spin(300);
  EXPECT_EQ(emu_.pose().x, still);
  EXPECT_GT(recorder_.lines(), 500u);
}

TEST_F(Hil, FeedbackLossFaultsAndZeroesWithinThreePeriods) {
  ready();
  spin(500, 0.3, 0, true);
  ASSERT_EQ(emu_.ask("silence 1"), "ok");
  ASSERT_TRUE(spin_until(BaseState::kFault, 1000, 0.3, 0, true));
  EXPECT_TRUE(base_.faults() & kFaultFeedbackStale) << fault_names(base_.faults());
  // From the last motion-state frame to the fault: 3 periods (60 ms), plus VM scheduling slack.
  const std::int64_t age = base_.age_ns(kStreamMotion, base_.state_since());
  std::printf("feedback loss detected %.1f ms after the last motion-state frame\n", static_cast<double>(age) / 1e6);
  EXPECT_GE(age, 60 * kMs);
  EXPECT_LE(age, 60 * kMs + 15 * kMs);
  spin(100, 0.3, 0, true);
  const EmuProcess::Pose p = emu_.pose();
  EXPECT_EQ(p.cmd_v, 0.0);
  EXPECT_LE(p.cmd_age_ms, 40);  // zero commands keep coming at 50 Hz
  ASSERT_EQ(emu_.ask("silence 0"), "ok");
  spin(200);
  clear_and_ready();
}

TEST_F(Hil, GarbageAndUnknownFramesCountedNotFatal) {
  ready();
  spin(200, 0.2, 0, true);
  // Four bursts of 100 (one burst stays well inside the socket's default receive buffer).
  for (int i = 0; i < 4; ++i) {
    ASSERT_EQ(emu_.ask("garbage 100"), "ok");
    spin(100, 0.2, 0, true);
  }
  spin(100, 0.2, 0, true);
  EXPECT_EQ(base_.state(), BaseState::kReady) << fault_names(base_.faults());
  const auto& c = base_.counters();
  EXPECT_GT(c.unknown_id, 0u);
  EXPECT_GT(c.bad_dlc, 0u);
  EXPECT_GT(c.not_data, 0u);
  EXPECT_EQ(c.unknown_id + c.bad_dlc + c.not_data, 400u);
  EXPECT_NEAR(emu_.pose().v, 0.2, 1e-6);
}

TEST_F(Hil, BusFloodSurvived) {
  ready();
  ASSERT_EQ(emu_.ask("flood 300"), "ok");
  spin(600, 0.2, 0, true);
  std::printf("after flood: state %s faults %s, rx %llu, overflow %llu, unknown %llu\n", to_string(base_.state()),
              fault_names(base_.faults()).c_str(), static_cast<unsigned long long>(bus_->stats().rx),
              static_cast<unsigned long long>(bus_->stats().overflow),
              static_cast<unsigned long long>(base_.counters().unknown_id));
  EXPECT_GT(base_.counters().unknown_id, 100u);
  if (base_.state() != BaseState::kReady) clear_and_ready();
  spin(300, 0.2, 0, true);
  EXPECT_EQ(base_.state(), BaseState::kReady);
}

TEST_F(Hil, EstopFaultsStopsAndClears) {
  ready();
  spin(500, 0.3, 0, true);
  ASSERT_EQ(emu_.ask("estop 1"), "ok");
  ASSERT_TRUE(spin_until(BaseState::kFault, 400, 0.3, 0, true));
  EXPECT_TRUE(base_.faults() & kFaultEstop);
  spin(50);
  EXPECT_EQ(emu_.pose().v, 0.0);
  EXPECT_EQ(base_.last_sent().linear_mps, 0.0);
  ASSERT_EQ(emu_.ask("estop 0"), "ok");
  spin(300);
  clear_and_ready();
}

TEST_F(Hil, RcOverrideFaultsAndReenables) {
  ready();
  ASSERT_EQ(emu_.ask("rc_override 1"), "ok");
  ASSERT_TRUE(spin_until(BaseState::kFault, 400, 0.3, 0, true));
  EXPECT_TRUE(base_.faults() & kFaultRcOverride);
  spin(200, 0.3, 0, true);
  EXPECT_EQ(emu_.pose().v, 0.0);
  ASSERT_EQ(emu_.ask("rc_override 0"), "ok");
  spin(300);
  clear_and_ready();
  EXPECT_EQ(emu_.pose().mode, 1);
}

TEST_F(Hil, BusOffFaultsAndRecovers) {
  ready();
  const std::string r = emu_.ask("busoff");
  ASSERT_EQ(r, "ok") << r;
  ASSERT_TRUE(spin_until(BaseState::kFault, 200, 0.2, 0, true));
  EXPECT_TRUE(base_.faults() & kFaultBusOff);
  EXPECT_GE(bus_->stats().bus_off, 1u);
  EXPECT_GE(bus_->stats().errors, 1u);
  ASSERT_EQ(emu_.ask("restart"), "ok");
  spin(200);
  clear_and_ready();
}

TEST_F(Hil, VersionQuery) {
  ready();
  base_.request_version();
  spin(200);
  EXPECT_EQ(base_.feedback().version.controller_sw, 0x0208);
  EXPECT_NE(base_.feedback().version_text.find("SCOUT MINI"), std::string::npos);
}

}  // namespace
}  // namespace msvs::agilex
