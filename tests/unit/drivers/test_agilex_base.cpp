// The SCOUT MINI driver state machine against the in-process emulator over a loopback "bus" with a
// steppable clock (the HIL tests repeat the scenarios over the kernel's vcan with SocketCAN).
#include <gtest/gtest.h>

#include <linux/can/error.h>
#include <cmath>

#include "msvs/drivers/agilex_base.hpp"
#include "msvs/drivers/scout_emulator.hpp"

namespace msvs::agilex {
namespace {

constexpr std::int64_t kMs = 1'000'000;

struct Loop {
  ScoutMiniBase base;
  ScoutMiniEmulator emu;
  std::int64_t t = 1000 * kMs;
  std::vector<CanFrame> to_host, to_base;
  std::vector<CanFrame> sent;  // everything the driver sent, in order
  std::vector<std::int64_t> sent_at;
  bool deliver_to_base = true;

  explicit Loop(const BaseConfig& cfg = {}) : base(cfg) {
    base.start(t);
    emu.start(t);
  }
  void inject_to_base(const CanFrame& f) {
    CanRx rx;
    rx.frame = f;
    rx.mono_time_ns = t;
    base.on_frame(rx);
  }
  void run(std::int64_t ms, double v = 0, double w = 0, bool command = false) {
    for (std::int64_t i = 0; i < ms; ++i) {
      t += kMs;
      if (command) base.set_command(v, w, t);
      to_host.clear();
      emu.step(t, to_host);
      for (const CanFrame& f : to_host) inject_to_base(f);
      to_base.clear();
      base.poll(t, to_base);
      for (const CanFrame& f : to_base) {
        sent.push_back(f);
        sent_at.push_back(t);
        if (deliver_to_base) emu.on_frame(f, t);
      }
    }
  }
  bool run_until(BaseState s, std::int64_t max_ms) {
    for (std::int64_t i = 0; i < max_ms && base.state() != s; ++i) run(1);
    return base.state() == s;
  }
};

TEST(AgilexBase, DetectsV2EnablesCanModeAndConfirms) {
  Loop l;
  EXPECT_EQ(l.base.state(), BaseState::kDetecting);
  EXPECT_EQ(l.emu.mode(), ControlMode::kStandby);
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  EXPECT_EQ(l.emu.mode(), ControlMode::kCan);
  EXPECT_GE(l.base.counters().mode_requests, 1u);
  EXPECT_EQ(l.base.faults(), 0u);
  // No motion frame before the protocol was known.
  ASSERT_FALSE(l.sent.empty());
  EXPECT_NE(l.sent.front().id, kIdMotionCommand);
}

TEST(AgilexBase, StandbyBaseIgnoresMotionUntilEnabled) {
  ScoutMiniEmulator emu;
  emu.start(0);
  emu.on_frame(encode(MotionCommand{1.0, 0, 0, 0}), kMs);
  std::vector<CanFrame> out;
  emu.step(500 * kMs, out);
  EXPECT_EQ(emu.truth().v_mps, 0.0);
  EXPECT_EQ(emu.counters().commands_ignored, 1u);
}

TEST(AgilexBase, DrivesAt50HzAndOdometryMatchesTruth) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  const std::size_t n0 = l.sent.size();
  l.run(2000, 0.5, 0.2, true);
  // 50 Hz: 100 motion frames in 2 s (+-1).
  std::size_t motion = 0;
  for (std::size_t i = n0; i < l.sent.size(); ++i) motion += l.sent[i].id == kIdMotionCommand ? 1u : 0u;
  EXPECT_NEAR(static_cast<double>(motion), 100.0, 1.0);
  EXPECT_NEAR(l.base.feedback().motion.linear_mps, 0.5, 1e-3);
  EXPECT_NEAR(l.base.feedback().motion.angular_radps, 0.2, 1e-3);
  const auto& o = l.base.feedback().odometry;
  EXPECT_NEAR(o.left_mm * 1e-3, l.emu.truth().left_m, 0.02);
  EXPECT_NEAR(o.right_mm * 1e-3, l.emu.truth().right_m, 0.02);
  // Distance under the 1.5 m/s^2 ramp: 0.5*2 - 0.5*0.5*(0.5/1.5) = 0.9167 m.
  EXPECT_NEAR(0.5 * (l.emu.truth().left_m + l.emu.truth().right_m), 0.9167, 0.03);
  // Stop: command zero, the base ramps down and stays.
  l.run(1000, 0, 0, true);
  EXPECT_EQ(l.emu.truth().v_mps, 0.0);
  EXPECT_EQ(l.base.state(), BaseState::kReady);
}

TEST(AgilexBase, CommandsSaturateToTheLimits) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  l.run(100, 9.0, -9.0, true);
  EXPECT_DOUBLE_EQ(l.base.last_sent().linear_mps, 3.0);
  EXPECT_DOUBLE_EQ(l.base.last_sent().angular_radps, -2.524);
}

