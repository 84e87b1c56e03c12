#include "servo_loop.hpp"

#include <ctime>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include "msvs/control/dock_estimate.hpp"
#include "msvs/fusion/gradient.hpp"

namespace msvs {

namespace {
std::int64_t now_unix_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
}  // namespace

const char* to_string(LoopState s) {
  switch (s) {
    case LoopState::kIdle:
      return "IDLE";
    case LoopState::kReference:
      return "REFERENCE";
    case LoopState::kServoing:
      return "SERVOING";
    case LoopState::kConverged:
      return "CONVERGED";
    case LoopState::kFault:
      return "FAULT";
    case LoopState::kStopped:
      return "STOPPED";
  }
  return "?";
}

const char* stage_name(int s) {
  static const char* const n[] = {"capture", "fusion", "servo", "command", "cycle"};
  return s >= 0 && s < kStageCount ? n[s] : "?";
}

namespace {

double ms_between(std::int64_t a, std::int64_t b) { return static_cast<double>(b - a) * 1e-6; }

}  // namespace

ServoLoop::ServoLoop(const RunConfig& cfg, FrameSource& frames, BaseCommander& base, Fusion& fusion)
    : cfg_(cfg), frames_(frames), base_(base), fusion_(fusion), staged_(cfg), pub_cfg_(cfg) {}

Intrinsics run_intrinsics(const RunConfig& c) {
  const double n = c.camera_size;
  // 0: a 40-degree horizontal field of view, f = (n / 2) / tan(20 deg).
  const double f = c.camera_focal_px > 0 ? c.camera_focal_px : 0.5 * n / std::tan(20.0 * 3.14159265358979 / 180.0);
  return {f, f, (n - 1) / 2.0, (n - 1) / 2.0, c.camera_size, c.camera_size};
}

agilex::EmulatorConfig emulator_config(const RunConfig& c) {
  agilex::EmulatorConfig e;
  e.odometry.scale_v = c.world_odom_scale_v;
  e.odometry.scale_w = c.world_odom_scale_w;
  e.odometry.slip = c.world_odom_slip;
  e.odometry.noise_v = c.world_odom_noise_v_mps;
  e.odometry.noise_w = c.world_odom_noise_w_radps;
  e.odometry.seed = static_cast<std::uint64_t>(c.world_seed) * 2654435761ULL + 17;
  return e;
}

WallWorldConfig wall_world_config(const RunConfig& c) {
  WallWorldConfig w;
  w.scene = c.world_scene;
  w.seed = static_cast<std::uint64_t>(c.world_seed);
  w.texture_size = c.world_texture_size;
  w.wall_distance_m = c.world_wall_distance_m;
  w.wall_width_m = c.world_wall_width_m;
  w.wall_height_m = c.world_wall_height_m;
  w.cam = run_intrinsics(c);
  w.bMc = camera_on_base(c.mount_forward_m, c.mount_lateral_m, c.mount_height_m);
  w.noise = {c.world_noise_mean, c.world_noise_var, static_cast<std::uint64_t>(c.world_seed)};
  if (auto il = parse_illumination(c.world_illum_ref)) w.illum = il.value();  // validated by compose
  return w;
}

void ServoLoop::apply_config() {
  BaseServoConfig b;
  b.bMc = camera_on_base(cfg_.mount_forward_m, cfg_.mount_lateral_m, cfg_.mount_height_m);
  b.mu = cfg_.servo_mu;
  b.gain_v = cfg_.servo_gain_v;
  b.gain_w = cfg_.servo_gain_w;
  if (cfg_.servo_adaptive)
    b.adaptive = AdaptiveGain{cfg_.servo_adaptive_gain_at_zero, cfg_.servo_adaptive_gain_at_infinity,
                              cfg_.servo_adaptive_slope_at_zero};
  b.boost_max = cfg_.servo_boost_max;
  b.limits = {cfg_.servo_v_max, cfg_.servo_w_max, cfg_.servo_a_max, cfg_.servo_alpha_max};
  const BaseCommand last = servo_.last();
  if (auto st = servo_.configure(b); !st) log(0, 0, "param: %s", st.error().message.c_str());
  servo_.reset(last);
  DockingConfig dc;
  dc.v_max = cfg_.servo_dock_v_max;
  dc.w_max = std::min(cfg_.servo_w_max, 0.3);
  dc.back_off_max_m = cfg_.servo_dock_back_off_max_m;
  dc.final_x_m = 0.5 * cfg_.loop_converge_t_m;
  dc.lateral_tolerance_m = 0.7 * cfg_.loop_converge_t_m;
  if (auto st = dock_.configure(dc); !st) log(0, 0, "param: %s", st.error().message.c_str());
  SafetyConfig s;
  s.frame_stale_ns = static_cast<std::int64_t>(cfg_.safety_frame_stale_ms * 1e6);
  s.divergence_cycles = cfg_.safety_divergence_cycles;
  s.divergence_ratio = cfg_.safety_divergence_ratio;
  safety_.configure(s);
  perf_.stage[kStageCapture].budget_ms = cfg_.loop_budget_capture_ms;
  perf_.stage[kStageFusion].budget_ms = cfg_.loop_budget_fusion_ms;
  perf_.stage[kStageServo].budget_ms = cfg_.loop_budget_servo_ms;
  perf_.stage[kStageCommand].budget_ms = cfg_.loop_budget_command_ms;
  perf_.stage[kStageCycle].budget_ms = 1000.0 / cfg_.loop_rate_hz;
}

Status ServoLoop::init() {
  DvsConfig d;
  d.cam = run_intrinsics(cfg_);
  d.border = std::max(cfg_.fusion_border, filter_support(static_cast<float>(cfg_.fusion_blur_sigma)));
  d.interaction = InteractionAt::kMean;
  d.plane = {Eigen::Vector3d(0, 0, 1), cfg_.servo_plane_distance_m};
  // servo.photometric: the loop compensates the control image itself (finish_image), so the
  // tracker, the law and the convergence tests all see the reference's light; the law needs none.
  // (The local field is the 6-DoF law's only: far from the goal the reference's windows do not see
  // what the current's see, and registration and tracking take the image whole.)
  photometric_ = cfg_.servo_photometric == "normalised" ? Photometric::kNormalised : Photometric::kNone;
  if (auto st = dvs_.configure(d); !st) return st;
  PlanarTrackerConfig tc;
  tc.cam = d.cam;
  tc.plane = d.plane;
  tc.bMc = camera_on_base(cfg_.mount_forward_m, cfg_.mount_lateral_m, cfg_.mount_height_m);
  tc.border = d.border;
  if (auto st = tracker_.configure(tc); !st) return st;
  RegistrationConfig rc;
  rc.min_zncc = cfg_.servo_register_min_zncc;
  if (auto st = registrar_.configure(rc, AlignConfig{}); !st) return st;
  registrar_.set_plane(d.cam, d.plane);
  apply_config();
  if (auto st = servo_.configure(servo_.config()); !st) return st;
  if (cfg_.loop_autostart) enter(LoopState::kReference, 0, "autostart");
  return ok_status();
}

void ServoLoop::log(int level, std::int64_t now, const char* fmt, ...) {
  const int want = cfg_.log_level == "error" ? 0 : cfg_.log_level == "warn" ? 1 : cfg_.log_level == "info" ? 2 : 3;
  if (level > want) return;
  LogLine l{};
  l.t_ns = now;
  l.level = level;
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(l.text, sizeof l.text, fmt, ap);
  va_end(ap);
  (void)log_.push(l);
}

void ServoLoop::enter(LoopState s, std::int64_t now, const char* why) {
  if (s == state_) return;
  log(2, now, "state %s -> %s (%s)", to_string(state_), to_string(s), why);
  state_ = s;
  state_since_ = now;
  if (s == LoopState::kReference) ref_count_ = 0;
  if (s == LoopState::kServoing) {
    docking_ = false;
    registered_ = false;
    searching_ = false;
    base_seen_ready_ = false;
    safety_.reset();
    servo_.reset(cmd_);
    iteration_ = 0;
    goals_.clear();
    stalled_ = 0;
    dvs_since_ = 0;
    track_fail_ = 0;
    prev_stamp_ = -1;
    start_ns_ = now;
  }
  if (s != LoopState::kServoing) cmd_ = {};
}

void ServoLoop::fault(std::uint32_t causes, std::int64_t now, const char* what) {
  fault_causes_ = causes;
  std::snprintf(fault_text_.data(), fault_text_.size(), "%s", what);
  log(0, now, "FAULT: %s", what);
  enter(LoopState::kFault, now, what);
}

void ServoLoop::post(Request r) {
  std::lock_guard<std::mutex> l(req_m_);
  if (req_n_ < req_.size()) req_[req_n_++] = r;
}

Status ServoLoop::post_param(const std::string& key, const std::string& value) {
  std::lock_guard<std::mutex> l(req_m_);
  if (auto st = set_param(staged_, key, value, true); !st) return st;
  params_.emplace_back(key, value);
  params_dirty_ = true;
  return ok_status();
}

RunConfig ServoLoop::config_copy() const {
  std::lock_guard<std::mutex> l(status_m_);
  return pub_cfg_;
}

void ServoLoop::apply_requests(std::int64_t now) {
  std::array<Request, 16> reqs{};
  std::size_t n = 0;
  {
    std::unique_lock<std::mutex> l(req_m_, std::try_to_lock);
    if (!l.owns_lock()) return;  // the console holds it for a moment: next cycle
    n = req_n_;
    reqs = req_;
    req_n_ = 0;
    if (params_dirty_) {
      for (const auto& [k, v] : params_) {
        if (auto st = set_param(cfg_, k, v, true); !st)
          log(0, now, "param %s: %s", k.c_str(), st.error().message.c_str());
        else
          log(2, now, "param %s = %s", k.c_str(), v.c_str());
      }
      params_.clear();
      params_dirty_ = false;
      apply_config();
      std::lock_guard<std::mutex> s(status_m_);
      pub_cfg_ = cfg_;
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    switch (reqs[i]) {
      case Request::kStart:
        if (estop_) {
          log(1, now, "start refused: e-stop latched (clear first)");
        } else if (!ref_ready_) {
          log(1, now, "start refused: no reference (ref capture first)");
        } else if (state_ == LoopState::kFault) {
          log(1, now, "start refused: FAULT (clear first)");
        } else {
          enter(LoopState::kServoing, now, "start");
        }
        break;
      case Request::kStop:
        enter(LoopState::kStopped, now, "stop");
        break;
      case Request::kEstop:
        estop_ = true;
        enter(LoopState::kStopped, now, "e-stop");
        break;
      case Request::kRefCapture:
        if (state_ == LoopState::kServoing) {
          log(1, now, "ref capture refused while SERVOING (stop first)");
        } else {
          enter(LoopState::kReference, now, "ref capture");
        }
        break;
      case Request::kClear:
        estop_ = false;
        fault_causes_ = 0;
        fault_text_[0] = 0;
        base_.clear_errors(now);
        if (state_ == LoopState::kFault || state_ == LoopState::kStopped) enter(LoopState::kIdle, now, "clear");
        break;
    }
  }
}

Status ServoLoop::prepare_image(const Cube& cube) {
  if (cube.width() != cfg_.camera_size || cube.height() != cfg_.camera_size)
    return runtime_error("loop: frame is " + std::to_string(cube.width()) + "x" + std::to_string(cube.height()) +
                         ", camera.size is " + std::to_string(cfg_.camera_size));
  if (photometric_ != Photometric::kNone) {
    // Under a changed light the brighter parts may fill the sensor: a pixel clipped at full scale
    // (1 in a calibrated cube) in a third of its bands or more says nothing of the light, so the
    // tracker leaves it out, and the neighbours that the blur and the derivative mix it into.
    saturation_mask(cube, 1.0F, std::max(1, cube.bands() / 3), unsaturated_);
    erode_mask(unsaturated_, filter_support(static_cast<float>(cfg_.fusion_blur_sigma)), erode_tmp_);
  }
  if (auto st = fusion_.fuse(cube, fused_); !st) return st;
  finish_image();
  return ok_status();
}

void ServoLoop::finish_image() {
  if (valid_.width() != fused_.width() || valid_.height() != fused_.height()) {
    valid_ = Mask(fused_.width(), fused_.height(), 1);
  }
  ConstImageView ci = fused_.view();
  const float sigma = static_cast<float>(cfg_.fusion_blur_sigma);
  if (sigma > 0) {
    gaussian_blur(fused_.view(), sigma, smooth_, tmp_);
    ci = smooth_.view();
  }
  compensated_ = false;
  double a = 1, b = 0;
  if (comp_ready_ && comp_.apply(ci, valid_.data(), dvs_.config().border, comp_px_, a, b)) {
    ci = ConstImageView{comp_px_.data(), ci.width, ci.height, ci.width};
    compensated_ = true;
  }
  gradients(ci, gu_, gv_);
}

Status ServoLoop::add_reference_frame(const Cube& cube, std::int64_t now, bool& done) {
  done = false;
  // The reference is the mean of loop.reference_frames fused captures (the robot stands still): its
  // noise would otherwise be a fixed bias of every later comparison. The mean of the fused images,
  // not the fusion of the mean cube: a fusion is not linear (the encoder), and a current frame is a
  // fusion of one noisy cube, whose expectation is the former. A difference between the two is a
  // systematic residual that the alignment turns into a pose bias along its weak (lateral/yaw) mode.
  if (ref_count_ == 0) {
    comp_ready_ = false;  // a new reference is taken as the camera sees it
    if (auto st = fusion_.fit_reference(cube, nullptr); !st) return st;
    ref_fit_cube_ = cube;
  }
  if (auto st = prepare_image(cube); !st) return st;
  if (ref_count_ < 2) {
    noise_img_[ref_count_] = cfg_.fusion_blur_sigma > 0 ? smooth_ : fused_;
    noise_gu_[ref_count_] = gu_;
    noise_gv_[ref_count_] = gv_;
  }
  if (ref_count_ == 0 || ref_acc_.width() != fused_.width() || ref_acc_.height() != fused_.height()) {
    ref_acc_ = fused_;
  } else {
    for (std::size_t i = 0; i < ref_acc_.size(); ++i) ref_acc_.data()[i] += fused_.data()[i];
  }
  if (++ref_count_ < cfg_.loop_reference_frames) return ok_status();
  const float k = 1.0F / static_cast<float>(ref_count_);
  for (std::size_t i = 0; i < ref_acc_.size(); ++i) fused_.data()[i] = ref_acc_.data()[i] * k;
  ref_count_ = 0;
  finish_image();
  if (auto st = use_reference(); !st) return st;
  servo_.set_gradient_noise(Mat6::Zero());
  if (cfg_.loop_reference_frames >= 2) {
    auto gn = dvs_.gradient_noise({noise_img_[0].view(), noise_gu_[0].view(), noise_gv_[0].view()},
                                  {noise_img_[1].view(), noise_gu_[1].view(), noise_gv_[1].view()}, &valid_);
    if (gn) servo_.set_gradient_noise(gn->sigma_g);
  }
  {
    std::lock_guard<std::mutex> l(captured_m_);
    captured_.method = std::string(fusion_.name());
    captured_.fused = fused_;
    captured_.valid = valid_;
    captured_.fit_cube = ref_fit_cube_;
    captured_.pose_known = capture_pose && capture_pose(captured_.x_m, captured_.y_m, captured_.yaw_rad);
    captured_.captured_unix_ns = now_unix_ns();
    captured_pending_ = true;
  }
  done = true;
  log(2, now, "reference captured (%dx%d, %s, mean of %d fused frames)", cube.width(), cube.height(),
      std::string(fusion_.name()).c_str(), cfg_.loop_reference_frames);
  return ok_status();
}

Status ServoLoop::use_reference() {
  const ConstImageView ci = cfg_.fusion_blur_sigma > 0 ? smooth_.view() : fused_.view();
  if (auto st = dvs_.set_reference(ci, gu_.view(), gv_.view(), &valid_); !st) return st;
  if (auto st = tracker_.set_reference(ci); !st) return st;
  if (auto st = registrar_.set_reference(ci, &valid_); !st) return st;
  if (photometric_ != Photometric::kNone) {
    track_light_ = {};
    comp_.configure(photometric_, 16, ci.width, ci.height);
    comp_.set_reference(ci, valid_.data());
    comp_ready_ = true;
  }
  ref_ready_ = true;
  reference_tap_.offer(fused_.view(), state_since_);
  return ok_status();
}

bool ServoLoop::take_captured_reference(StoredReference& out) {
  std::lock_guard<std::mutex> l(captured_m_);
  if (!captured_pending_) return false;
  out = captured_;
  captured_pending_ = false;
  return true;
}

Status ServoLoop::install_reference(const StoredReference& r) {
  if (r.method != fusion_.name())
    return bad_input("it was made with fusion '" + r.method + "', the configuration's is '" +
                     std::string(fusion_.name()) + "'");
  if (r.fused.width() != cfg_.camera_size || r.fused.height() != cfg_.camera_size)
    return bad_input("it is " + std::to_string(r.fused.width()) + "x" + std::to_string(r.fused.height()) +
                     ", camera.size is " + std::to_string(cfg_.camera_size));
  if (!r.fit_cube.empty())
    if (auto st = fusion_.fit_reference(r.fit_cube, nullptr); !st) return st;
  fused_ = r.fused;
  valid_ = r.valid;
  finish_image();
  return use_reference();
}

bool ServoLoop::converged_now() {
  auto need = static_cast<std::size_t>(cfg_.loop_converge_cycles);
  if (docking_) {
    // Docked: in the final phase for three windows, and the tracked pose averaged over
    // them inside the tolerances. Lateral offset and yaw are nearly interchangeable in the image
    // (the weak mode), so under the paper's noise single frames are not enough.
    final_cycles_ = dock_.phase() == DockPhase::kFinal ? final_cycles_ + 1 : 0;
    need *= 3;
    if (final_cycles_ < static_cast<int>(need)) return false;
    if (final_cycles_ > 4 * static_cast<int>(need)) {
      // Four windows at the goal and the average will not settle inside the tolerances: the
      // residual is real, not noise. Another leg from the averaged pose.
      const Eigen::Vector3d mean = goals_.mean(need);
      dock_.reset(PlanarPose{-mean(0), -mean(1), -mean(2)});
      final_cycles_ = 0;
      log(2, prev_stamp_, "docking: not settling at x %.1f mm y %.1f mm yaw %.2f deg: another leg", -1000 * mean(0),
          -1000 * mean(1), -mean(2) * 57.29577951308232);
      return false;
    }
  }
  if (goals_.size() < need) return false;
  if (stalled_ >= 1) {
    if (!cfg_.servo_dock) return true;
    // The reduced law is at its fixed point: align on the tracked pose for the rest.
    TrackResult r;
    if (auto st = fixed_point_alignment(r); !st) {
      // Not converged: the fixed point of the reduced law is not the goal (a lateral offset is
      // traded for yaw), and without the tracked pose nothing says how far it is. The law holds
      // the base at its fixed point; the next frames retry.
      if (track_fail_++ == 0)
        log(1, prev_stamp_, "DVS law at its fixed point, but the alignment failed (%s): retrying",
            st.error().message.c_str());
      return false;
    }
    est_ = r.pose;
    dock_.reset(est_);
    docking_ = true;
    dock_start_m_ = 0;
    track_fail_ = 0;
    stalled_ = 0;
    final_cycles_ = 0;
    goals_.clear();
    log(2, prev_stamp_, "DVS law at its fixed point; docking from tracked x %.1f mm y %.1f mm yaw %.2f deg (%s)",
        1000 * est_.x, 1000 * est_.y, est_.yaw * 57.29577951308232, to_string(dock_.phase()));
    return false;
  }
  // The windowed mean inside the thresholds, and no oscillation through them (mean magnitude).
  const double rad = 3.14159265358979 / 180.0;
  if (!goals_.settled(need, cfg_.loop_converge_t_m, cfg_.loop_converge_r_deg * rad)) return false;
  if (!cfg_.servo_dock) return true;
  // The law's own estimate is a one-step linearisation, right inside its basin and not outside it
  // (from 0.5 m back it can read a goal at once): the planar tracker, aligned from the goal, must
  // confirm it. Unconfirmed: the frame is registered again globally and the base docks from the
  // registered pose whatever its distance (the tracker aligned from the goal is no estimate of a
  // far pose).
  TrackResult r;
  if (fixed_point_alignment(r).ok() && std::hypot(r.pose.x, r.pose.y) <= 3 * cfg_.loop_converge_t_m &&
      std::abs(r.pose.yaw) <= 3 * cfg_.loop_converge_r_deg * rad)
    return true;
  log(1, prev_stamp_, "the law's estimate is at the goal, the tracker does not confirm it: registering again");
  registered_ = false;
  dock_after_register_ = true;
  goals_.clear();
  return false;
}

const Mask* ServoLoop::tracker_mask() const {
  return photometric_ != Photometric::kNone && unsaturated_.width() == fused_.width() ? &unsaturated_ : nullptr;
}

Status ServoLoop::fixed_point_alignment(TrackResult& r) {
  // Under a compensation the tracker also estimates what the per-frame one leaves of the light,
  // on the warped pairs: the moments of a view that differs from the reference's do not give the
  // light exactly, and the lateral/yaw mode the tracker resolves is weak. From the goal's pose the
  // gain and bias first, then the tone curve warm-started (all three at once from that far start
  // may trade the curve for the gain).
  TrackLight light;
  if (photometric_ != Photometric::kNone) {
    light.order = 1;
    if (auto st = tracker_.track(control_image(), gu_.view(), gv_.view(), PlanarPose{}, r, light, tracker_mask()); !st)
      return st;
    light = r.light;
    light.order = 2;
    track_light_ = light;
    const TrackResult affine = r;
    if (tracker_.track(control_image(), gu_.view(), gv_.view(), affine.pose, r, light, tracker_mask()).ok()) {
      track_light_ = r.light;
    } else {
      r = affine;  // (the tone curve ill-posed: the gain and bias alone)
    }
    return ok_status();
  }
  return tracker_.track(control_image(), gu_.view(), gv_.view(), PlanarPose{}, r);
}

ConstImageView ServoLoop::control_image() const {
  if (compensated_) return {comp_px_.data(), fused_.width(), fused_.height(), fused_.width()};
  return cfg_.fusion_blur_sigma > 0 ? smooth_.view() : fused_.view();
}

Status ServoLoop::servo_step(std::int64_t stamp, BaseCommand& out) {
  const double period = 1.0 / cfg_.loop_rate_hz;
  // dt from the frames' exposure stamps: the command holds until the next frame's, which for a loop
  // slower than its rate (slips) is longer than the period. The first step, a non-positive
  // interval or a pause longer than 2 s take the nominal period.
  const std::int64_t last_stamp = prev_stamp_;
  double dt = prev_stamp_ < 0 ? period : static_cast<double>(stamp - prev_stamp_) * 1e-9;
  if (!(dt > 0) || dt > 2.0) dt = period;
  dt = std::max(dt, 0.5 * period);
  prev_stamp_ = stamp;
  const ConstImageView ci = control_image();
  if ((!registered_ || searching_) && search_step(ci, dt, out)) return ok_status();
  if (auto st = dvs_.step(ci, gu_.view(), gv_.view(), &valid_, iteration_, dt, step_); !st) return st;
  if (docking_ && docking_step(ci, stamp, last_stamp, dt, out)) return ok_status();
  return law_step(dt, out);
}

bool ServoLoop::search_step(ConstImageView ci, double dt, BaseCommand& out) {
  const bool first = !registered_;
  const bool found = register_start(ci);
  if (first && !found && cfg_.servo_search_deg > 0 && cfg_.servo_dock && cfg_.servo_register && odom_now_.odom_valid) {
    searching_ = true;
    search_dir_ = 1;
    search_yaw0_ = odom_now_.odom_yaw;
    log(2, prev_stamp_, "searching: turning in place up to %.0f deg each way", cfg_.servo_search_deg);
  }
  if (found) searching_ = false;
  if (!searching_) return false;
  // Left to +search_deg from where the run began, then right to -search_deg; then give up.
  const double turned = (odom_now_.odom_yaw - search_yaw0_) * 57.29577951308232;
  if (search_dir_ > 0 && turned >= cfg_.servo_search_deg) search_dir_ = -1;
  if (search_dir_ < 0 && turned <= -cfg_.servo_search_deg) {
    searching_ = false;
    log(1, prev_stamp_, "the reference was not found within %.0f deg each way: the DVS law starts",
        cfg_.servo_search_deg);
    return false;
  }
  BaseCommand c{0, search_dir_ * cfg_.servo_search_w_radps};
  limit_command(c, cmd_, servo_.config().limits, dt);
  out = c;
  ++iteration_;
  pub_dt_ = dt;
  return true;
}

namespace {
OdomPose odom_pose(const OdomSample& s) { return {s.x, s.y, s.yaw}; }
OdomPose odom_pose(const BaseSnapshot& s) { return {s.odom_x, s.odom_y, s.odom_yaw}; }
}  // namespace

PlanarPose ServoLoop::predict_docking_pose(std::int64_t stamp, std::int64_t last_stamp, double dt,
                                           std::optional<OdomPose>& odom_at_exposure) const {
  // est_ is the pose at the last frame's exposure. Predict it to this frame's exposure with the
  // base's own motion in between (its odometry history: the frames reach the loop a fusion stage
  // late, 0.6 s in the HIL VM). Without a history, the motion between this cycle's and the last
  // cycle's snapshots; without odometry, the measured twist x dt.
  const std::optional<OdomSample> o_last = last_stamp >= 0 ? base_.odometry_at(last_stamp) : std::nullopt;
  const std::optional<OdomSample> o_cur = base_.odometry_at(stamp);
  odom_at_exposure.reset();
  if (o_last && o_cur && odom_now_.odom_valid) {
    odom_at_exposure = odom_pose(*o_cur);
    return advance(est_, odom_pose(*o_last), *odom_at_exposure);
  }
  if (odom_now_.odom_valid && odom_prev_.odom_valid) return advance(est_, odom_pose(odom_prev_), odom_pose(odom_now_));
  return advance_by_twist(est_, base_v_, base_w_, dt);
}

bool ServoLoop::docking_step(ConstImageView ci, std::int64_t stamp, std::int64_t last_stamp, double dt,
                             BaseCommand& out) {
  // The prediction is corrected with the alignment, blended (a complementary filter). Far from the
  // goal (|x| above servo.track_near_m) the alignment is unreliable (the reference view is small in
  // the image, lateral and yaw blur together).
  std::optional<OdomPose> odom_at_exposure;
  PlanarPose pred = predict_docking_pose(stamp, last_stamp, dt, odom_at_exposure);
  // Backing off, the reference view shrinks and drifts in the image: dead reckoning only.
  const bool near = std::abs(pred.x) < cfg_.servo_track_near_m && dock_.phase() != DockPhase::kBackOff;
  // Approaching from farther (a registered far start), the homography tracker follows the small
  // reference view warm-started from the prediction; its pose corrects the dead reckoning.
  if (!near && dock_.phase() == DockPhase::kApproach && cfg_.servo_register) {
    PlanarPose m;
    if (track_far(ci, pred, m)) pred = blend(pred, m, cfg_.servo_track_filter_gain);
  }
  Status ts = tracker_.track(ci, gu_.view(), gv_.view(), pred, tres_, track_light_, tracker_mask());
  if (!ts && track_light_.order == 2) {
    // The tone curve is ill-posed over a narrow range of intensities (most of the view
    // saturated): the gain and bias alone for this frame.
    TrackLight affine = track_light_;
    affine.order = 1;
    affine.quad = 0;
    ts = tracker_.track(ci, gu_.view(), gv_.view(), pred, tres_, affine, tracker_mask());
    tres_.light.order = track_light_.order;
  }
  if (ts && near) track_light_ = tres_.light;
  track_fail_ = !ts && near ? track_fail_ + 1 : 0;
  if (track_fail_ >= 4) {
    // Four frames in a row: the prediction has drifted off the view. The DVS law takes over from
    // here and, at its fixed point again, docking restarts from a fresh alignment.
    log(1, prev_stamp_, "tracking lost near the goal (%s): back to the DVS law", ts.error().message.c_str());
    docking_ = false;
    track_fail_ = 0;
    dvs_since_ = iteration_;
    goals_.clear();
    stalled_ = 0;
    return false;
  }
  // Standing at the goal (final phase) the base only turns: average longer.
  // (A failed alignment: dead reckoning for this frame.)
  const double k = !(ts && near)                        ? 0.0
                   : dock_.phase() == DockPhase::kFinal ? cfg_.servo_track_filter_gain / 10
                                                        : cfg_.servo_track_filter_gain;
  est_ = blend(pred, tres_.pose, k);
  // The command is for now: the base's motion since the exposure on top of the estimate.
  const PlanarPose now_pose = odom_at_exposure ? advance(est_, *odom_at_exposure, odom_pose(odom_now_)) : est_;
  const DockPhase before = dock_.phase();
  BaseCommand c = dock_.step(now_pose, dt);
  if (dock_.phase() != before)
    log(2, prev_stamp_, "docking: %s -> %s at x %.1f mm y %.1f mm yaw %.2f deg", to_string(before),
        to_string(dock_.phase()), 1000 * now_pose.x, 1000 * now_pose.y, now_pose.yaw * 57.29577951308232);
  limit_command(c, cmd_, servo_.config().limits, dt);
  out = c;
  ++iteration_;
  pub_dt_ = dt;
  bstep_.goal = Eigen::Vector3d(-est_.x, -est_.y, -est_.yaw);  // reported as the goal (small angles)
  goals_.push(bstep_.goal);
  return true;
}

Status ServoLoop::law_step(double dt, BaseCommand& out) {
  if (auto st = servo_.step(step_, dt, bstep_); !st) return st;
  ++iteration_;
  goals_.push(bstep_.goal);
  out = bstep_.command;
  // Stalled: the law's commands over the convergence window (control/convergence.hpp).
  stall_.push(out);
  const auto win = std::min<std::size_t>(static_cast<std::size_t>(cfg_.loop_converge_cycles), stall_.capacity());
  if (static_cast<std::size_t>(iteration_ - dvs_since_) >= win)
    stalled_ = stall_.still(win, cfg_.loop_stall_v_mps, cfg_.loop_stall_w_radps) ? stalled_ + 1 : 0;
  pub_dt_ = dt;
  return ok_status();
}

bool ServoLoop::track_far(ConstImageView ci, const PlanarPose& pred, PlanarPose& meas) {
  const Intrinsics& cam = dvs_.config().cam;
  const PlaneDepth& plane = dvs_.config().plane;
  const Pose& bMc = tracker_.config().bMc;
  HomographyAligner& al = registrar_.aligner();
  if (!al.set_current(ci, &valid_).ok()) return false;
  AlignResult r;
  if (!al.align(homography_from_pose(camera_pose(pred, bMc), cam, plane), al.levels() - 1, r).ok() || !r.ok ||
      r.zncc < cfg_.servo_register_min_zncc ||
      plane_inconsistency(r.H, cam, plane) > RegistrationConfig{}.max_plane_inconsistency)
    return false;
  auto p = pose_from_homography(r.H, cam, plane);
  if (!p) return false;
  meas = planar_pose(p.value(), bMc);
  return true;
}

bool ServoLoop::register_start(ConstImageView ci) {
  const bool first = !registered_;
  registered_ = true;
  if (!cfg_.servo_register || !cfg_.servo_dock) return true;
  if (auto st = registrar_.register_image(ci, &valid_, reg_res_); !st || !reg_res_.accepted) {
    if (first)
      log(1, prev_stamp_, "registration refused (best ZNCC %.3f of %d hypotheses)", reg_res_.best.zncc,
          reg_res_.hypotheses);
    return false;
  }
  auto cMcd = pose_from_homography(reg_res_.best.H, dvs_.config().cam, dvs_.config().plane);
  if (!cMcd) return false;
  // The base in the goal's base frame (the same mount at both poses).
  const PlanarPose p = planar_pose(cMcd.value(), tracker_.config().bMc);
  // A pose that puts the camera at or past the plane, or turned away from it by more than 75
  // degrees, cannot be where the camera saw it from: a false match (seen while searching under a
  // drifting odometry), refused.
  if (p.x > cfg_.servo_plane_distance_m - 0.1 || std::abs(p.yaw) > 75 * M_PI / 180) {
    log(1, prev_stamp_, "registration refused: its pose x %.1f mm y %.1f mm yaw %.2f deg is not in front of the plane",
        1000 * p.x, 1000 * p.y, p.yaw * 57.29577951308232);
    return false;
  }
  // After a search the base has turned away from its start: dock on the registered pose whatever it is.
  // Far is judged on the distance along the goal's axis, which the registration's scale measures
  // well; the split of an image offset into lateral offset and yaw is weakly observable from afar
  // (at 1.5 m a 0.3 m offset and 12 degrees of yaw look alike), so it is not trusted for the choice.
  const bool far = searching_ || dock_after_register_ || std::abs(p.x) > cfg_.servo_register_dock_m;
  dock_after_register_ = false;
  log(2, prev_stamp_, "registered the start: x %.1f mm y %.1f mm yaw %.2f deg (ZNCC %.3f)%s", 1000 * p.x, 1000 * p.y,
      p.yaw * 57.29577951308232, reg_res_.best.zncc, far ? ": docking at once" : "");
  if (!far) return true;
  est_ = p;
  dock_.reset(est_);
  docking_ = true;
  dock_start_m_ = std::hypot(p.x, p.y);
  track_fail_ = 0;
  stalled_ = 0;
  final_cycles_ = 0;
  goals_.clear();
  return true;
}

void ServoLoop::time_stage(int s, double ms) {
  StagePerf& p = perf_.stage[static_cast<std::size_t>(s)];
  p.last_ms = ms;
  p.max_ms = std::max(p.max_ms, ms);
  p.sum_ms += ms;
  ++p.count;
  if (p.budget_ms > 0 && ms > p.budget_ms) ++p.overruns;
}

std::optional<FrameRef> ServoLoop::capture(std::int64_t t0, BaseSnapshot& base) {
  // The newest good frame (hand-over only: the camera thread demosaicked it).
  std::optional<FrameRef> fr = frames_.take_fresh();
  // A frame exposed before the reference capture or the run began shows the world as it was
  // before the operator's request (the robot may have been moved since): not fresh for this state.
  if (fr && (state_ == LoopState::kReference || state_ == LoopState::kServoing) && fr->stamp_ns < state_since_)
    fr.reset();
  if (fr) {
    last_good_frame_ = fr->stamp_ns;
    frame_seq_ = fr->sequence;
    frameless_ = 0;
  } else {
    ++perf_.no_frame;
    ++frameless_;
  }
  base = base_.snapshot(t0);
  base_v_ = base.v_measured;
  base_w_ = base.w_measured;
  odom_prev_ = odom_now_;
  odom_now_ = base;
  return fr;
}

bool ServoLoop::waiting_for_base(const BaseSnapshot& base, std::int64_t t0) const {
  // A run may start while the base is still enabling its CAN mode: zero command, no law, for up to
  // safety.base_ready_timeout_ms, then base-not-ready is a fault like any other. Only a base that
  // has not been READY in this run yet: one that drops out later is a fault at once.
  return state_ == LoopState::kServoing && !base.ready && !base_seen_ready_ &&
         t0 - std::min(t0, state_since_) < static_cast<std::int64_t>(cfg_.safety_base_ready_timeout_ms * 1e6);
}

Status ServoLoop::fuse_stage(const std::optional<FrameRef>& fr, std::int64_t t1, const Clock& clock, bool waiting_base,
                             bool& have_image) {
  have_image = false;
  if (fr && state_ == LoopState::kReference) {
    bool done = false;
    if (auto st = add_reference_frame(*fr->cube, t1, done); !st) return st;
    if (done) {
      if (on_reference_captured) on_reference_captured();
      // Entered now, after the hook: frames exposed before this instant show the world before it.
      enter(cfg_.loop_autostart ? LoopState::kServoing : LoopState::kIdle, clock.now_ns(), "reference ready");
    }
  } else if (fr && state_ == LoopState::kServoing && !waiting_base) {
    if (auto st = prepare_image(*fr->cube); !st) return st;
    have_image = true;
  }
  return ok_status();
}

std::uint32_t ServoLoop::supervise(std::int64_t t0, std::int64_t t2, const BaseSnapshot& base, bool have_image,
                                   bool waiting_now) {
  SafetyInputs in;
  in.now_ns = t0;  // staleness as of the hand-over (a slow fusion stage does not age the frame)
  // Staleness counts from the newest good frame, or from entering the state (a camera gets the
  // stale timeout to deliver its first frame).
  in.last_good_frame_ns = std::max(last_good_frame_, state_since_);
  in.base_ready = base.ready;
  in.servoing = state_ == LoopState::kServoing;
  in.rmse = step_.rmse;
  // While docking the photometric error rises by design (the base backs off): divergence is judged
  // on the tracked pose instead (farther from the goal than the manoeuvre ever goes).
  in.rmse_valid = have_image && !docking_;
  in.estop = estop_;
  std::uint32_t causes = safety_.check(in);
  // While docking: farther than the manoeuvre ever goes (its back-off, or where a registered start began).
  if (docking_ && std::hypot(est_.x, est_.y) > 1.5 * std::max(cfg_.servo_dock_back_off_max_m, dock_start_m_) + 0.1)
    causes |= kSafetyDivergence;
  if (state_ == LoopState::kReference) causes &= kSafetyFrameStale;  // the base need not be ready
  if (waiting_now) causes &= ~static_cast<std::uint32_t>(kSafetyBaseNotReady);
  if ((state_ == LoopState::kServoing || state_ == LoopState::kReference) && (causes & ~kSafetyEstop) != 0) {
    char what[120];
    std::snprintf(what, sizeof what, "%s (base %s%s)", safety_cause_names(causes).c_str(), base.state,
                  base.faults != 0 ? ", faults" : "");
    fault(causes, t2, what);
  }
  if (state_ == LoopState::kServoing && converged_now()) {
    log(2, t2, "converged after %d iterations (%s): estimated residual x %.1f mm, y %.1f mm, yaw %.2f deg", iteration_,
        docking_        ? "docked"
        : stalled_ >= 1 ? "the law's fixed point"
                        : "estimate below the thresholds",
        1000.0 * bstep_.goal(0), 1000.0 * bstep_.goal(1), bstep_.goal(2) * 57.29577951308232);
    enter(LoopState::kConverged, t2, "converged");
  }
  return causes;
}

void ServoLoop::cycle(const Clock& clock) {
  const std::int64_t t0 = clock.now_ns();
  if (state_since_ <= 0) state_since_ = t0;  // entered at init, before the clock ran
  apply_requests(t0);

  // Capture: the frame and the base's snapshot.
  BaseSnapshot base;
  const std::optional<FrameRef> fr = capture(t0, base);
  const std::int64_t t1 = clock.now_ns();
  time_stage(kStageCapture, ms_between(t0, t1));
  if (state_ == LoopState::kServoing && base.ready) base_seen_ready_ = true;

  // Fusion (and the reference when asked).
  bool have_image = false;
  const Status stage_st = fuse_stage(fr, t1, clock, waiting_for_base(base, t0), have_image);
  const std::int64_t t2 = clock.now_ns();
  if (have_image || state_ == LoopState::kReference) time_stage(kStageFusion, ms_between(t1, t2));

  // Servo: law, adaptive gain, safety, convergence (the state may have changed above).
  const bool waiting_now = waiting_for_base(base, t0);
  BaseCommand cmd{};
  if (!stage_st) {
    fault(kSafetyStageError, t2, stage_st.error().message.c_str());
  } else if (state_ == LoopState::kServoing && !waiting_now) {
    if (have_image) {
      if (auto st = servo_step(fr->stamp_ns, cmd); !st) fault(kSafetyNonFinite, t2, st.error().message.c_str());
      ++perf_.frames_used;
    } else {
      // No fresh frame: hold the last command for one cycle, then zero (staleness faults later).
      cmd = frameless_ <= 1 ? cmd_ : BaseCommand{};
    }
  }
  const std::uint32_t causes = supervise(t0, t2, base, have_image, waiting_now);
  if (state_ != LoopState::kServoing) cmd = {};
  if (sanitize(cmd, servo_.config().limits)) fault(kSafetyNonFinite, t2, "non-finite command");
  cmd_ = cmd;
  const std::int64_t t3 = clock.now_ns();
  time_stage(kStageServo, ms_between(t2, t3));

  // Command: hand the twist to the CAN thread (it sends 0x111 at 50 Hz).
  base_.allow_teleop(state_ == LoopState::kIdle && !estop_, t3);
  base_.command(cmd_.v, cmd_.w, t3);
  const std::int64_t t4 = clock.now_ns();
  time_stage(kStageCommand, ms_between(t3, t4));
  time_stage(kStageCycle, ms_between(t0, t4));
  ++perf_.cycles;
  publish(t0, t4, base, causes, have_image);
}

void ServoLoop::publish(std::int64_t t0, std::int64_t t4, const BaseSnapshot& base, std::uint32_t causes,
                        bool have_image) {
  TelemetryRow row{};
  row.t_ns = t0;
  row.cycle = perf_.cycles;
  row.state = static_cast<int>(state_);
  row.iteration = iteration_;
  row.rmse = step_.rmse;
  row.gx = bstep_.goal(0);
  row.gy = bstep_.goal(1);
  row.gyaw = bstep_.goal(2);
  row.v = cmd_.v;
  row.w = cmd_.w;
  row.boost = bstep_.boost;
  row.dt = pub_dt_;
  for (int s = 0; s < kStageCount; ++s) row.ms[s] = perf_.stage[static_cast<std::size_t>(s)].last_ms;
  row.safety = causes;
  row.v_sent = base.v_sent;
  row.w_sent = base.w_sent;
  row.v_measured = base.v_measured;
  row.w_measured = base.w_measured;
  row.odom_valid = base.odom_valid;
  row.odom_x = base.odom_x;
  row.odom_y = base.odom_y;
  row.odom_yaw = base.odom_yaw;
  row.slips = perf_.slips;
  row.frame_sequence = frame_seq_;
  std::snprintf(row.phase, sizeof row.phase, "%s", docking_ ? to_string(dock_.phase()) : "");
  (void)telemetry_.push(row);
  if (have_image) fused_tap_.offer(fused_.view(), t0);

  std::unique_lock<std::mutex> l(status_m_, std::try_to_lock);
  if (!l.owns_lock()) return;
  LoopStatus& s = pub_status_;
  s.state = state_;
  s.reference_ready = ref_ready_;
  s.estop = estop_;
  s.cycle = perf_.cycles;
  s.iteration = iteration_;
  s.rmse = step_.rmse;
  s.goal = bstep_.goal;
  s.command = cmd_;
  s.boost = bstep_.boost;
  s.dt = pub_dt_;
  s.safety = causes;
  s.fault = fault_causes_;
  s.base = base;
  s.frame_sequence = frame_seq_;
  s.frame_age_ns = last_good_frame_ < 0 ? -1 : t4 - last_good_frame_;
  s.docking = docking_;
  s.teleop_allowed = state_ == LoopState::kIdle && !estop_;
  s.dock_phase = docking_ ? to_string(dock_.phase()) : "";
  std::memcpy(s.fault_text, fault_text_.data(), sizeof s.fault_text);
  pub_perf_ = perf_;
}

void ServoLoop::read_status(LoopStatus& s, LoopPerf& p) const {
  std::lock_guard<std::mutex> l(status_m_);
  s = pub_status_;
  p = pub_perf_;
}

RateStats run_fixed_rate(ServoLoop& loop, const Clock& clock, Sleeper& sleeper, double rate_hz, std::int64_t max_cycles,
                         const std::atomic<bool>& stop, const std::function<bool()>& done) {
  RateStats st;
  const auto period = static_cast<std::int64_t>(1e9 / rate_hz);
  std::int64_t next = clock.now_ns();
  while (!stop.load(std::memory_order_relaxed)) {
    loop.cycle(clock);
    ++st.cycles;
    if (max_cycles > 0 && static_cast<std::int64_t>(st.cycles) >= max_cycles) break;
    if (done && done()) break;
    next += period;
    const std::int64_t now = clock.now_ns();
    if (now > next) {
      // Missed one or more deadlines: skip to the next one ahead instead of bursting to catch up.
      const std::int64_t missed = (now - next) / period + 1;
      next += missed * period;
      st.slips += static_cast<std::uint64_t>(missed);
      loop.count_slips(static_cast<std::uint64_t>(missed));
    }
    sleeper.sleep_until(next);
  }
  return st;
}

}  // namespace msvs
