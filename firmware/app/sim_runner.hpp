// One simulated servoing run: the simulated camera (drivers) renders the cube, a fusion method
// (fusion) makes the image, DVS (control) computes the twist, the camera moves. This is wiring, so
// it lives in firmware/; msvs and msvs-lab share it.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "msvs/control/dvs.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/drivers/sim_outcome.hpp"
#include "msvs/fusion/fusion.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct SimOptions {
  std::string scenario = "default";    // default | visp
  std::string scene;                   // family name or cube file (overrides the scenario's)
  std::string fusion = "lb";           // ps | mean | snr | pca | lb (lb: the embedded model by default)
  std::string weights;                 // lb weights file (embedded model when empty)
  std::string engine = "auto";         // lb encoder engine: auto (fixed-point when calibrated), float, fixed
  std::string gradients = "computed";  // computed | ae (the gradient encoders)
  // direct (cube) | toucan (the simulated TOUCAN transport: re-mosaicked raw frames through the camera
  // service) | replay (recorded cube files through the replay transport, open loop)
  std::string camera = "direct";
  std::vector<std::string> replay_files;  // --camera replay: the first is the reference view
  double replay_rate_hz = 30;
  double noise_mean = 0;
  double noise_var = 0;
  std::uint64_t seed = 1;
  // The light of the reference capture and of the run (drivers/illumination.hpp specs; "": equal
  // energy; an empty run light is the reference's), and the law's photometric compensation
  // (none | normalised, control/dvs.hpp).
  std::string illum_ref, illum;
  std::string photometric;      // "": none, or normalised under --perturb
  int photometric_window = 16;  // local: the window's half size in pixels
  // The photon-counting sensor (drivers/sensor_model.hpp: "none", "toucan[,electrons=N,read=N]"),
  // beside or instead of the additive noise; seeded by `seed`.
  std::string sensor;
  std::optional<std::array<double, 6>> init;  // tx ty tz (m) rx ry rz (deg, theta-u): cdMc
  int max_iters = 0;                          // 0: the scenario's
  int width = 0, height = 0;                  // 0: the scenario's
  std::string law;                            // "" (scenario's), visp, paper, esm
  double sse_threshold = -1;
  double blur_sigma = -1;  // < 0: the law's
  int supersampling = 0;   // 0: the scenario's
  double mu_final = -1;    // < 0: the law's                  // < 0: the scenario's
  int threads = 2;         // fusion workers (a fixed pool created at start)
  // Large-displacement phases (control/servo_phases.hpp): "auto" registers the reference globally,
  // tracks it under position-based servoing, and hands over to DVS inside its basin; "dvs" runs the
  // photometric law alone from the first iteration; "" takes the law's: dvs for `visp` (ViSP's servo
  // reproduced as it is, to compare with ViSP), auto otherwise.
  std::string phases;
  // The default scenario's plane (0.8 m) and scene texture enlarged by this factor around the same
  // scene (drivers/scene.hpp extent), so that a far start does not see the plane's edge.
  double plane_extent = 1;
  double handover_t_m = -1;  // < 0: the phase controller's default
  double handover_r_deg = -1;
  double track_min_zncc = -1;
  double max_image_motion_px = -1;
  double pbvs_gain = -1;
  // What the camera sees beyond the plane (drivers/sim_camera.hpp): "wall" or "dark".
  std::string background = "wall";
  // The success tolerance on the ground truth (< 0: the scenario's).
  double tol_mm = -1, tol_deg = -1;
  // The law's gain at the noise floor (control/noise_floor.hpp): "on" (measured on a second
  // capture of the reference) or "off" (the plain law at every frame).
  std::string noise_gain = "on";
  // The look-at benchmark's camera and start (docs/bench-lookat.md): square pixels of this focal
  // length (principal point at the centre; 0: the scenario's, scaled with --size), the desired
  // camera this far from the plane's centre (0: the scenario's), and the perturbed condition drawn
  // from a seed (drivers/perturbation.hpp: the run's light, occluders, defocus, the paper's noise).
  double focal_px = 0;
  double plane_distance = 0;
  // The registration's keypoint stage (control/keypoints.hpp) where the similarity stages fail.
  bool keypoints = false;
  // Where the registration refuses the start, the camera searches along a spiral of pan and tilt
  // up to this angle (control/servo_phases.hpp); 0: no search.
  double search_deg = 0;
  std::optional<std::uint64_t> perturb;
  // Chromatic adaptation of the cube before fusion (fusion.hpp): "on", "off", "" (on under --perturb).
  std::string chromatic;
  // Robust weights in the DVS law (dvs.hpp): "on", "off", "" (on under --perturb).
  std::string robust;
};

struct SimIteration {
  int iteration = 0;
  Eigen::Vector3d t_err = Eigen::Vector3d::Zero();   // cdMc translation (m)
  Eigen::Vector3d tu_err = Eigen::Vector3d::Zero();  // cdMc theta-u (deg)
  double translation_error_m = 0;
  double rotation_error_deg = 0;
  double sse_255 = 0;
  double rmse = 0;
  Vec6 velocity = Vec6::Zero();
  double fusion_ms = 0;
  double control_ms = 0;
  double render_ms = 0;
  std::size_t pixels = 0;
  const char* phase = "dvs";  // register | track | dvs (servo_phases.hpp)
  bool switched = false;      // the phase was entered this iteration
  const char* why = "";       // ... because
  double zncc = -1;           // registration or tracking score (REGISTER, TRACK)
  double t_s = 0;             // simulated time (iteration x the law's period)
  double noise_gain = 1;      // the noise-floor filter's mean gain (1: the plain law)
  // During the progress callback only (null in SimResult::history): this iteration's fused image and
  // the fused reference (telemetry, msvs sim --record).
  const Image* fused = nullptr;
  const Image* reference = nullptr;
};

struct SimResult {
  std::string scenario, fusion, scene, law;
  std::uint64_t seed = 1;
  std::vector<SimIteration> history;  // index 0 = before the first command
  // The one definition (drivers/sim_outcome.hpp): the stop rule fired and the truth is within the
  // tolerance.
  bool converged = false;
  bool open_loop = false;  // replay: the commands do not move the recorded camera; no ground truth
  std::string stop_reason;
  StopKind stop_kind = StopKind::kIterationCap;
  Outcome outcome;
  Tolerance tolerance;
  int iterations = 0;
  int phase_iterations[3] = {0, 0, 0};  // register, track, dvs (servo_phases.hpp)
  // The step covariance one frame's noise gives, as the RMS of its translation (m) and rotation
  // (deg): the plain law's jitter at the goal (0: a clean camera).
  double step_noise_t_m = 0, step_noise_r_deg = 0;
  double final_translation_error_m = 0;
  double final_rotation_error_deg = 0;
  double final_photometric_rmse = 0;
  double fusion_ms_mean = 0, control_ms_mean = 0, cycle_ms_mean = 0;
  int width = 0, height = 0;
  std::string camera_report;  // frame-health counters of the camera path (toucan)
  std::string perturbation;   // --perturb: what was drawn
};

using SimProgress = std::function<void(const SimIteration&)>;

Result<SimResult> run_sim(const SimOptions& opt, const SimProgress& progress = {});

// Result as the contract's JSON object.
std::string sim_json(const SimResult& r);
// One row per iteration.
std::string sim_csv(const SimResult& r);

}  // namespace msvs
