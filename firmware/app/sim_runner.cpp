#include "sim_runner.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <sstream>
#include <tuple>

#include "compose.hpp"
#include "fusion_factory.hpp"
#include "msvs/control/noise_floor.hpp"
#include "msvs/control/servo_phases.hpp"
#include "msvs/drivers/camera_sources.hpp"
#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/perturbation.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/socketcan.hpp"  // LinuxClock
#include "msvs/drivers/thread_pool.hpp"
#include "msvs/drivers/toucan.hpp"
#include "msvs/fusion/gradient.hpp"

namespace msvs {

namespace {

using SteadyClock = std::chrono::steady_clock;
double ms_since(SteadyClock::time_point t0) {
  return std::chrono::duration<double, std::milli>(SteadyClock::now() - t0).count();
}

struct Scenario {
  Intrinsics cam;
  PlanarTarget target;
  Pose cdMo = Pose::Identity();
  Pose cMo_init = Pose::Identity();
  double dt = 0.04;
  int max_iters = 400;
  // Stopping rules: photometric SSE (8-bit grey levels, inside the border), or no drift: the mean
  // of the applied steps over the last `drift_window` iterations (a signed mean, so noise jitter
  // averages out while a systematic approach does not) below both thresholds.
  double sse_threshold = 1e4;
  double drift_t_threshold = 0;  // m per iteration (0: rule off)
  double drift_r_threshold = 0;  // rad per iteration
  int drift_window = 20;
  // Ground-truth acceptance in simulation (the one definition: drivers/sim_outcome.hpp).
  Tolerance tol{0.005, 0.5};
  int bit_depth = 0;      // camera quantisation (0 = float)
  int supersampling = 1;  // samples per pixel axis
  double blur = 0;        // Gaussian sigma of the control image (pixels)
  DvsConfig dvs;
  std::string scene_name;
};

std::string klimt_dir() {
  if (const char* e = std::getenv("VISP_INPUT_IMAGE_PATH"); e != nullptr) {
    const std::string p = std::string(e) + "/Klimt";
    if (std::filesystem::exists(p)) return p;
  }
  return "/usr/share/visp-images-data/ViSP-images/Klimt";
}

// Law presets. `blur` is the Gaussian sigma (pixels) applied to the fused image before the law.
void set_law(DvsConfig& d, double& blur, const std::string& law) {
  if (law == "visp") {  // ViSP's LM example: L at desired, lambda dt = 1.2, mu 0.01 -> 1e-4 at 90
    d.interaction = InteractionAt::kDesired;
    d.gain = Vec6::Constant(1.2);
    d.mu_initial = 0.01;
    d.mu_final = 1e-4;
    d.mu_switch_iteration = 90;
    blur = 0;
  } else if (law == "paper") {  // the paper's per-DoF gains 0.1 / 0.05 on the msvs law below
    d.interaction = InteractionAt::kMean;
    d.gain = DvsConfig::paper_gains();
    d.mu_initial = 0.01;
    d.mu_final = 1e-6;
    d.mu_switch_iteration = 10;
    blur = 1.0;
  } else if (law == "esm") {
    // msvs' law: L from the mean of current and desired gradients (ESM-style), the full damped
    // Gauss-Newton step, images smoothed by a 1-pixel Gaussian so the 7-tap derivative matches how
    // the image really changes, and LM damping dropped to 1e-6 after 10 iterations: with ViSP's
    // 1e-4 the damping, not the texture, limits the weakly observable tx/ry and ty/rx modes
    // (their eigenvalues of H are ~1e-4 of diag(H) at this field of view).
    d.interaction = InteractionAt::kMean;
    d.gain = Vec6::Constant(1.0);
    d.mu_initial = 0.01;
    d.mu_final = 1e-6;
    d.mu_switch_iteration = 10;
    blur = 1.0;
  }
}

bool valid_law(const std::string& law) { return law.empty() || law == "visp" || law == "paper" || law == "esm"; }

// Generated scenes are kept for the process (an evaluation runs hundreds of simulations on a few).
Result<Cube> generated_scene(const SceneSpec& spec) {
  static std::mutex m;
  static std::map<std::tuple<std::string, std::uint64_t, int, double>, Cube> cache;
  const auto key = std::make_tuple(spec.family, spec.seed, spec.size, spec.extent);
  {
    std::lock_guard<std::mutex> l(m);
    if (auto it = cache.find(key); it != cache.end()) return it->second;
  }
  auto c = generate_scene(spec);
  if (!c) return c;
  std::lock_guard<std::mutex> l(m);
  if (cache.size() >= 8) cache.clear();
  return cache.emplace(key, std::move(c.value())).first->second;
}

Result<Cube> load_scene(const std::string& scene, int default_size, double extent = 1) {
  for (const auto f : kSceneFamilies)
    if (scene == f)
      return generated_scene({scene, 1, std::min(4096, static_cast<int>(std::lround(default_size * extent))), extent});
  if (extent != 1) return bad_input("sim: --plane-extent needs a generated scene (a family name), not a file");
  return read_cube(scene);
}

Result<Scenario> make_scenario(const SimOptions& o) {
  Scenario s;
  if (o.scenario == "visp") {
    // ViSP's photometricVisualServoing example (docs/simulation.md): Klimt on a 0.60 x 0.43 m plane at
    // Z = 1 m, 320x240, px = py = 870; cdMo t = (0,0,1); cMo t = (0,0,1.2), theta-u (15,-5,20) deg.
    s.cam = {870, 870, 160, 120, 320, 240};
    const std::string tex = o.scene.empty() ? klimt_dir() + "/Klimt.pgm" : o.scene;
    auto cube = load_scene(tex, 512);
    if (!cube) return cube.error();
    s.target = {std::move(cube.value()), 0.60, 0.43};
    s.scene_name = tex;
    s.cdMo = make_pose({0, 0, 1}, {0, 0, 0});
    s.cMo_init = make_pose({0, 0, 1.2}, {deg2rad(15), deg2rad(-5), deg2rad(20)});
    s.dt = 0.04;
    s.max_iters = 400;
    s.sse_threshold = 1e4;
    // ViSP's SSE stop cannot fire under noise (the noise alone sums above it): the no-drift rule
    // ends a noisy run at its fixed point, as in the default scenario.
    s.drift_t_threshold = 1e-5;
    s.drift_r_threshold = deg2rad(1e-3);
    s.bit_depth = 8;  // ViSP's example renders 8-bit grey images (vpImage<unsigned char>)
    s.dvs.border = 10;
    set_law(s.dvs, s.blur, o.law.empty() ? "esm" : o.law);
  } else if (o.scenario == "default") {
    // The embedded default: scene `vehicle` seed 1 on a 0.8 x 0.8 m plane, camera 512x512 with
    // px = py = 700 at 0.8 m in front of it, started 5 cm / 3 cm / 10 cm and (4, -3, 6) deg off.
    s.cam = {700, 700, 256, 256, 512, 512};
    const SceneSpec def = default_scene();
    if (!(o.plane_extent >= 1 && o.plane_extent <= 8)) return bad_input("sim: --plane-extent must be in [1, 8]");
    auto cube = load_scene(o.scene.empty() ? def.family : o.scene, 512, o.plane_extent);
    if (!cube) return cube.error();
    s.target = {std::move(cube.value()), 0.8 * o.plane_extent, 0.8 * o.plane_extent};
    s.scene_name = o.scene.empty() ? def.family + "-" + std::to_string(def.seed) : o.scene;
    if (o.plane_distance != 0 && !(o.plane_distance >= 0.1 && o.plane_distance <= 10))
      return bad_input("sim: --plane-distance must be in [0.1, 10] m");
    s.cdMo = make_pose({0, 0, o.plane_distance > 0 ? o.plane_distance : 0.8}, {0, 0, 0});
    const Pose cdMc = make_pose({0.05, 0.03, 0.10}, {deg2rad(4), deg2rad(-3), deg2rad(6)});
    s.cMo_init = cdMc.inverse() * s.cdMo;
    s.dt = 0.04;
    s.max_iters = 1000;
    // An RMS of 0.1 grey level over the 492 x 492 pixels inside the border (ViSP's 1e4 over 66000
    // pixels is 0.39, too loose for smooth synthetic scenes); with noise the drift rule ends the run.
    s.sse_threshold = 0.01 * 492.0 * 492.0;
    s.drift_t_threshold = 1e-5;
    s.drift_r_threshold = deg2rad(1e-3);
    s.dvs.border = 10;
    set_law(s.dvs, s.blur, o.law.empty() ? "esm" : o.law);
  } else {
    return bad_input("sim: unknown scenario '" + o.scenario + "' (default, visp)");
  }
  if (o.width > 0 && o.height > 0) {
    // Same field of view at another resolution.
    const double k = static_cast<double>(o.width) / s.cam.width;
    // The same RMS over the new pixel count (the ratio is taken before the intrinsics change).
    s.sse_threshold *= static_cast<double>((o.width - 2 * s.dvs.border) * (o.height - 2 * s.dvs.border)) /
                       ((s.cam.width - 2 * s.dvs.border) * (s.cam.height - 2 * s.dvs.border));
    s.cam = {s.cam.px * k, s.cam.py * k, o.width / 2.0, o.height / 2.0, o.width, o.height};
    // The default scenario's RMS threshold (0.1 grey level at 512 px) also scales with the
    // resolution: a coarser image of the same view is smoother, so the same RMS is a larger pose
    // error (at 128 px, 0.1 grey level stopped forest 5 mm off; 0.025 ends within 0.1 mm).
    if (o.scenario == "default") s.sse_threshold *= k * k;
  }
  if (o.focal_px != 0) {
    if (!(o.focal_px >= 10 && o.focal_px <= 1e5)) return bad_input("sim: --focal-px must be in [10, 1e5] pixels");
    s.cam.px = s.cam.py = o.focal_px;
  }
  if (o.plane_distance > 0 && o.scenario != "default")
    return bad_input("sim: --plane-distance applies to the default scenario");
  if (o.init) {
    const auto& a = *o.init;
    const Pose cdMc = make_pose({a[0], a[1], a[2]}, {deg2rad(a[3]), deg2rad(a[4]), deg2rad(a[5])});
    s.cMo_init = cdMc.inverse() * s.cdMo;
  }
  if (o.max_iters > 0) s.max_iters = o.max_iters;
  if (o.sse_threshold >= 0) s.sse_threshold = o.sse_threshold;
  if (o.mu_final >= 0) s.dvs.mu_final = o.mu_final;
  if (o.blur_sigma >= 0) s.blur = o.blur_sigma;
  if (o.tol_mm >= 0) s.tol.t_m = o.tol_mm / 1000;
  if (o.tol_deg >= 0) s.tol.r_deg = o.tol_deg;
  s.dvs.cam = s.cam;
  // The target plane Z_o = 0 in the desired camera frame: n = R (0,0,1), d = n . t.
  Eigen::Vector3d n = s.cdMo.linear().col(2);
  double d = n.dot(s.cdMo.translation());
  if (d < 0) {
    n = -n;
    d = -d;
  }
  s.dvs.plane = {n, d};
  return s;
}

}  // namespace

namespace {

// Camera path: the rendered cube directly, or a transport behind hal/RawCamera read through the
// camera service as the robot reads it: the simulated TOUCAN (the rendered cube re-mosaicked to a
// raw 12-bit frame, frame health, demosaic) or the replay of recorded cube files.
class SimCameraPath {
 public:
  static Result<std::unique_ptr<SimCameraPath>> create(const SimOptions& o, const Scenario& s, SimCamera& cam) {
    if (o.camera != "direct" && o.camera != "toucan" && o.camera != "replay")
      return bad_input("sim: --camera must be direct, toucan or replay");
    auto p = std::unique_ptr<SimCameraPath>(new SimCameraPath(o, s, cam));
    if (p->toucan_ && s.cam.width != s.cam.height) return bad_input("sim: --camera toucan needs a square image");
    if (p->toucan_) {
      SimCamera* c = &cam;
      Mask* rv = &p->rendered_valid_;
      p->transport_ = std::make_unique<SimulatedToucanCamera>(
          p->tcal_,
          [c, rv](Cube& cube, const CameraSettings&) {  // msvs sim's camera runs at a fixed exposure
            c->render(cube, *rv);
            return ok_status();
          },
          p->wall_);
    } else if (p->replay_) {
      if (o.replay_files.empty()) return bad_input("sim: --camera replay needs --replay FILE...");
      auto first = read_cube(o.replay_files.front());
      if (!first) return first.error();
      if (first->width() != s.cam.width || first->height() != s.cam.height || first->width() != first->height())
        return bad_input("sim: replay frames are " + std::to_string(first->width()) + "x" +
                         std::to_string(first->height()) + ", the camera is " + std::to_string(s.cam.width) + "x" +
                         std::to_string(s.cam.height) + " (pass --size to match; square frames)");
      auto rc = ReplayCamera::open(o.replay_files, p->tcal_, p->wall_, false);
      if (!rc) return rc.error();
      p->replay_cam_ = rc.value().get();
      p->transport_ = std::move(rc.value());
    }
    if (p->transport_)
      p->service_ = std::make_unique<CameraService>(*p->transport_, p->tcal_,
                                                    CameraSettings{10.0, 1.0, p->replay_ ? o.replay_rate_hz : 200.0},
                                                    2'000'000'000, 0.05);
    return p;
  }
  [[nodiscard]] bool replay() const { return replay_; }

  // The next frame and its valid mask; false: the replay has ended.
  Result<bool> acquire(Cube& c, Mask& v) {
    if (!service_) {
      cam_.render(c, v);
      return true;
    }
    for (int attempt = 0; attempt < 3; ++attempt) {
      auto r = service_->next(c, wall_.now_ns(), wall_.now_ns() + 2'000'000'000);
      if (!r) return r.error();
      if (*r) {
        if (toucan_) {
          v = rendered_valid_;
        } else if (v.width() != c.width() || v.height() != c.height()) {
          v = Mask(c.width(), c.height(), 1);
        }
        return true;
      }
      if (replay_cam_ != nullptr && replay_cam_->finished()) return false;
    }
    return runtime_error("sim: no fresh camera frame (" + service_->status().last_error + ")");
  }

  // The frame-health counters of a transport ("" for the direct path).
  [[nodiscard]] std::string report(const std::string& camera) const {
    if (!service_) return "";
    const FrameHealthCounters& hc = service_->health();
    std::ostringstream os;
    os << "camera " << camera << " (" << tcal_.width << "x" << tcal_.height << " 12-bit mosaic, unit '" << tcal_.unit
       << "'): frames " << hc.frames << ", good " << hc.good << ", dropped " << hc.dropped << ", duplicated "
       << hc.duplicated << ", truncated " << hc.truncated << ", late " << hc.late << ", saturated " << hc.saturated;
    return os.str();
  }

 private:
  SimCameraPath(const SimOptions& o, const Scenario& s, SimCamera& cam)
      : cam_(cam),
        toucan_(o.camera == "toucan"),
        replay_(o.camera == "replay"),
        tcal_(simulated_toucan_calibration(s.cam.width, 12)) {}

  SimCamera& cam_;
  bool toucan_, replay_;
  LinuxClock wall_;
  ToucanCalibration tcal_;
  Mask rendered_valid_;
  std::unique_ptr<RawCamera> transport_;
  std::unique_ptr<CameraService> service_;
  ReplayCamera* replay_cam_ = nullptr;
};

// The phase controller of --phases auto (nullptr for dvs: the photometric law alone), its reference
// the same control image as the law's.
Result<std::unique_ptr<PhaseController>> make_phases(const SimOptions& o, const Scenario& s, ConstImageView ci,
                                                     const Mask& ref_valid) {
  const std::string mode = !o.phases.empty() ? o.phases : o.law == "visp" ? "dvs" : "auto";
  if (mode == "dvs") return std::unique_ptr<PhaseController>();
  if (mode != "auto") return bad_input("sim: --phases must be auto or dvs");
  PhaseConfig pc;
  pc.cam = s.cam;
  pc.plane = s.dvs.plane;
  if (o.handover_t_m >= 0) pc.handover_t_m = o.handover_t_m;
  if (o.handover_r_deg >= 0) pc.handover_r_deg = o.handover_r_deg;
  if (o.track_min_zncc >= 0) pc.min_track_zncc = o.track_min_zncc;
  if (o.max_image_motion_px > 0) pc.max_image_motion_px = o.max_image_motion_px;
  if (o.pbvs_gain > 0) pc.gain = o.pbvs_gain;
  pc.registration.keypoints = o.keypoints;
  if (o.search_deg > 0) pc.search_max_deg = o.search_deg;
  auto phases = std::make_unique<PhaseController>();
  if (auto st = phases->configure(pc); !st) return st.error();
  if (auto st = phases->set_reference(ci, &ref_valid); !st) return st.error();
  return phases;
}

// The photometric law's stopping rules (its phase only): the SSE threshold, or no drift over the
// last drift_window steps. Sets the result and returns true when the run ends here.
// Under image noise the law's noise-floor filter (noise_floor.hpp) replaces the drift rule: the run
// is done when the filter has averaged for `floor_window` iterations in a row at a gain below
// `floor_gain` (its steady state: the steps are the noise, averaged), `floor_count` so far.
constexpr int kFloorWindow = 50;
bool photometric_stop(const Scenario& s, bool replay, const SimIteration& it, const Vec6& velocity,
                      std::vector<Vec6>& steps, int floor_count, SimResult& r) {
  if (!replay && it.sse_255 <= s.sse_threshold) {
    r.stop_kind = StopKind::kPhotometricFloor;
    r.stop_reason = "photometric floor: the error below its threshold";
    return true;
  }
  if (floor_count >= 0) {
    if (floor_count < kFloorWindow) return false;
    r.stop_kind = StopKind::kNoiseFloor;
    char b[160];
    std::snprintf(b, sizeof b, "noise floor: the law averaging the image noise (gain %.3f) for %d iterations",
                  it.noise_gain, kFloorWindow);
    r.stop_reason = b;
    return true;
  }
  steps.push_back(velocity * s.dt);
  if (!replay && s.drift_t_threshold > 0 && static_cast<int>(steps.size()) >= s.drift_window) {
    Vec6 mean = Vec6::Zero();
    for (auto it2 = steps.end() - s.drift_window; it2 != steps.end(); ++it2) mean += *it2;
    mean /= s.drift_window;
    if (mean.head<3>().norm() < s.drift_t_threshold && mean.tail<3>().norm() < s.drift_r_threshold) {
      r.stop_kind = StopKind::kNoDrift;
      r.stop_reason = "no drift: the mean step over " + std::to_string(s.drift_window) + " iterations below threshold";
      return true;
    }
  }
  return false;
}

// Final numbers of a run, judged by the one definition (drivers/sim_outcome.hpp): the controller's
// rule said "done" and the simulator, which knows the truth, finds it within the tolerance.
void finish_sim(const Scenario& s, double fusion_sum, double control_sum, double cycle_sum, SimResult& r) {
  const auto& last = r.history.back();
  r.tolerance = s.tol;
  if (!r.open_loop) {
    std::vector<TruthSample> truth;
    truth.reserve(r.history.size());
    for (const auto& h : r.history) truth.push_back({h.t_err, h.tu_err});
    r.outcome = judge_run(r.stop_kind, truth, s.tol);
    if (stop_rule_fired(r.stop_kind) && !r.outcome.truth_within_tolerance) {
      char b[128];
      std::snprintf(b, sizeof b, "; stalled: the truth outside %.3g mm / %.3g deg", s.tol.t_m * 1000, s.tol.r_deg);
      r.stop_reason += b;
    }
  }
  r.converged = r.outcome.success;
  r.final_translation_error_m = last.translation_error_m;
  r.final_rotation_error_deg = last.rotation_error_deg;
  r.final_photometric_rmse = last.rmse;
  const double n = std::max(1, r.iterations);
  r.fusion_ms_mean = fusion_sum / n;
  r.control_ms_mean = control_sum / n;
  r.cycle_ms_mean = cycle_sum / n;
}

}  // namespace

namespace {

// One simulated servoing run: the reference view at the desired pose, then one iteration per call
// (capture, fusion, the phase controller or the photometric law, the stopping rules, the motion).
class SimRun {
 public:
  SimRun(const SimOptions& o, Scenario& s, const Illumination& ref, const Illumination& run, const SensorModel& sensor)
      : o_(o),
        s_(s),
        cam_(s.cam, &s.target),
        blur_(static_cast<float>(s.blur)),
        illum_ref_(ref),
        illum_run_(run),
        sensor_(sensor) {}

