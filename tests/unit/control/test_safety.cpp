// The loop's safety supervisor: every cause by name, the divergence rule's robustness to noise and
// to the jitter of a tiny error floor, and the final command gate.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "msvs/control/safety.hpp"

namespace msvs {
namespace {

constexpr std::int64_t kMs = 1'000'000;

SafetyInputs healthy(std::int64_t now) {
  SafetyInputs in;
  in.now_ns = now;
  in.last_good_frame_ns = now - 10 * kMs;
  in.base_ready = true;
  return in;
}

TEST(SafetyMonitor, HealthyInputsRaiseNothing) {
  SafetyMonitor m;
  EXPECT_EQ(m.check(healthy(1000 * kMs)), kSafetyOk);
  EXPECT_EQ(safety_cause_names(kSafetyOk), "none");
}

TEST(SafetyMonitor, EachCauseByName) {
  SafetyMonitor m;
  SafetyInputs in = healthy(1000 * kMs);
  in.last_good_frame_ns = -1;
  EXPECT_EQ(m.check(in), kSafetyFrameStale);
  in.last_good_frame_ns = in.now_ns - 501 * kMs;
  EXPECT_EQ(m.check(in), kSafetyFrameStale);
  in.last_good_frame_ns = in.now_ns - 499 * kMs;
  EXPECT_EQ(m.check(in), kSafetyOk);
  in.base_ready = false;
  in.estop = true;
  const std::uint32_t c = m.check(in);
  EXPECT_EQ(c, kSafetyBaseNotReady | kSafetyEstop);
  EXPECT_EQ(safety_cause_names(c), "base-not-ready,estop");
  in = healthy(1000 * kMs);
  in.servoing = true;
  in.rmse_valid = true;
  in.rmse = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(m.check(in), kSafetyNonFinite);
  EXPECT_EQ(safety_cause_names(kSafetyNonFinite | kSafetyStageError | kSafetyDivergence),
            "divergence,non-finite,stage-error");
}

// The error falls to a minimum, then grows: divergence after divergence_cycles rising cycles, and
// not one cycle earlier.
TEST(SafetyMonitor, AGrowingErrorIsDivergenceAfterItsCycles) {
  SafetyConfig cfg;
  cfg.divergence_cycles = 10;
  SafetyMonitor m(cfg);
  SafetyInputs in = healthy(1000 * kMs);
  in.servoing = in.rmse_valid = true;
  for (int k = 0; k < 30; ++k) {
    in.rmse = 0.2 * std::exp(-0.1 * k);
    ASSERT_EQ(m.check(in), kSafetyOk) << k;
  }
  int first = -1;
  for (int k = 0; k < 60 && first < 0; ++k) {
    in.rmse = 0.02 + 0.01 * k;  // rises past 1.5 x the minimum and 0.01 above it
    if ((m.check(in) & kSafetyDivergence) != 0) first = k;
  }
  ASSERT_GE(first, 0);
  EXPECT_GE(m.rising_cycles(), cfg.divergence_cycles);
  EXPECT_GT(first, cfg.divergence_cycles - 1);
  // A new run starts from a clean history.
  m.reset();
  in.rmse = 0.3;
  EXPECT_EQ(m.check(in), kSafetyOk);
}

// At the goal the error floor is tiny and jitters by far more than 1.5x its minimum; the absolute
// margin keeps that from being called divergence. Noise about a steady error is not divergence.
TEST(SafetyMonitor, JitterAtTheFloorAndNoiseAreNotDivergence) {
  SafetyMonitor m;
  SafetyInputs in = healthy(1000 * kMs);
  in.servoing = in.rmse_valid = true;
  for (int k = 0; k < 500; ++k) {
    in.rmse = (k % 2 == 0) ? 0.0005 : 0.004;  // 8x jitter, all below the 0.01 margin
    ASSERT_EQ(m.check(in), kSafetyOk) << k;
  }
  m.reset();
  for (int k = 0; k < 500; ++k) {
    in.rmse = 0.1 + 0.02 * std::sin(1.7 * k);  // steady error, +-20% per-frame noise
    ASSERT_EQ(m.check(in) & kSafetyDivergence, 0u) << k;
  }
}

TEST(SafetyMonitor, DivergenceIsWatchedOnlyWhileServoing) {
  SafetyConfig cfg;
  cfg.divergence_cycles = 3;
  SafetyMonitor m(cfg);
  SafetyInputs in = healthy(1000 * kMs);
  in.rmse_valid = true;
  for (int k = 0; k < 50; ++k) {
    in.rmse = 0.01 * k;
    EXPECT_EQ(m.check(in), kSafetyOk);
  }
}

TEST(Sanitize, SaturatesAndZeroesNonFiniteCommands) {
  const BaseLimits lim;  // 0.3 m/s, 0.5 rad/s
  BaseCommand c{1.0, -2.0};
  EXPECT_FALSE(sanitize(c, lim));
  EXPECT_DOUBLE_EQ(c.v, 0.3);
  EXPECT_DOUBLE_EQ(c.w, -0.5);
  c = {0.1, std::numeric_limits<double>::infinity()};
  EXPECT_TRUE(sanitize(c, lim));
  EXPECT_EQ(c.v, 0.0);
  EXPECT_EQ(c.w, 0.0);
  c = {std::nan(""), 0.2};
  EXPECT_TRUE(sanitize(c, lim));
  EXPECT_EQ(c.v, 0.0);
  EXPECT_EQ(c.w, 0.0);
  c = {-0.1, 0.2};
  EXPECT_FALSE(sanitize(c, lim));
  EXPECT_DOUBLE_EQ(c.v, -0.1);
  EXPECT_DOUBLE_EQ(c.w, 0.2);
}

}  // namespace
}  // namespace msvs
