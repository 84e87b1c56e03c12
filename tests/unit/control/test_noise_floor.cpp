// The noise-floor filter (control/noise_floor.hpp) in a closed loop against its own model: a
// remaining error x observed each iteration as z = x + n, n ~ N(0, R), the law applying its
// estimate. Deterministic noise (a fixed-seed generator written here, the same on every platform).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "msvs/control/noise_floor.hpp"

namespace msvs {
namespace {

// xorshift64* + Box-Muller: a platform-independent normal source for the test.
class Normal {
 public:
  explicit Normal(std::uint64_t seed) : s_(seed) {}
  double operator()() {
    if (has_) {
      has_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 1e-300) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2 * std::log(u1));
    spare_ = r * std::sin(2 * M_PI * u2);
    has_ = true;
    return r * std::cos(2 * M_PI * u2);
  }

 private:
  double uniform() {
    s_ ^= s_ >> 12U;
    s_ ^= s_ << 25U;
    s_ ^= s_ >> 27U;
    return static_cast<double>((s_ * 0x2545F4914F6CDD1DULL) >> 11U) * (1.0 / 9007199254740992.0);
  }
  std::uint64_t s_;
  double spare_ = 0;
  bool has_ = false;
};

using F6 = NoiseFloorFilter<6>;

F6::Mat noise_cov() {  // correlated, as the photometric law's weak modes are (tx with ry, ty with rx)
  F6::Mat R = F6::Mat::Zero();
  R.diagonal() << 4e-6, 3e-6, 1e-7, 4e-6, 5e-6, 1e-7;
  R(0, 4) = R(4, 0) = 3.5e-6;
  R(1, 3) = R(3, 1) = -2.5e-6;
  return R;
}

F6::Vec draw(const F6::Mat& R, Normal& g) {
  const Eigen::LLT<F6::Mat> llt(R);
  F6::Vec w;
  for (int i = 0; i < 6; ++i) w(i) = g();
  return llt.matrixL() * w;
}

// The loop: x the true remaining error; the law applies gain x the estimate. Returns the RMS of x
// over the last `tail` iterations.
double run_loop(F6& f, F6::Vec& x, int n, int tail, Normal& g, bool plain, double gain = 1.0) {
  double s = 0;
  for (int k = 0; k < n; ++k) {
    const F6::Vec z = x + draw(f.noise(), g);
    const F6::Vec u = gain * (plain ? z : f.update(z));
    if (!plain) f.applied(u);
    x -= u;
    if (k >= n - tail) s += x.squaredNorm();
  }
  return std::sqrt(s / tail);
}

TEST(NoiseFloorFilter, WithoutNoiseEveryStepPassesUnchanged) {
  F6 f;
  f.set_noise(F6::Mat::Zero());
  EXPECT_FALSE(f.active());
  F6::Vec z;
  z << 0.01, -0.02, 0.003, 0.1, -0.2, 0.05;
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(f.update(z), z);
    EXPECT_EQ(f.gain(), 1.0);
  }
}

TEST(NoiseFloorFilter, AtTheFloorTheLoopSettlesFarBelowThePlainLawsJitter) {
  const F6::Mat R = noise_cov();
  F6 f;
  f.set_noise(R);
  ASSERT_TRUE(f.active());
  Normal g(7);
  F6::Vec x = F6::Vec::Zero();
  const double plain = run_loop(f, x, 400, 200, g, true);
  const double expected_plain = std::sqrt(R.trace());  // the whole step: x is last frame's noise
  EXPECT_NEAR(plain, expected_plain, 0.2 * expected_plain);
  x.setZero();
  f.reset();
  const double filtered = run_loop(f, x, 400, 200, g, false);
  // Steady state K ~ sqrt(q) = 0.03: x's spread about sqrt(K / 2) of the plain law's.
  EXPECT_LT(filtered, 0.25 * plain);
  EXPECT_LT(f.gain(), 0.05);
}

TEST(NoiseFloorFilter, FarFromTheFloorItApproachesAsFastAsThePlainLaw) {
  F6 f;
  f.set_noise(noise_cov());
  F6::Vec x0;
  x0 << 0.05, -0.04, 0.02, 0.03, 0.02, -0.1;  // about 30 noise sigmas
  // A geometric approach at the gain 0.5, the plain law and the filtered one on the same noise; the
  // filter's model is told the commanded step is right to half of itself (Config::motion).
  Normal g1(3), g2(3);
  F6::Vec xp = x0, xf = x0;
  for (int k = 0; k < 8; ++k) {
    const F6::Vec zp = xp + draw(f.noise(), g1);
    xp -= 0.5 * zp;
    const F6::Vec zf = xf + draw(f.noise(), g2);
    // The real law's step is off by 20 % (a non-linear cost): the filter must not slow down for it.
    const F6::Vec u = 0.5 * f.update(zf);
    f.applied(u);
    xf -= 1.2 * u;
  }
  EXPECT_LT(xp.norm(), 0.02 * x0.norm());
  EXPECT_LT(xf.norm(), 0.02 * x0.norm());
}

TEST(NoiseFloorFilter, APersistentChangeReopensTheEstimateAnOutlierDoesNot) {
  const F6::Mat R = noise_cov();
  F6 f;
  f.set_noise(R);
  Normal g(11);
  F6::Vec x = F6::Vec::Zero();
  run_loop(f, x, 300, 1, g, false);
  ASSERT_LT(f.gain(), 0.05);
  // One 8-sigma outlier along the first axis: not followed.
  F6::Vec out = F6::Vec::Zero();
  out(0) = 8 * std::sqrt(R(0, 0));
  const F6::Vec u1 = f.update(x + out);
  f.applied(u1);
  EXPECT_LT(u1.norm(), 0.2 * out.norm());
  EXPECT_LT(f.gain(), 0.05);
  x -= u1;
  // The target moves by 40 sigma and stays: within `persist` + 1 iterations the law has followed it.
  F6::Vec jump = F6::Vec::Zero();
  jump(0) = 40 * std::sqrt(R(0, 0));
  x += jump;
  for (int k = 0; k < F6::Config{}.persist + 1; ++k) {
    const F6::Vec u = f.update(x + draw(R, g));
    f.applied(u);
    x -= u;
  }
  EXPECT_LT(x.norm(), 0.3 * jump.norm());
}

TEST(NoiseFloorFilter, TwoDegreesOfFreedomForTheBase) {
  NoiseFloorFilter<2> f;
  NoiseFloorFilter<2>::Mat R;
  R << 1e-6, 2e-7, 2e-7, 4e-6;
  f.set_noise(R);
  Normal g(5);
  NoiseFloorFilter<2>::Vec x = NoiseFloorFilter<2>::Vec::Zero();
  const Eigen::LLT<NoiseFloorFilter<2>::Mat> llt(R);
  double s = 0;
  for (int k = 0; k < 400; ++k) {
    const NoiseFloorFilter<2>::Vec n = llt.matrixL() * NoiseFloorFilter<2>::Vec(g(), g());
    const NoiseFloorFilter<2>::Vec u = f.update(x + n);
    f.applied(u);
    x -= u;
    if (k >= 200) s += x.squaredNorm();
  }
  EXPECT_LT(std::sqrt(s / 200), 0.25 * std::sqrt(R.trace()));
}

}  // namespace
}  // namespace msvs
