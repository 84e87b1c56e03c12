// Large-displacement servoing in phases, around the photometric DVS (control/dvs.hpp), for a camera
// over a plane whose equation in the desired camera frame is known. Pure: images in, twist out.
//
//   REGISTER  the reference is found in the current image globally (GlobalRegistrar: Fourier-Mellin
//             hypotheses, ESM refinement, ZNCC), at the start and whenever tracking is lost;
//   TRACK     the homography is followed frame to frame (ESM warm-started from the pose predicted
//             by the commanded motion) and the camera is driven by position-based servoing on the
//             pose it gives over the known plane, v = -k R^T t, w = -k theta u for (R, t) = cdMc
//             (Chaumette and Hutchinson, "Visual servo control, Part I", IEEE RAM 2006, section
//             IV-A); the twist is scaled down so that no image point moves more than a bound per
//             frame, which keeps the tracker inside its basin;
//   DVS       once the tracked error is inside the photometric law's basin, DVS takes the last
//             millimetres (its accuracy is the final one); if its error keeps rising the phase falls
//             back to TRACK from the pose propagated by the commanded motion.
//
// The caller runs the DVS law itself in the DVS phase (the controller then costs nothing per
// iteration but the pose propagation) and reports its error with dvs_done().
#pragma once

#include <cstdint>

#include "msvs/control/dvs.hpp"
#include "msvs/control/registration.hpp"
#include "msvs/hal/pose.hpp"

namespace msvs {

enum class ServoPhase : std::uint8_t { kRegister, kTrack, kDvs };
const char* to_string(ServoPhase p);

struct PhaseConfig {
  Intrinsics cam;
  PlaneDepth plane;
  RegistrationConfig registration;
  AlignConfig align;                // registration's and tracking's alignment
  int track_side = 128;             // the tracker aligns down to the pyramid level of about this side
  double min_track_zncc = 0.5;      // a tracked frame below this is a loss: register again
  double gain = 0.3;                // PBVS: fraction of the pose error commanded per iteration (k dt)
  double max_image_motion_px = 12;  // per frame, at full resolution (the tracker's basin)
  // DVS takes over inside these: where the photometric law alone converged from every start of the
  // basin grid on the textures measured (docs/servoing.md: msvs-lab basin; Klimt's is the smallest).
  double handover_t_m = 0.01;
  double handover_r_deg = 1;
  // Fall-back: the DVS error above rise_ratio x its minimum for rise_iterations in a row.
  double rise_ratio = 1.5;
  int rise_iterations = 8;
  int max_register_failures = 5;  // in a row, then the run is lost
  // Search: where the registration refuses the view, the camera turns about its own centre along
  // an Archimedean spiral of pan and tilt (rings `search_ring_deg` apart, advancing
  // `search_step_deg` of arc per iteration), registering every frame, until the reference is found
  // or the spiral reaches search_max_deg (then lost). 0: no search, hold still.
  double search_max_deg = 0;
  double search_ring_deg = 8;
  double search_step_deg = 3;
};

struct PhaseStep {
  ServoPhase phase = ServoPhase::kRegister;  // the phase this iteration ran in
  bool switched = false;                     // entered this iteration
  const char* why = "";                      // of the switch
  bool has_twist = false;                    // REGISTER and TRACK: the twist is here (DVS: the caller's)
  Vec6 twist = Vec6::Zero();                 // camera twist (m/s, rad/s)
  double zncc = -1;                          // of the registration / tracked alignment
  Pose cMcd = Pose::Identity();              // the pose estimate the phase used
  bool estimate_valid = false;
  bool lost = false;       // registration failed max_register_failures times (or the search ended)
  bool searching = false;  // REGISTER's search turned the camera this iteration
};

class PhaseController {
 public:
  Status configure(const PhaseConfig& cfg);
  [[nodiscard]] const PhaseConfig& config() const { return cfg_; }
  // The reference control image (as the DVS gets it) and its validity.
  Status set_reference(ConstImageView ref, const Mask* valid);
  // One iteration on the current control image. In the DVS phase no image work is done (the caller
  // runs the law, then calls dvs_done()).
  Status step(ConstImageView cur, const Mask* valid, double dt, PhaseStep& out);
  // The DVS iteration's error and twist (the estimate is propagated by the twist).
  void dvs_done(double rmse, const Vec6& twist, double dt);
  [[nodiscard]] ServoPhase phase() const { return phase_; }
  // Starts over in REGISTER (a new run).
  void reset();
  // The last global registration (for the log).
  [[nodiscard]] const RegistrationResult& registration() const { return reg_res_; }

 private:
  [[nodiscard]] bool inside_basin(const Pose& cMcd) const;
  Vec6 pbvs(const Pose& cMcd, double dt) const;
  void propagate(const Vec6& twist, double dt);
  PhaseConfig cfg_;
  GlobalRegistrar reg_;
  RegistrationResult reg_res_;
  AlignResult track_;
  ServoPhase phase_ = ServoPhase::kRegister;
  Pose est_ = Pose::Identity();  // cMcd, propagated by the commanded motion between measurements
  bool est_valid_ = false;
  int track_level_ = 0, register_failures_ = 0;
  double dvs_min_ = 0;
  int dvs_rising_ = 0, dvs_iterations_ = 0;
  bool fall_back_ = false;
  // The search's progress along its spiral and the rotation it has commanded (from its start).
  double search_arc_deg_ = 0;
  Eigen::Matrix3d search_R_ = Eigen::Matrix3d::Identity();
  bool search_started_ = false;
  // The search's twist for this iteration; false when the spiral has ended.
  bool search_twist(double dt, Vec6& twist);
};

}  // namespace msvs
