// Photometric servoing of a wheeled base with 2 DoF (v, omega): the DVS normal equations (control/dvs)
// projected onto the base through the camera-to-base extrinsic, then a law for the base. Pure: the
// step, dt and the previous command come in; a command goes out. No I/O, no clock.
//
// Frames: the base frame is REP-103 (x forward, y left, z up); the camera frame is the optical one
// (z along the optical axis, x right, y down). The camera is mounted at bMc; a base twist
// (v, 0, 0, 0, 0, omega) moves the camera with the twist J (v, omega), J = the vx and wz columns of
// cVb = [cRb, -cRb [b_t_c]x; 0, cRb] (the velocity twist transform, ViSP's vpVelocityTwistMatrix cVe).
//
// Law (the paper's robot law): Levenberg-Marquardt on the reduced interaction matrix L J, with J
// the vx and wz columns:
//   delta = (J^T H J + mu diag(J^T H J))^-1 J^T g,  (v, omega) = -k (.) delta * boost / dt,
// with the adaptive gain (ViSP's formula on |delta|_inf, the paper's real-robot strategy: start at
// the simulated gain, raise it as the error falls) bounded by boost_max, then velocity and
// acceleration limits; a non-finite value anywhere gives a zero command and an error.
// What 2 DoF cannot do: a wheeled base cannot move sideways, and no smooth static law can bring a
// unicycle to a pose (Brockett's condition). The photometric cost along (v, omega) has a valley of
// fixed points where a lateral offset is compensated by yaw; this law descends into it and stops
// there. The damped Gauss-Newton step on the planar DoF (vx, a virtual lateral vy, wz) estimates
// where the goal is (BaseServoStep::goal); the loop reports it, so the residual is visible.
// (Tried and dropped here: feeding that one-step estimate to a polar point-stabilising law, Astolfi
// 1999: far from the goal the estimate is wrong (the cost is not convex 0.5 m away) and at the
// valley the goal is straight sideways, where the law chatters between forwards and backwards.)
#pragma once

#include <optional>

#include "msvs/control/adaptive_gain.hpp"
#include "msvs/control/dvs.hpp"
#include "msvs/control/noise_floor.hpp"
#include "msvs/hal/pose.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

using Mat62 = Eigen::Matrix<double, 6, 2>;
using Mat63 = Eigen::Matrix<double, 6, 3>;

// Camera pose on the base: optical axis along the base's x, at (forward, lateral, height) metres.
Pose camera_on_base(double forward_m, double lateral_m, double height_m);
// Camera twists from base (vx, vy, wz): column k is the camera twist of a unit base velocity k.
Mat63 base_to_camera_jacobian(const Pose& bMc);

struct BaseLimits {
  double v_max = 0.3;      // m/s
  double w_max = 0.5;      // rad/s
  double a_max = 0.5;      // m/s^2
  double alpha_max = 1.0;  // rad/s^2
};

struct BaseServoConfig {
  Pose bMc = camera_on_base(0.2, 0, 0.3);
  double mu = 1e-3;                      // LM damping of the reduced and planar systems
  double gain_v = 0.1;                   // fraction of the step per cycle (paper: 0.1 translation)
  double gain_w = 0.05;                  // (paper: 0.05 rotation)
  std::optional<AdaptiveGain> adaptive;  // on |delta|_inf (m, rad); none: constant gains
  double boost_max = 4.0;
  BaseLimits limits;
};

struct BaseCommand {
  double v = 0;  // m/s
  double w = 0;  // rad/s
};

struct BaseServoStep {
  BaseCommand command;
  BaseCommand unlimited;                           // before velocity and acceleration limits
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();  // estimated goal in the base frame: x, y (m), yaw (rad)
  double boost = 1;
  bool limited = false;  // a limit was active
};

class BaseServo {
 public:
  Status configure(const BaseServoConfig& cfg);
  [[nodiscard]] const BaseServoConfig& config() const { return cfg_; }
  // One control cycle from a DVS step (its normal equations) over dt seconds since the last command.
  Status step(const DvsStep& dvs, double dt, BaseServoStep& out);
  // The previous command is the starting point of the acceleration limit; reset after a stop (the
  // noise-floor filter starts over too).
  void reset(BaseCommand last = {}) {
    last_ = last;
    filter_.reset();
  }
  // The noise of the law's normal equations (Dvs::gradient_noise, measured on the reference's
  // captures): at the noise floor the reduced law averages frames (noise_floor.hpp) instead of
  // raising its gain on every frame's noise. A zero matrix: the plain law.
  void set_gradient_noise(const Mat6& sigma_g) {
    sigma_g_ = sigma_g;
    filter_.set_noise(Eigen::Matrix2d::Zero());
  }
  // The filter's mean gain at the last step (1: the plain law).
  [[nodiscard]] double noise_gain() const { return filter_.gain(); }
  [[nodiscard]] BaseCommand last() const { return last_; }

 private:
  BaseServoConfig cfg_;
  Mat63 J_ = Mat63::Zero();
  BaseCommand last_{};
  Mat6 sigma_g_ = Mat6::Zero();
  NoiseFloorFilter<2> filter_;
};

// Velocity and acceleration limits (symmetric); true when one was active. NaN-free inputs assumed.
bool limit_command(BaseCommand& c, const BaseCommand& last, const BaseLimits& lim, double dt);

}  // namespace msvs