  // Fusion, law, camera path and the reference view.
  Status init() {
    auto sf = compose_sim_fusion(o_.fusion, o_.weights, o_.engine, o_.gradients, o_.threads);
    if (!sf) return sf.error();
    f_ = std::move(sf.value());
    if (auto st = dvs_.configure(s_.dvs); !st) return st;
    if (o_.perturb) pert_ = draw_perturbation(*o_.perturb, s_.target.texture.band_info());
    chromatic_ = o_.chromatic == "on" || (o_.chromatic.empty() && o_.perturb.has_value());
    cam_.set_noise(o_.perturb ? pert_.noise : NoiseSpec{o_.noise_mean, o_.noise_var, o_.seed});
    cam_.set_illumination(illum_ref_);  // the reference's light; the run's after set_reference()
    cam_.set_sensor(sensor_);
    cam_.set_bit_depth(s_.bit_depth);
    cam_.set_supersampling(o_.supersampling > 0 ? o_.supersampling : s_.supersampling);
    Background bg{};
    if (!parse_background(o_.background, bg))
      return bad_input("sim: --background '" + o_.background + "' (wall, dark)");
    cam_.set_background(bg);
    auto path = SimCameraPath::create(o_, s_, cam_);
    if (!path) return path.error();
    camera_ = std::move(path.value());
    return set_reference();
  }

