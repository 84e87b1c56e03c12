// How a simulated base's odometry differs from its true motion, so that a desk run does not flatter
// the controller. The drive tracks the commanded wheel speeds and its encoders measure them; the
// base's true motion is the wheels' less the slip, and off by a scale that calibration never quite
// removes (a SCOUT MINI owner measured a yaw scale of 1.26 against ground truth: AgileX's scout_ros
// issue 5):
//   v_true = v_wheel (1 - s) / scale_v,   w_true = w_wheel (1 - s) / scale_w,
// s = |N(0, slip)| drawn anew every slip_period; the reported velocities (0x221, integrated into the
// controller's dead reckoning) are the wheels' plus white noise N(0, noise_v), N(0, noise_w) per
// report. Pure and seeded: the same errors on every platform.
#pragma once

#include <cmath>
#include <cstdint>

#include "msvs/drivers/sim_camera.hpp"  // GaussianRng

namespace msvs {

struct OdometryErrors {
  double scale_v = 1.0;  // odometry / truth on the linear velocity
  double scale_w = 1.0;  // ... on the angular velocity
  double slip = 0.0;     // standard deviation of the fractional wheel slip
  double noise_v = 0.0;  // m/s, white, per report
  double noise_w = 0.0;  // rad/s, white, per report
  std::uint64_t seed = 1;
  std::int64_t slip_period_ns = 100'000'000;
  [[nodiscard]] bool perfect() const {
    return scale_v == 1.0 && scale_w == 1.0 && slip == 0.0 && noise_v == 0.0 && noise_w == 0.0;
  }
};

class OdometryErrorModel {
 public:
  explicit OdometryErrorModel(const OdometryErrors& e = {}) : e_(e), rng_(e.seed) {}
  [[nodiscard]] const OdometryErrors& errors() const { return e_; }
  // The true body velocity of the wheels' at time t (the slip redrawn each period).
  void truth(double v_wheel, double w_wheel, std::int64_t t_ns, double& v, double& w) {
    if (e_.slip > 0 && (t_ns >= next_slip_ns_ || next_slip_ns_ < 0)) {
      slip_ = std::min(0.5, std::abs(e_.slip * rng_.normal()));
      next_slip_ns_ = t_ns + e_.slip_period_ns;
    }
    v = v_wheel * (1 - slip_) / e_.scale_v;
    w = w_wheel * (1 - slip_) / e_.scale_w;
  }
  // The velocities the base reports for the wheels' (encoders plus noise).
  void report(double v_wheel, double w_wheel, double& v, double& w) {
    v = v_wheel + (e_.noise_v > 0 ? e_.noise_v * rng_.normal() : 0.0);
    w = w_wheel + (e_.noise_w > 0 ? e_.noise_w * rng_.normal() : 0.0);
  }

 private:
  OdometryErrors e_;
  GaussianRng rng_;
  double slip_ = 0;
  std::int64_t next_slip_ns_ = -1;
};

}  // namespace msvs
