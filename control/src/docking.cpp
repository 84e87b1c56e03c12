#include "msvs/control/docking.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace msvs {

namespace {
double wrap_pi(double a) { return std::remainder(a, 2 * std::numbers::pi); }
}  // namespace

const char* to_string(DockPhase p) {
  switch (p) {
    case DockPhase::kBackOff:
      return "back-off";
    case DockPhase::kApproach:
      return "approach";
    case DockPhase::kFinal:
      return "final";
  }
  return "?";
}

Status DockingLaw::configure(const DockingConfig& cfg) {
  if (!(cfg.theta_max > 0 && cfg.theta_max < 1.2)) return bad_input("docking: theta_max must be in (0, 1.2) rad");
  if (!(cfg.k_y > 0 && cfg.k_theta > 0 && cfg.k_x > 0 && cfg.k_yaw > 0)) return bad_input("docking: gains must be > 0");
  if (!(cfg.back_off_min_m > 0 && cfg.back_off_max_m >= cfg.back_off_min_m))
    return bad_input("docking: back-off distances must be > 0 and ordered");
  if (!(cfg.v_max > 0 && cfg.w_max > 0)) return bad_input("docking: limits must be > 0");
  cfg_ = cfg;
  return ok_status();
}

void DockingLaw::reset(const PlanarPose& cur) {
  leg_ = std::clamp(1.5 * std::abs(cur.y) / std::sin(cfg_.theta_max), cfg_.back_off_min_m, cfg_.back_off_max_m);
  phase_ = std::abs(cur.y) < cfg_.lateral_tolerance_m ? DockPhase::kApproach : DockPhase::kBackOff;
}

BaseCommand DockingLaw::step(const PlanarPose& cur, double dt) {
  BaseCommand out;
  const double th = wrap_pi(cur.yaw);
  const double cap = dt > 0 ? 0.8 / dt : 1e9;
  const double k_theta = std::min(cfg_.k_theta, cap), k_x = std::min(cfg_.k_x, cap), k_yaw = std::min(cfg_.k_yaw, cap);
  const double v_max = std::min(cfg_.v_max, cap / cfg_.k_y);
  if (phase_ == DockPhase::kBackOff) {
    // Backwards the rear leads: heading towards +y moves the base to -y.
    const double ref = std::clamp(cfg_.k_y * cur.y, -cfg_.theta_max, cfg_.theta_max);
    out = {-v_max, k_theta * (ref - th)};
    if (cur.x <= -leg_) phase_ = DockPhase::kApproach;
  }
  if (phase_ == DockPhase::kApproach) {
    const double ref = std::clamp(-cfg_.k_y * cur.y, -cfg_.theta_max, cfg_.theta_max);
    out = {std::min(k_x * (-cur.x), v_max), k_theta * (ref - th)};
    // Two-sided: an approach that overshot (x > 0) backs up to the goal instead of stopping past it.
    if (std::abs(cur.x) < cfg_.final_x_m) phase_ = DockPhase::kFinal;
  }
  if (phase_ == DockPhase::kFinal) {
    // Heading to 0 and the forward offset held at 0 (the estimate near the goal is averaged by the
    // caller, so this does not chase single-frame jitter).
    out = {k_x * (-cur.x), -k_yaw * th};
    // Clearly off (not the estimate's jitter): another leg. The caller restarts one too when the
    // averaged pose will not settle (restart()).
    if (std::abs(cur.y) > 2 * cfg_.lateral_tolerance_m || std::abs(cur.x) > 4 * cfg_.final_x_m + 0.004) reset(cur);
  }
  out.v = std::clamp(out.v, -v_max, v_max);
  out.w = std::clamp(out.w, -cfg_.w_max, cfg_.w_max);
  return out;
}

}  // namespace msvs