  void describe(SimResult& r) const {
    r.scenario = o_.scenario;
    r.seed = o_.seed;
    r.fusion = std::string(f_.fusion->name());
    r.scene = s_.scene_name;
    r.law = o_.law.empty() ? "esm" : o_.law;
    r.width = s_.cam.width;
    r.height = s_.cam.height;
    r.open_loop = camera_->replay();
    if (o_.perturb) r.perturbation = msvs::describe(pert_);
  }

  // Iteration k; true when the run ends here (r.stop_reason says why).
  Result<bool> iterate(int k, SimResult& r, const SimProgress& progress);
  // The stop rules after iteration k's step; true (r.stop_kind, r.stop_reason set) to end the run.
  bool stop_here(int k, const PhaseStep& ps, const SimIteration& it, const DvsStep& step, SimResult& r);

  void finish(SimResult& r) const {
    if (filter_.active()) {
      const Mat6 R = filter_.noise();
      r.step_noise_t_m = std::sqrt(R.topLeftCorner<3, 3>().trace());
      r.step_noise_r_deg = std::sqrt(R.bottomRightCorner<3, 3>().trace()) * 180 / std::numbers::pi;
    }
    finish_sim(s_, fusion_sum_, control_sum_, cycle_sum_, r);
    r.camera_report = camera_->report(o_.camera);
  }

