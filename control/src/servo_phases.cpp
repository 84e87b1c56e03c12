#include "msvs/control/servo_phases.hpp"

#include <Eigen/Geometry>
#include <numbers>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace msvs {

const char* to_string(ServoPhase p) {
  switch (p) {
    case ServoPhase::kRegister:
      return "register";
    case ServoPhase::kTrack:
      return "track";
    case ServoPhase::kDvs:
      return "dvs";
  }
  return "?";
}

Status PhaseController::configure(const PhaseConfig& cfg) {
  if (cfg.cam.width < 32 || cfg.cam.height < 32) return bad_input("phases: image too small");
  if (!(cfg.plane.distance > 0)) return bad_input("phases: plane distance must be > 0");
  if (!(cfg.gain > 0 && cfg.gain <= 1)) return bad_input("phases: gain must be in (0, 1]");
  if (!(cfg.max_image_motion_px > 0)) return bad_input("phases: max_image_motion_px must be > 0");
  if (cfg.handover_t_m < 0 || cfg.handover_r_deg < 0) return bad_input("phases: hand-over thresholds must be >= 0");
  if (cfg.rise_iterations < 1 || cfg.max_register_failures < 1) return bad_input("phases: counts must be >= 1");
  cfg_ = cfg;
  // The tracker's (and the registration's) finest level: the coarsest still about track_side wide.
  track_level_ = 0;
  for (int side = std::min(cfg.cam.width, cfg.cam.height); side / 2 >= cfg.track_side; side /= 2) ++track_level_;
  AlignConfig a = cfg.align;
  a.finest_level = track_level_;
  if (auto st = reg_.configure(cfg.registration, a); !st) return st;
  reg_.set_plane(cfg.cam, cfg.plane);
  reset();
  return ok_status();
}

Status PhaseController::set_reference(ConstImageView ref, const Mask* valid) {
  if (ref.width != cfg_.cam.width || ref.height != cfg_.cam.height)
    return bad_input("phases: reference size does not match the camera");
  return reg_.set_reference(ref, valid);
}

void PhaseController::reset() {
  phase_ = ServoPhase::kRegister;
  est_ = Pose::Identity();
  est_valid_ = false;
  register_failures_ = 0;
  fall_back_ = false;
  dvs_rising_ = dvs_iterations_ = 0;
  dvs_min_ = 0;
  search_arc_deg_ = 0;
  search_R_.setIdentity();
  search_started_ = false;
}

