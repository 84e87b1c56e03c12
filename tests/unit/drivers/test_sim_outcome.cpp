// The one definition of success (drivers/sim_outcome.hpp) and the Wilson interval.
#include <gtest/gtest.h>

#include "msvs/drivers/sim_outcome.hpp"

namespace msvs {
namespace {

std::vector<TruthSample> approach(std::initializer_list<double> t_mm) {
  std::vector<TruthSample> v;
  for (const double t : t_mm) v.push_back({Eigen::Vector3d(t / 1000, 0, 0), Eigen::Vector3d(0, 0, t / 10)});
  return v;
}

TEST(SimOutcome, SuccessNeedsTheRunsOwnStopRuleAndTheTruth) {
  const Tolerance tol{0.001, 0.1};
  const auto in = approach({50, 10, 2, 0.5, 0.4});
  const auto out = approach({50, 10, 2, 1.5, 1.4});
  for (const StopKind k : {StopKind::kPhotometricFloor, StopKind::kNoDrift, StopKind::kNoiseFloor}) {
    EXPECT_TRUE(judge_run(k, in, tol).success) << to_string(k);
    EXPECT_FALSE(judge_run(k, out, tol).success) << to_string(k);  // stalled outside: not a success
  }
  for (const StopKind k :
       {StopKind::kIterationCap, StopKind::kLost, StopKind::kDiverged, StopKind::kLawFailed, StopKind::kReplayEnded}) {
    const Outcome o = judge_run(k, in, tol);
    EXPECT_FALSE(o.success) << to_string(k);  // the truth within, but the run did not stop itself
    EXPECT_TRUE(o.truth_within_tolerance);
  }
  // The rotation counts too.
  auto rot = in;
  rot.back().tu_deg = Eigen::Vector3d(0, 0.2, 0);
  EXPECT_FALSE(judge_run(StopKind::kNoDrift, rot, tol).success);
  // A missing truth (NaN) is never within.
  auto nan = in;
  nan.back().t.x() = std::nan("");
  EXPECT_FALSE(judge_run(StopKind::kNoDrift, nan, tol).truth_within_tolerance);
}

TEST(SimOutcome, SettleIterationIsTheFirstFromWhichTheTruthStaysInside) {
  const Tolerance tol{0.001, 0.1};
  // In at 3, out at 4 (an overshoot), in again from 5 on.
  const auto v = approach({20, 5, 2, 0.8, 1.2, 0.9, 0.3, 0.2});
  const Outcome o = judge_run(StopKind::kNoiseFloor, v, tol);
  ASSERT_TRUE(o.settle_iteration.has_value());
  EXPECT_EQ(*o.settle_iteration, 5);
  EXPECT_FALSE(judge_run(StopKind::kNoiseFloor, approach({20, 5, 2}), tol).settle_iteration.has_value());
}

TEST(SimOutcome, JitterIsTheSpreadAboutTheMeanOverTheWindow) {
  std::vector<TruthSample> v = approach({100, 100, 100});  // outside the window of 4
  for (const double s : {1.0, -1.0, 1.0, -1.0})
    v.push_back({Eigen::Vector3d(0.002, s * 0.0003, 0), Eigen::Vector3d(0, 0, 0.05 + s * 0.01)});
  const Outcome o = judge_run(StopKind::kNoiseFloor, v, {0.01, 1}, 4);
  EXPECT_EQ(o.jitter_samples, 4);
  EXPECT_NEAR(o.jitter_t_m, 0.0003, 1e-12);  // a constant offset is not jitter
  EXPECT_NEAR(o.jitter_r_deg, 0.01, 1e-12);
}

TEST(SimOutcome, WilsonIntervalMatchesHandComputedValues) {
  // z = 1.96: 0 of 5 -> [0, 0.434]; 5 of 5 -> [0.566, 1]; 8 of 10 -> [0.490, 0.943]; 95 of 100.
  auto [a, b] = wilson_interval(0, 5);
  EXPECT_NEAR(a, 0.0, 1e-12);
  EXPECT_NEAR(b, 0.4345, 5e-4);
  std::tie(a, b) = wilson_interval(5, 5);
  EXPECT_NEAR(a, 0.5655, 5e-4);
  EXPECT_NEAR(b, 1.0, 1e-12);
  std::tie(a, b) = wilson_interval(8, 10);
  EXPECT_NEAR(a, 0.4902, 5e-4);
  EXPECT_NEAR(b, 0.9433, 5e-4);
  std::tie(a, b) = wilson_interval(95, 100);
  EXPECT_NEAR(a, 0.8883, 5e-4);
  EXPECT_NEAR(b, 0.9785, 5e-4);
  std::tie(a, b) = wilson_interval(0, 0);
  EXPECT_EQ(a, 0.0);
  EXPECT_EQ(b, 1.0);
}

}  // namespace
}  // namespace msvs