 private:
  ConstImageView control_image() {
    if (blur_ <= 0) return fused_.view();
    gaussian_blur(fused_.view(), blur_, smooth_, tmp_);
    return smooth_.view();
  }
  Status image_gradients(ConstImageView c) {
    if (f_.grad_ae) return f_.grad_ae->gradients(cube_, gu_, gv_);
    gradients(c, gu_, gv_);
    return ok_status();
  }
  // Reference view at the desired pose (noisy too when noise is on: the reference is a capture).
  Status set_reference();
  // Two more captures at the desired pose: the noise of the law's step (control/noise_floor.hpp).
  Status measure_noise();
  // The twist of this iteration: the phase controller's (REGISTER / TRACK) or the photometric law's
  // (whose failure ends the run with its message as the stop reason).
  Status control(ConstImageView ci, const PhaseStep& ps, DvsStep& step);

  const SimOptions& o_;
  Scenario& s_;
  SimFusion f_;
  Dvs dvs_;
  SimCamera cam_;
  std::unique_ptr<SimCameraPath> camera_;
  std::unique_ptr<PhaseController> phases_;
  Cube cube_;
  Mask valid_, law_valid_, ref_law_valid_, ref_valid_;
  Image fused_, gu_, gv_, smooth_, tmp_, ref_ctrl_, ref_fused_, compensated_;
  std::vector<std::uint8_t> erode_tmp_;
  float blur_;
  Illumination illum_ref_, illum_run_;  // the light of the reference capture and of the run
  Perturbation pert_;                   // --perturb
  bool chromatic_ = false;              // --chromatic: the bands' ratios adapted to the reference's
  ChromaticAdaptation chroma_;
  std::vector<float> optics_tmp_;
  SensorModel sensor_;
  int support_ = 0;
  int dvs_k_ = 0;  // DVS iterations (its damping schedule counts from the hand-over)
  NoiseFloorFilter<6> filter_;
  double dvs_rmse0_ = -1;    // the photometric error at the law's first iteration (--phases dvs)
  int rising_ = 0;           // iterations in a row above twice that
  int floor_ = 0;            // iterations in a row with the noise-floor filter in its steady state
  std::vector<Vec6> steps_;  // applied displacement per iteration (m, rad), for the drift rule
  double fusion_sum_ = 0, control_sum_ = 0, cycle_sum_ = 0;
};

Status SimRun::set_reference() {
  cam_.set_pose(s_.cdMo);
  if (auto got = camera_->acquire(cube_, valid_); !got || !*got)
    return got ? Status(bad_input("sim: the replay holds no frame")) : Status(got.error());
  Fusion& fu = *f_.fusion;
  if (chromatic_) chroma_.set_reference(cube_);
  if (auto st = fu.fit_reference(cube_, &valid_); !st) return st;
  if (auto st = fu.fuse(cube_, fused_); !st) return st;
  // Pixels whose blur + derivative support reaches outside the plane leave the law.
  support_ = filter_support(blur_);
  law_valid_ = valid_;
  erode_mask(law_valid_, support_, erode_tmp_);
  const ConstImageView ci = control_image();
  if (auto gs = image_gradients(ci); !gs) return gs;
  if (auto st = dvs_.set_reference(ci, gu_.view(), gv_.view(), &law_valid_); !st) return st;
  ref_ctrl_ = Image(ci.width, ci.height);
  for (int y = 0; y < ci.height; ++y) std::copy(ci.row(y), ci.row(y) + ci.width, ref_ctrl_.data() + y * ci.width);
  ref_law_valid_ = law_valid_;
  ref_fused_ = fused_;
  ref_valid_ = valid_;
  auto made = make_phases(o_, s_, ci, ref_valid_);
  if (!made) return made.error();
  phases_ = std::move(made.value());
  if (o_.noise_gain != "on" && o_.noise_gain != "off")
    return bad_input("sim: --noise-gain '" + o_.noise_gain + "' (on, off)");
  if (o_.noise_gain == "on" && !camera_->replay())
    if (auto st = measure_noise(); !st) return st;
  cam_.set_pose(s_.cMo_init);
  cam_.set_illumination(illum_run_);
  if (o_.perturb) {  // the run differs from the reference: its light, occluders, defocus
    cam_.set_illumination(pert_.light);
    const BandGains g = band_gains(pert_.light, s_.target.texture.band_info());
    cam_.set_optics([this, lit = g.lit](Cube& c) {
      paint_occluders(c, pert_.occluders, lit);
      defocus(c, pert_.blur_sigma_px, optics_tmp_);
    });
  }
  steps_.reserve(static_cast<std::size_t>(s_.max_iters) + 1);
  return ok_status();
}

Status SimRun::measure_noise() {
  // Two captures (the reference's own noise is common to both; their difference is fresh noise).
  Image img[2], gu[2], gv[2];
  Mask v;
  for (int k = 0; k < 2; ++k) {
    if (auto got = camera_->acquire(cube_, valid_); !got || !*got)
      return got ? Status(bad_input("sim: no noise capture of the reference")) : Status(got.error());
    if (auto st = f_.fusion->fuse(cube_, fused_); !st) return st;
    const ConstImageView ci = control_image();
    img[k] = Image(ci.width, ci.height);
    for (int y = 0; y < ci.height; ++y) std::copy(ci.row(y), ci.row(y) + ci.width, img[k].data() + y * ci.width);
    if (auto gs = image_gradients(img[k].view()); !gs) return gs;
    gu[k] = gu_;
    gv[k] = gv_;
    Mask e = valid_;
    erode_mask(e, support_, erode_tmp_);
    if (k == 0) {
      v = e;
    } else {
      for (std::size_t i = 0; i < v.size(); ++i) v.data()[i] &= e.data()[i];
    }
  }
  auto gn =
      dvs_.gradient_noise({img[0].view(), gu[0].view(), gv[0].view()}, {img[1].view(), gu[1].view(), gv[1].view()}, &v);
  if (!gn) return gn.error();
  filter_.set_noise(gn->step_covariance());
  return ok_status();
}

Status SimRun::control(ConstImageView ci, const PhaseStep& ps, DvsStep& step) {
  if (ps.has_twist) {
    // REGISTER / TRACK: the phase controller's twist; the photometric error is still reported.
    step.velocity = ps.twist;
    step.pixels = law_valid_.count();
    step.sse_255 = photometric_sse_255(ci, ref_ctrl_.view(), &law_valid_, &ref_law_valid_, s_.dvs.border);
    step.rmse = std::sqrt(step.sse_255 / std::max<double>(1.0, static_cast<double>(step.pixels))) / 255.0;
    return ok_status();
  }
  if (dvs_k_ == 0 || ps.switched) filter_.reset();  // a new approach to the goal
  Status st = dvs_.step(ci, gu_.view(), gv_.view(), &law_valid_, dvs_k_, s_.dt, step);
  ++dvs_k_;
  if (st.ok() && filter_.active()) {
    // At the noise floor the law averages the frames (noise_floor.hpp) instead of following each.
    filter_.set_noise_scale(step.noise_scale);
    const Vec6 x = filter_.update(step.delta);
    const Vec6 u = s_.dvs.gain.cwiseProduct(x) * step.gain_boost;
    filter_.applied(u);
    step.velocity = -u / s_.dt;
  }
  if (phases_ && st.ok()) phases_->dvs_done(step.rmse, step.velocity, s_.dt);
  return st;
}

bool SimRun::stop_here(int k, const PhaseStep& ps, const SimIteration& it, const DvsStep& step, SimResult& r) {
  const bool replay = camera_->replay();
  if (ps.lost) {
    r.stop_kind = StopKind::kLost;
    const PhaseConfig& pc = phases_->config();
    r.stop_reason = pc.search_max_deg > 0 ? "lost: the reference was not found (the search turned up to " +
                                                std::to_string(static_cast<int>(pc.search_max_deg)) + " degrees)"
                                          : "lost: the reference was not found (registration refused " +
                                                std::to_string(pc.max_register_failures) + " times)";
    return true;
  }
  // The photometric law alone (no phase controller to fall back on) climbing away from the
  // reference, judged from the images: its error above twice its first for kRise iterations in a row.
  constexpr int kRise = 20;
  if (!phases_ && !replay) {
    if (dvs_rmse0_ < 0) dvs_rmse0_ = step.rmse;
    rising_ = step.rmse > 2 * dvs_rmse0_ ? rising_ + 1 : 0;
    if (rising_ >= kRise) {
      r.stop_kind = StopKind::kDiverged;
      char b[160];
      std::snprintf(b, sizeof b,
                    "diverged: the photometric error above twice its start (%.4f > 2 x %.4f) for %d iterations",
                    step.rmse, dvs_rmse0_, kRise);
      r.stop_reason = b;
      return true;
    }
  }
  // The stopping rules are the photometric law's: they apply in its phase only, and after a hand-over
  // once its damping schedule has switched and kSettle iterations at the low damping have run (from
  // inside the basin the photometric floor is reached within a few iterations, before the weakly
  // observable modes have settled).
  constexpr int kSettle = 5;
  const bool in_dvs = !phases_ || (ps.phase == ServoPhase::kDvs && dvs_k_ > s_.dvs.mu_switch_iteration + kSettle);
  if (ps.switched) steps_.clear();
  // Under noise (the filter active) the noise-floor rule: for kFloorWindow iterations in a row the
  // filter's gain below twice its steady state's, sqrt(q), and the error it estimates is left to
  // command within one frame's noise (a law with small gains is still on its way otherwise).
  int floor_count = -1;
  if (filter_.active()) {
    const double k_floor = 2 * std::sqrt(NoiseFloorFilter<6>::Config{}.process);
    floor_ = ps.has_twist || it.noise_gain > k_floor || filter_.remaining() > 1 ? 0 : floor_ + 1;
    floor_count = floor_;
  }
  if (in_dvs && photometric_stop(s_, replay, it, step.velocity, steps_, floor_count, r)) return true;
  if (k >= s_.max_iters) {
    r.stop_kind = StopKind::kIterationCap;
    r.stop_reason = "iteration cap: " + std::to_string(s_.max_iters) + " iterations";
    return true;
  }
  return false;
}

Result<bool> SimRun::iterate(int k, SimResult& r, const SimProgress& progress) {
  const bool replay = camera_->replay();
  const auto t_cycle = SteadyClock::now();
  SimIteration it;
  it.iteration = k;
  const Pose cdMc = s_.cdMo * cam_.pose().inverse();
  it.t_err = cdMc.translation();
  it.tu_err = theta_u(cdMc.linear()) * (180.0 / std::numbers::pi);
  it.translation_error_m = translation_error(cdMc);
  it.rotation_error_deg = rotation_error_deg(cdMc);
  if (replay) {  // no ground truth on a recording
    it.t_err = it.tu_err = Eigen::Vector3d::Constant(std::nan(""));
    it.translation_error_m = it.rotation_error_deg = std::nan("");
  }
  auto t0 = SteadyClock::now();
  auto got = camera_->acquire(cube_, valid_);
  if (!got) return got.error();
  r.iterations = k;
  if (!*got) {
    r.stop_kind = StopKind::kReplayEnded;
    r.stop_reason = "replay ended";
    if (k == 0) return bad_input("sim: the replay holds only the reference frame");
    return true;
  }
  it.render_ms = ms_since(t0);
  t0 = SteadyClock::now();
  if (chromatic_) chroma_.apply(cube_);
  if (auto st = f_.fusion->fuse(cube_, fused_); !st) return st.error();
  it.fusion_ms = ms_since(t0);
  t0 = SteadyClock::now();
  const ConstImageView ci = control_image();
  if (s_.dvs.interaction != InteractionAt::kDesired)
    if (auto gs = image_gradients(ci); !gs) return gs.error();
  DvsStep step;
  law_valid_ = valid_;
  erode_mask(law_valid_, support_, erode_tmp_);
  PhaseStep ps;
  if (phases_) {
    if (auto pst = phases_->step(ci, &valid_, s_.dt, ps); !pst) return pst.error();
    it.phase = to_string(ps.phase);
    it.switched = ps.switched;
    it.why = ps.why;
    it.zncc = ps.zncc;
  }
  const Status st = control(ci, ps, step);
  it.control_ms = ms_since(t0);
  // The stopping rule looks at the fused image itself, not at its smoothed copy.
  // Photometric compensation: the rule sees the fused image under the law's gain and bias.
  ConstImageView stop_view = fused_.view();
  if (blur_ > 0 && s_.dvs.photometric == Photometric::kNormalised) {
    compensated_ = fused_;
    const auto a = static_cast<float>(step.photometric_gain), b = static_cast<float>(step.photometric_bias);
    for (std::size_t i = 0; i < compensated_.size(); ++i) compensated_.data()[i] = a * compensated_.data()[i] + b;
    stop_view = compensated_.view();
  }
  // A gain and bias field (kLocal): the law's own error on its compensated control image.
  it.sse_255 = blur_ > 0 && s_.dvs.photometric != Photometric::kLocal
                   ? photometric_sse_255(stop_view, ref_fused_.view(), &valid_, &ref_valid_, s_.dvs.border)
                   : step.sse_255;
  it.rmse = step.rmse;
  it.noise_gain = ps.has_twist ? 1.0 : filter_.gain();
  it.pixels = step.pixels;
  it.velocity = step.velocity;
  it.t_s = k * s_.dt;
  r.history.push_back(it);
  if (progress) {
    SimIteration live = it;
    live.fused = &fused_;
    live.reference = &ref_fused_;
    progress(live);
  }
  ++r.phase_iterations[static_cast<int>(ps.has_twist ? ps.phase : ServoPhase::kDvs)];
  if (!st.ok()) {
    r.stop_kind = StopKind::kLawFailed;
    r.stop_reason = "law failed: " + st.error().message;
    return true;
  }
  if (k > 0) {
    fusion_sum_ += it.fusion_ms;
    control_sum_ += it.control_ms;
  }
  if (stop_here(k, ps, it, step, r)) return true;
  cam_.apply_velocity(step.velocity, s_.dt);
  if (k > 0) cycle_sum_ += ms_since(t_cycle);
  return false;
}

}  // namespace

Result<SimResult> run_sim(const SimOptions& o, const SimProgress& progress) {
  if (!valid_law(o.law)) return bad_input("sim: unknown law '" + o.law + "' (visp, paper, esm)");
  if (o.noise_var < 0) return bad_input("sim: --noise-var must be >= 0");
  auto il_ref = parse_illumination(o.illum_ref);
  if (!il_ref) return Error{il_ref.error().kind, "sim: --illum-ref: " + il_ref.error().message};
  auto il_run = parse_illumination(o.illum.empty() ? o.illum_ref : o.illum);
  if (!il_run) return Error{il_run.error().kind, "sim: --illum: " + il_run.error().message};
  auto sensor = parse_sensor(o.sensor);
  if (!sensor) return Error{sensor.error().kind, "sim: --sensor: " + sensor.error().message};
  // The perturbed condition changes the run's light: the law compensates a gain and bias unless told.
  const std::string photometric = !o.photometric.empty() ? o.photometric : o.perturb ? "normalised" : "none";
  if (photometric != "none" && photometric != "normalised" && photometric != "local")
    return bad_input("sim: --photometric '" + photometric + "' (none, normalised, local)");
  if (o.perturb && (!o.illum.empty() || o.noise_var > 0 || o.noise_mean != 0))
    return bad_input("sim: --perturb draws the run's light and noise: no --illum, --noise-mean or --noise-var with it");
  auto sc = make_scenario(o);
  if (!sc) return sc.error();
  if (photometric == "normalised") sc.value().dvs.photometric = Photometric::kNormalised;
  if (photometric == "local") sc.value().dvs.photometric = Photometric::kLocal;
  if (o.photometric_window < 1 || o.photometric_window > 256)
    return bad_input("sim: --photometric-window must be in 1..256 pixels");
  sc.value().dvs.photometric_window = o.photometric_window;
  // Robust weights where the run shows what the reference does not (the perturbed condition's
  // occluders), unless told; by default not for the ViSP law, whose desired-image interaction they
  // cannot use (asked for explicitly, Dvs::configure refuses that pair by name).
  const bool mean_law = sc.value().dvs.interaction != InteractionAt::kDesired;
  sc.value().dvs.robust = o.robust == "on" || (o.robust.empty() && o.perturb.has_value() && mean_law);
  SimRun run(o, sc.value(), il_ref.value(), il_run.value(), sensor.value());
  if (auto st = run.init(); !st) return st.error();
  SimResult r;
  run.describe(r);
  for (int k = 0;; ++k) {
    auto done = run.iterate(k, r, progress);
    if (!done) return done.error();
    if (*done) break;
  }
  run.finish(r);
  return r;
}

std::string sim_json(const SimResult& r) {
  nlohmann::json j;
  j["scenario"] = r.scenario;
  j["fusion"] = r.fusion;
  j["scene"] = r.scene;
  j["seed"] = r.seed;
  if (!r.perturbation.empty()) j["perturbation"] = r.perturbation;
  j["law"] = r.law;
  j["width"] = r.width;
  j["height"] = r.height;
  j["converged"] = r.converged;
  if (r.open_loop) j["open_loop"] = true;  // replay: the error fields are null (no ground truth)
  j["stop_reason"] = r.stop_reason;
  j["stop_rule"] = to_string(r.stop_kind);
  j["iterations"] = r.iterations;
  j["phase_iterations"] = {
      {"register", r.phase_iterations[0]}, {"track", r.phase_iterations[1]}, {"dvs", r.phase_iterations[2]}};
  j["truth_within_tolerance"] = r.outcome.truth_within_tolerance;
  j["settle_iteration"] = r.outcome.settle_iteration ? nlohmann::json(*r.outcome.settle_iteration) : nlohmann::json();
  j["tolerance_m"] = r.tolerance.t_m;
  j["tolerance_deg"] = r.tolerance.r_deg;
  j["jitter_translation_m"] = r.outcome.jitter_t_m;
  j["jitter_rotation_deg"] = r.outcome.jitter_r_deg;
  j["step_noise_translation_m"] = r.step_noise_t_m;
  j["step_noise_rotation_deg"] = r.step_noise_r_deg;
  j["final_translation_error_m"] = r.final_translation_error_m;
  j["final_rotation_error_deg"] = r.final_rotation_error_deg;
  j["final_photometric_rmse"] = r.final_photometric_rmse;
  j["final_sse_255"] = r.history.back().sse_255;
  j["fusion_ms_mean"] = r.fusion_ms_mean;
  j["control_ms_mean"] = r.control_ms_mean;
  j["cycle_ms_mean"] = r.cycle_ms_mean;
  return j.dump(2);
}

std::string sim_csv(const SimResult& r) {
  std::ostringstream o;
  o.precision(9);
  o << "iteration,tx_m,ty_m,tz_m,rx_deg,ry_deg,rz_deg,translation_error_m,rotation_error_deg,sse_255,rmse,"
       "vx,vy,vz,wx,wy,wz,pixels,fusion_ms,control_ms,render_ms,phase,zncc,noise_gain\n";
  for (const auto& it : r.history) {
    o << it.iteration << ',' << it.t_err.x() << ',' << it.t_err.y() << ',' << it.t_err.z() << ',' << it.tu_err.x()
      << ',' << it.tu_err.y() << ',' << it.tu_err.z() << ',' << it.translation_error_m << ',' << it.rotation_error_deg
      << ',' << it.sse_255 << ',' << it.rmse;
    for (int a = 0; a < 6; ++a) o << ',' << it.velocity(a);
    o << ',' << it.pixels << ',' << it.fusion_ms << ',' << it.control_ms << ',' << it.render_ms << ',' << it.phase
      << ',' << it.zncc << ',' << it.noise_gain << '\n';
  }
  return o.str();
}

}  // namespace msvs