TEST(AgilexBase, FeedbackSilenceFaultsAndZeroesWithinThreePeriods) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  l.run(500, 0.4, 0, true);
  l.emu.faults().silence = true;
  const std::int64_t silent_from = l.t;
  std::int64_t fault_at = -1;
  for (int i = 0; i < 500 && fault_at < 0; ++i) {
    l.run(1, 0.4, 0, true);
    if (l.base.state() == BaseState::kFault) fault_at = l.t;
  }
  ASSERT_GT(fault_at, 0);
  EXPECT_TRUE(l.base.faults() & kFaultFeedbackStale) << fault_names(l.base.faults());
  // The last motion-state frame came at most one period before the silence began.
  EXPECT_LE(fault_at - silent_from, 3 * 20 * kMs);
  // The frame sent at the fault instant is a zero command, and every one after it.
  bool zero_at_fault = false;
  for (std::size_t i = 0; i < l.sent.size(); ++i) {
    if (l.sent_at[i] >= fault_at && l.sent[i].id == kIdMotionCommand) {
      zero_at_fault = zero_at_fault || l.sent_at[i] == fault_at;
      EXPECT_EQ(to_string(l.sent[i]), "111#0000000000000000");
    }
  }
  EXPECT_TRUE(zero_at_fault);
  // It keeps sending zero at 50 Hz (not relying on the base's 500 ms timeout).
  const std::size_t before = l.base.counters().motion_sent;
  l.run(1000, 0.4, 0, true);
  EXPECT_NEAR(static_cast<double>(l.base.counters().motion_sent - before), 50.0, 1.0);
  EXPECT_EQ(l.base.last_sent().linear_mps, 0.0);
  // Feedback back + clear -> ready again.
  l.emu.faults().silence = false;
  l.run(200);
  l.base.clear_errors(l.t);
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
}

TEST(AgilexBase, EstopFaultsAndClears) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  l.run(300, 0.3, 0, true);
  l.emu.faults().estop = true;
  ASSERT_TRUE(l.run_until(BaseState::kFault, 150));  // system state every 100 ms
  EXPECT_TRUE(l.base.faults() & kFaultEstop);
  EXPECT_EQ(l.emu.truth().v_mps, 0.0);
  // Clearing while the e-stop holds keeps the fault.
  l.base.clear_errors(l.t);
  l.run(50);
  EXPECT_EQ(l.base.state(), BaseState::kFault);
  l.emu.faults().estop = false;
  l.run(150);
  l.base.clear_errors(l.t);
  ASSERT_TRUE(l.run_until(BaseState::kReady, 500));
  EXPECT_GE(l.emu.counters().error_clears, 2u);
}

TEST(AgilexBase, RcOverrideFaultsThenReenables) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  l.emu.faults().rc_override = true;
  ASSERT_TRUE(l.run_until(BaseState::kFault, 150));
  EXPECT_TRUE(l.base.faults() & kFaultRcOverride);
  // The RC has authority: commands are ignored by the base.
  l.run(100, 0.5, 0, true);
  EXPECT_EQ(l.emu.truth().v_mps, 0.0);
  l.emu.faults().rc_override = false;
  l.run(150);
  l.base.clear_errors(l.t);
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  EXPECT_EQ(l.emu.mode(), ControlMode::kCan);
}

TEST(AgilexBase, BatteryMotorAndRcLossFaults) {
  for (int which = 0; which < 3; ++which) {
    Loop l;
    ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
    if (which == 0) l.emu.faults().battery_fault = true;
    if (which == 1) l.emu.faults().motor_fault = true;
    if (which == 2) l.emu.faults().rc_lost = true;
    ASSERT_TRUE(l.run_until(BaseState::kFault, 250)) << which;
    const std::uint32_t want = which == 0 ? kFaultBatteryFault : which == 1 ? kFaultMotorDriver : kFaultRcLost;
    EXPECT_TRUE(l.base.faults() & want) << fault_names(l.base.faults());
  }
}

