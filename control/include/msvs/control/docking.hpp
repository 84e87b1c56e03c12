// Final alignment of a wheeled base on a tracked planar pose (control/planar_tracker.hpp): the part
// of the servo a 2-DoF base needs because no smooth static law can take out a lateral offset
// (Brockett). Legs along the goal's axis, each a line-following law with a bounded heading (the
// camera must keep the reference view in sight, so the heading never exceeds theta_max):
//   heading reference  theta_ref = clamp(-/+ k_y y, theta_max)   (towards the axis, for the direction
//                                                                 of travel), omega = k_theta (theta_ref - theta)
//   kBackOff:  reverse until x <= -L (L from the lateral offset: |y| / sin(theta_max), clamped);
//   kApproach: forward with v = k_x (-x), slowing down to the goal;
//   kFinal:    within final_x of the goal: heading to 0 and the forward offset held at 0
//              (v = k_x (-x)), or another back-off leg when
//              the lateral offset is still above its tolerance. The caller decides when the pose,
//              averaged over time, is good enough (the loop's convergence window).
// If the lateral offset is already within tolerance, kBackOff is skipped. Pure: pose in, twist out.
#pragma once

#include "msvs/control/base_servo.hpp"
#include "msvs/control/planar_tracker.hpp"

namespace msvs {

struct DockingConfig {
  double back_off_min_m = 0.15;  // leg length: clamp(1.5 |y| / sin(theta_max), min, max)
  double back_off_max_m = 0.6;
  double theta_max = 0.21;  // rad (12 deg)
  double k_y = 15.0;        // rad per m of lateral offset
  double k_theta = 2.5;     // 1/s (faster than the lateral loop, k_y v_max)
  double k_x = 0.6;         // 1/s
  double final_x_m = 0.004;
  double k_yaw = 0.8;
  double lateral_tolerance_m = 0.005;  // skip the back-off when |y| is below
  double v_max = 0.12;                 // m/s during the manoeuvre
  double w_max = 0.3;
};

enum class DockPhase { kBackOff, kApproach, kFinal };
const char* to_string(DockPhase p);

class DockingLaw {
 public:
  Status configure(const DockingConfig& cfg);
  // Starts a manoeuvre from the current pose (in the goal frame).
  void reset(const PlanarPose& current);
  // Twist for the current pose (goal frame: the goal is the origin, heading 0), held for dt seconds.
  // The gains are continuous-time; each is capped so that gain x dt stays below 0.8 (a slow loop,
  // e.g. the HIL VM's, stays stable) and the speed so that the lateral loop k_y v dt does too.
  BaseCommand step(const PlanarPose& current, double dt);
  [[nodiscard]] DockPhase phase() const { return phase_; }
  [[nodiscard]] const DockingConfig& config() const { return cfg_; }

 private:
  DockingConfig cfg_;
  DockPhase phase_ = DockPhase::kFinal;
  double leg_ = 0;  // back-off distance of the current leg
};

}  // namespace msvs