bool PhaseController::search_twist(double dt, Vec6& twist) {
  // The spiral r = ring / (2 pi) phi in (pan, tilt) degrees; phi advanced so that the arc grows by
  // search_step_deg (ds = sqrt(r^2 + (dr/dphi)^2) dphi).
  const double k = cfg_.search_ring_deg / (2 * std::numbers::pi);
  double phi = search_arc_deg_;  // the spiral's angle parameter (radians)
  const double r0 = k * phi;
  phi += cfg_.search_step_deg / std::max(std::hypot(r0, k), 1e-9);
  search_arc_deg_ = phi;
  const double r = k * phi;
  if (r > cfg_.search_max_deg) return false;
  const double pan = deg2rad(r * std::cos(phi)), tilt = deg2rad(r * std::sin(phi));
  const Eigen::Matrix3d target =
      (Eigen::AngleAxisd(pan, Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  // The camera frame's rotation that takes it from where the search has turned it to the target.
  const Eigen::Vector3d w = theta_u(search_R_.transpose() * target);
  twist.setZero();
  twist.tail<3>() = w / dt;
  search_R_ = target;
  return true;
}

bool PhaseController::inside_basin(const Pose& cMcd) const {
  return translation_error(cMcd) <= cfg_.handover_t_m && rotation_error_deg(cMcd) <= cfg_.handover_r_deg;
}

void PhaseController::propagate(const Vec6& twist, double dt) {
  // The camera moves by exp(twist dt) in its own frame: cMcd <- exp(twist dt)^-1 cMcd.
  est_ = se3_exp(twist * dt).inverse() * est_;
}

Vec6 PhaseController::pbvs(const Pose& cMcd, double dt) const {
  const Pose cdMc = cMcd.inverse();
  Vec6 xi;  // the displacement of this iteration
  xi.head<3>() = -cfg_.gain * (cdMc.linear().transpose() * cdMc.translation());
  xi.tail<3>() = -cfg_.gain * theta_u(cdMc.linear());
  // Bound the image motion: where the reference's grid points are now and after the step.
  const Eigen::Matrix3d H0 = homography_from_pose(cMcd, cfg_.cam, cfg_.plane);
  const Eigen::Matrix3d H1 = homography_from_pose(se3_exp(xi).inverse() * cMcd, cfg_.cam, cfg_.plane);
  double worst = 0;
  for (int i = 0; i <= 4; ++i)
    for (int j = 0; j <= 4; ++j) {
      const Eigen::Vector3d p((cfg_.cam.width - 1) * j / 4.0, (cfg_.cam.height - 1) * i / 4.0, 1);
      const Eigen::Vector3d a = H0 * p, b = H1 * p;
      if (a.z() <= 1e-9 || b.z() <= 1e-9) continue;
      worst = std::max(worst, (a.head<2>() / a.z() - b.head<2>() / b.z()).norm());
    }
  if (worst > cfg_.max_image_motion_px) xi *= cfg_.max_image_motion_px / worst;
  return xi / dt;
}

Status PhaseController::step(ConstImageView cur, const Mask* valid, double dt, PhaseStep& out) {
  out = PhaseStep{};
  if (!(dt > 0)) return bad_input("phases: dt must be > 0");
  if (phase_ == ServoPhase::kDvs) {
    if (!fall_back_) {
      out.phase = ServoPhase::kDvs;
      out.cMcd = est_;
      out.estimate_valid = est_valid_;
      return ok_status();
    }
    fall_back_ = false;
    phase_ = ServoPhase::kTrack;
    out.switched = true;
    out.why = "the DVS error kept rising";
  }
  out.phase = phase_;
  if (phase_ == ServoPhase::kTrack) {
    HomographyAligner& al = reg_.aligner();
    if (auto st = al.set_current(cur, valid); !st) return st;
    // Warm start: the homography of the pose propagated by the commanded motion, from two levels
    // above the finest (the per-frame image motion is bounded, so that is inside the basin).
    const Eigen::Matrix3d Hp = homography_from_pose(est_, cfg_.cam, cfg_.plane);
    if (auto st = al.align(Hp, track_level_ + 2, track_); !st) return st;
    auto pose = pose_from_homography(track_.H, cfg_.cam, cfg_.plane);
    out.zncc = track_.zncc;
    if (!track_.ok || track_.zncc < cfg_.min_track_zncc || !pose ||
        plane_inconsistency(track_.H, cfg_.cam, cfg_.plane) > cfg_.registration.max_plane_inconsistency) {
      phase_ = ServoPhase::kRegister;
      out.phase = phase_;
      out.switched = true;
      out.why = "tracking lost";
    } else {
      est_ = pose.value();
      est_valid_ = true;
    }
  }
  if (phase_ == ServoPhase::kRegister) {
    if (auto st = reg_.register_image(cur, valid, reg_res_); !st) return st;
    out.zncc = reg_res_.best.zncc;
    auto pose = reg_res_.accepted ? pose_from_homography(reg_res_.best.H, cfg_.cam, cfg_.plane)
                                  : Result<Pose>(bad_input("no pose"));
    if (!pose) {
      // Refused: search where configured, else hold still (the view may clear: a passing
      // occlusion) and give up after a few.
      out.has_twist = true;
      if (!out.switched) out.why = "registration refused";
      ++register_failures_;
      if (cfg_.search_max_deg > 0) {
        if (!search_started_) {
          search_started_ = true;
          search_arc_deg_ = 0;
          search_R_.setIdentity();
        }
        out.searching = search_twist(dt, out.twist);
        out.lost = !out.searching;
        if (out.searching) propagate(out.twist, dt);
      } else {
        out.lost = register_failures_ >= cfg_.max_register_failures;
      }
      return ok_status();
    }
    register_failures_ = 0;
    est_ = pose.value();
    est_valid_ = true;
    phase_ = ServoPhase::kTrack;
    if (!out.switched) {
      out.switched = true;
      out.why = "registered";
    }
  }
  out.cMcd = est_;
  out.estimate_valid = true;
  if (inside_basin(est_)) {
    phase_ = ServoPhase::kDvs;
    out.phase = ServoPhase::kDvs;
    out.switched = true;
    out.why = "inside the DVS basin";
    dvs_rising_ = dvs_iterations_ = 0;
    dvs_min_ = std::numeric_limits<double>::infinity();
    return ok_status();
  }
  out.twist = pbvs(est_, dt);
  out.has_twist = true;
  propagate(out.twist, dt);
  return ok_status();
}

void PhaseController::dvs_done(double rmse, const Vec6& twist, double dt) {
  propagate(twist, dt);
  ++dvs_iterations_;
  if (rmse < dvs_min_) {
    dvs_min_ = rmse;
    dvs_rising_ = 0;
  } else if (rmse > cfg_.rise_ratio * dvs_min_) {
    if (++dvs_rising_ >= cfg_.rise_iterations) fall_back_ = true;
  } else {
    dvs_rising_ = 0;
  }
}

}  // namespace msvs