TEST(AgilexBase, GarbageIsCountedNotFatal) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  CanFrame unknown;
  unknown.id = 0x7FF;
  unknown.dlc = 8;
  CanFrame short_motion;
  short_motion.id = kIdMotionState;
  short_motion.dlc = 3;
  CanFrame ext;
  ext.id = 0x1234567;
  ext.extended = true;
  ext.dlc = 8;
  for (int i = 0; i < 50; ++i) {
    l.inject_to_base(unknown);
    l.inject_to_base(short_motion);
    l.inject_to_base(ext);
    l.run(2, 0.2, 0, true);
  }
  EXPECT_EQ(l.base.state(), BaseState::kReady);
  EXPECT_EQ(l.base.counters().unknown_id, 50u);
  EXPECT_EQ(l.base.counters().bad_dlc, 50u);
  EXPECT_EQ(l.base.counters().not_data, 50u);
  EXPECT_NE(l.base.last_decode_error().find("extended-ID"), std::string::npos) << l.base.last_decode_error();
}

TEST(AgilexBase, BusOffFaults) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  CanFrame err;
  err.error = true;
  err.id = CAN_ERR_BUSOFF;
  err.dlc = 8;
  l.inject_to_base(err);
  EXPECT_EQ(l.base.state(), BaseState::kFault);
  EXPECT_TRUE(l.base.faults() & kFaultBusOff);
  l.run(100);  // frames flow again: bus is up
  l.base.clear_errors(l.t);
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
}

TEST(AgilexBase, NoBaseMeansFaultAndV1MeansUnsupported) {
  BaseConfig cfg;
  cfg.detect_timeout_ns = 500 * kMs;
  ScoutMiniBase b(cfg);
  b.start(0);
  std::vector<CanFrame> out;
  b.poll(499 * kMs, out);
  EXPECT_EQ(b.state(), BaseState::kDetecting);
  EXPECT_EQ(b.next_deadline(), 500 * kMs);
  b.poll(500 * kMs, out);
  EXPECT_EQ(b.state(), BaseState::kFault);
  EXPECT_TRUE(out.empty());  // never commands a base it has not identified

  ScoutMiniBase v1(cfg);
  v1.start(0);
  CanRx rx;
  rx.frame.id = kIdV1MotionFeedback;
  rx.frame.dlc = 8;
  rx.mono_time_ns = kMs;
  v1.on_frame(rx);
  EXPECT_EQ(v1.state(), BaseState::kUnsupported);
  v1.poll(2 * kMs, out);
  EXPECT_TRUE(out.empty());
}

TEST(AgilexBase, CommandTimeoutOfTheEmulatedBase) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  l.run(500, 0.5, 0, true);
  // The host goes silent (its frames no longer reach the base): the base lapses after 500 ms.
  l.deliver_to_base = false;
  l.run(499);
  EXPECT_GT(l.emu.truth().v_mps, 0.4);
  l.run(800);
  EXPECT_EQ(l.emu.truth().v_mps, 0.0);
}

TEST(AgilexBase, VersionQueryOnBothIds) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  l.base.request_version();
  l.run(50);
  EXPECT_EQ(l.base.feedback().version.controller_sw, 0x0208);
  EXPECT_NE(l.base.feedback().version_text.find("SCOUT MINI"), std::string::npos);
}

TEST(AgilexBase, FramesReadLateAfterTheThreadWasDelayedAreNotSilence) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  l.run(200, 0.2, 0, true);
  // The host thread is delayed for 150 ms (more than three motion periods) while the base keeps
  // publishing: its frames wait in the socket and are read, in order, at the end of the delay.
  std::vector<CanFrame> queued;
  for (int i = 0; i < 150; ++i) {
    l.t += kMs;
    l.emu.step(l.t, queued);
  }
  ASSERT_GT(queued.size(), 20u);
  for (const CanFrame& f : queued) {
    l.inject_to_base(f);
    ASSERT_EQ(l.base.state(), BaseState::kReady) << "after " << to_string(f) << ": " << fault_names(l.base.faults());
  }
  std::vector<CanFrame> out;
  l.base.poll(l.t, out);
  EXPECT_EQ(l.base.state(), BaseState::kReady) << fault_names(l.base.faults());
  // The same delay with nothing queued is silence: poll judges it.
  l.t += 150 * kMs;
  l.base.poll(l.t, out);
  EXPECT_EQ(l.base.state(), BaseState::kFault);
  EXPECT_TRUE(l.base.faults() & kFaultFeedbackStale) << fault_names(l.base.faults());
}

TEST(AgilexBase, NextDeadlineCoversStaleness) {
  Loop l;
  ASSERT_TRUE(l.run_until(BaseState::kReady, 1000));
  l.run(100, 0.1, 0, true);
  const std::int64_t d = l.base.next_deadline();
  EXPECT_GT(d, l.t);
  EXPECT_LE(d, l.t + 20 * kMs);
}

}  // namespace
}  // namespace msvs::agilex
