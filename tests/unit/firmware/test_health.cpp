// The service's health for systemd: READY only once every stage made progress, the watchdog fed only
// while healthy, a stalled stage or a silent camera reported by name.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "health.hpp"

namespace msvs {
namespace {

constexpr std::int64_t kS = 1'000'000'000;

struct Service {
  HealthMonitor h{/*watchdog_usec=*/2'000'000, 0};  // WatchdogSec=2: a ping every second
  std::uint64_t cycles = 0, beats = 0;
  std::int64_t frame = -1;
  // One operator pass at time t: the check when due, then the ping.
  std::vector<std::string> pass(std::int64_t t, LoopState st = LoopState::kIdle) {
    std::vector<std::string> n;
    if (h.check_due(t)) h.check({t, cycles, beats, frame, st}, n);
    h.ping(t, n);
    return n;
  }
};

TEST(Health, ReadyOnlyOnceEveryStageMadeProgress) {
  Service r;
  EXPECT_TRUE(r.pass(kS / 2).empty());  // no check due yet
  r.cycles = 10;
  r.beats = 50;  // the camera has not delivered yet
  auto n = r.pass(kS + 1);
  ASSERT_EQ(n.size(), 1u);
  EXPECT_EQ(n[0], "STATUS=IDLE (unhealthy: loop 1 can 1 camera 0)");
  EXPECT_FALSE(r.h.healthy());
  r.cycles = 20;
  r.beats = 100;
  r.frame = 2 * kS;
  n = r.pass(2 * kS + 2);
  ASSERT_EQ(n.size(), 2u);
  EXPECT_EQ(n[0], "READY=1\nSTATUS=IDLE");
  EXPECT_EQ(n[1], "WATCHDOG=1");
  EXPECT_TRUE(r.h.healthy());
}

TEST(Health, AStalledLoopStopsTheWatchdogAndIsNamed) {
  Service r;
  std::int64_t t = 0;
  int pings = 0;
  for (int k = 1; k <= 5; ++k) {  // healthy for 5 s, 20 passes a second
    for (int i = 0; i < 20; ++i) {
      t += kS / 20;
      r.cycles += 1;
      r.beats += 3;
      r.frame = t;
      for (const auto& s : r.pass(t)) pings += s == "WATCHDOG=1";
    }
  }
  EXPECT_GE(pings, 4);
  EXPECT_LE(pings, 5);
  // The loop stops; the CAN thread and the camera go on.
  std::vector<std::string> all;
  for (int i = 0; i < 60; ++i) {
    t += kS / 20;
    r.beats += 3;
    r.frame = t;
    for (const auto& s : r.pass(t)) all.push_back(s);
  }
  EXPECT_FALSE(r.h.healthy());
  // The first check after the stall may still see the last cycles; from the first report of the
  // stalled loop on, the watchdog is never fed.
  int stalled = 0;
  for (const auto& s : all) {
    if (stalled > 0) {
      EXPECT_NE(s, "WATCHDOG=1");
    }
    stalled += s == "STATUS=IDLE (unhealthy: loop 0 can 1 camera 1)";
  }
  EXPECT_GE(stalled, 2);
}

TEST(Health, ACameraSilentForTwoSecondsIsUnhealthy) {
  Service r;
  std::int64_t t = 0;
  for (int i = 1; i <= 6; ++i) {
    t = i * (kS + kS / 10);
    r.cycles += 5;
    r.beats += 5;
    if (i <= 2) r.frame = t;  // the camera stops after 2 s
    r.pass(t, LoopState::kServoing);
    if (i <= 3) {
      EXPECT_TRUE(r.h.healthy()) << i;
    }
  }
  EXPECT_FALSE(r.h.healthy());
}

TEST(Health, AStateChangeIsReportedOnce) {
  Service r;
  r.cycles = r.beats = 1;
  r.frame = kS;
  auto n = r.pass(kS + 1, LoopState::kIdle);
  ASSERT_EQ(n.size(), 2u);  // READY (with the state) and the ping
  r.cycles = r.beats = 2;
  r.frame = 2 * kS;
  n = r.pass(2 * kS + 2, LoopState::kServoing);
  ASSERT_FALSE(n.empty());
  EXPECT_EQ(n[0], "STATUS=SERVOING");
  r.cycles = r.beats = 3;
  r.frame = 3 * kS;
  n = r.pass(3 * kS + 3, LoopState::kServoing);
  for (const auto& s : n) EXPECT_EQ(s.rfind("STATUS=", 0), std::string::npos) << s;
}

TEST(Health, NoWatchdogWithoutWatchdogUsec) {
  HealthMonitor h(0, 0);
  std::vector<std::string> n;
  h.check({kS + 1, 1, 1, kS, LoopState::kIdle}, n);
  h.ping(kS + 1, n);
  h.ping(5 * kS, n);
  ASSERT_EQ(n.size(), 1u);
  EXPECT_EQ(n[0], "READY=1\nSTATUS=IDLE");
}

}  // namespace
}  // namespace msvs
