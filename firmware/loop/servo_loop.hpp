// The servo loop: one cycle = capture -> fusion -> servo (DVS + base law + adaptive gain) -> command,
// with the state machine, the safety supervisor and per-stage timing. It sees interfaces only (a
// frame source, a base commander, a fusion stage, a clock); the composition (firmware/compose/compose.cpp)
// builds them from the config and owns the threads. No heap allocation per cycle once warmed up
// (tests/component/test_servo_loop.cpp counts operator new over many cycles).
//
// States (transitions are logged):
//   IDLE --ref capture--> REFERENCE --reference fused--> IDLE (or SERVOING with loop.autostart)
//   IDLE | CONVERGED | STOPPED --start (reference ready)--> SERVOING --estimate held small--> CONVERGED
//   any --stop--> STOPPED;  any --estop--> STOPPED (latched until clear)
//   REFERENCE | SERVOING --safety cause--> FAULT --clear (causes gone)--> IDLE
// Every state but SERVOING commands zero; SERVOING commands the sanitised law output.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "config.hpp"
#include "image_tap.hpp"
#include "msvs/control/base_servo.hpp"
#include "msvs/control/convergence.hpp"
#include "msvs/control/dock_estimate.hpp"
#include "msvs/control/docking.hpp"
#include "msvs/control/dvs.hpp"
#include "msvs/control/planar_tracker.hpp"
#include "msvs/control/registration.hpp"
#include "msvs/control/safety.hpp"
#include "msvs/drivers/scout_emulator.hpp"
#include "msvs/drivers/wall_world.hpp"
#include "msvs/fusion/fusion.hpp"
#include "msvs/hal/camera_model.hpp"
#include "msvs/hal/can.hpp"
#include "msvs/hal/cube.hpp"
#include "odom_history.hpp"
#include "reference_store.hpp"
#include "spsc_ring.hpp"

namespace msvs {

// Camera intrinsics of a run (camera.size, camera.focal_px).
Intrinsics run_intrinsics(const RunConfig& c);
// The simulated wall world of a config ([world], [mount], the camera): the same for the in-process
// simulation (msvs run) and the emulated base's camera (msvs-scout-emu).
WallWorldConfig wall_world_config(const RunConfig& c);
// The emulated base of the simulated hardware (its odometry errors from [world]).
agilex::EmulatorConfig emulator_config(const RunConfig& c);

enum class LoopState { kIdle, kReference, kServoing, kConverged, kFault, kStopped };
const char* to_string(LoopState s);

struct FrameRef {
  const Cube* cube = nullptr;  // valid until the next take_fresh()
  std::int64_t stamp_ns = 0;   // exposure time stamp (monotonic)
  std::uint64_t sequence = 0;
};

// The newest good frame not yet taken; nullopt is "no fresh frame" (bad frames never come out).
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual std::optional<FrameRef> take_fresh() = 0;
};

struct BaseSnapshot {
  bool ready = false;
  const char* state = "unknown";
  std::uint32_t faults = 0;
  double v_measured = 0, w_measured = 0;
  double v_sent = 0, w_sent = 0;
  // Dead reckoning from the base's own motion feedback, integrated at its rate (50 Hz on the
  // SCOUT MINI), in an arbitrary start frame: the loop uses differences between cycles.
  bool odom_valid = false;
  double odom_x = 0, odom_y = 0, odom_yaw = 0;
};

// The base as the loop sees it (thread-safe in the composition: the CAN thread owns the driver).
class BaseCommander {
 public:
  virtual ~BaseCommander() = default;
  virtual void command(double v_mps, double w_radps, std::int64_t now_ns) = 0;
  [[nodiscard]] virtual BaseSnapshot snapshot(std::int64_t now_ns) const = 0;
  virtual void clear_errors(std::int64_t now_ns) = 0;
  // Teleoperation (the ROS 2 bridge's /cmd_vel, docs/ros2-bridge.md) reaches the base only while the
  // loop allows it: it says so every cycle (IDLE, no e-stop). Default: no teleoperation.
  virtual void allow_teleop(bool allowed, std::int64_t now_ns) {
    (void)allowed;
    (void)now_ns;
  }
  // The dead-reckoned pose (the snapshot's odometry frame) at a past time, monotonic ns; nullopt
  // when the base keeps no history or t is outside it. The loop refers a pose measured on a frame to
  // the frame's exposure time with it (odom_history.hpp).
  [[nodiscard]] virtual std::optional<OdomSample> odometry_at(std::int64_t t_ns) const {
    (void)t_ns;
    return std::nullopt;
  }
};

enum Stage : int { kStageCapture = 0, kStageFusion, kStageServo, kStageCommand, kStageCycle, kStageCount };
const char* stage_name(int s);

struct StagePerf {
  double last_ms = 0, max_ms = 0, sum_ms = 0;
  std::uint64_t count = 0, overruns = 0;
  double budget_ms = 0;
};

struct LoopPerf {
  std::array<StagePerf, kStageCount> stage{};
  std::uint64_t cycles = 0;
  std::uint64_t slips = 0;     // periods missed (skipped, not burst)
  std::uint64_t no_frame = 0;  // cycles without a fresh frame
  std::uint64_t frames_used = 0;
};

// What the console and telemetry see (copied out under a mutex the loop only try-locks).
struct LoopStatus {
  LoopState state = LoopState::kIdle;
  bool reference_ready = false;
  bool estop = false;
  std::uint64_t cycle = 0;
  int iteration = 0;  // control iterations of the current run
  double rmse = 0;
  Eigen::Vector3d goal = Eigen::Vector3d::Zero();  // estimated goal in the base frame (x, y m, yaw rad)
  BaseCommand command{};
  double boost = 1;
  double dt = 0;
  std::uint32_t safety = 0;  // active causes
  std::uint32_t fault = 0;   // causes that put the loop in FAULT
  BaseSnapshot base{};
  std::uint64_t frame_sequence = 0;
  std::int64_t frame_age_ns = -1;
  bool docking = false;
  bool teleop_allowed = false;  // IDLE without e-stop: the bridge's /cmd_vel reaches the base
  const char* dock_phase = "";
  char fault_text[120] = {};
};

struct TelemetryRow {
  std::int64_t t_ns;
  std::uint64_t cycle;
  int state;
  int iteration;
  double rmse, gx, gy, gyaw, v, w, boost, dt;
  double ms[kStageCount];
  std::uint32_t safety;
  // The base as the cycle saw it, and the loop's counters (MCAP / live telemetry).
  double v_sent, w_sent, v_measured, w_measured;
  bool odom_valid;
  double odom_x, odom_y, odom_yaw;
  std::uint64_t slips, frame_sequence;
  char phase[16];  // the docking phase ("" when not docking)
};

struct LogLine {
  std::int64_t t_ns;
  int level;  // 0 error, 1 warn, 2 info, 3 debug
  char text[160];
};

enum class Request : int { kStart, kStop, kEstop, kRefCapture, kClear };

class ServoLoop {
 public:
  ServoLoop(const RunConfig& cfg, FrameSource& frames, BaseCommander& base, Fusion& fusion);
  // Configures the law and safety from the config; no allocation happens after the first frames.
  Status init();
  // One period. `now_ns` is the cycle's start (its deadline); stage times come from `clock`.
  void cycle(const Clock& clock);
  // Operator requests (any thread; applied at the start of the next cycle, in order).
  void post(Request r);
  // A live parameter change (validated now against a copy; applied between cycles).
  Status post_param(const std::string& key, const std::string& value);
  // The slip counter lives here so the console shows it with the stage timings.
  void count_slips(std::uint64_t n) { perf_.slips += n; }

  [[nodiscard]] LoopState state() const { return state_; }
  [[nodiscard]] const LoopPerf& perf() const { return perf_; }
  // Copies of the status and perf, safe from any thread.
  void read_status(LoopStatus& s, LoopPerf& p) const;
  [[nodiscard]] RunConfig config_copy() const;
  // Called (loop thread) right after the reference was captured; the simulation moves the base.
  std::function<void()> on_reference_captured;
  // The reference as captured, for the operator thread to persist (reference.path): true once per
  // capture (the loop never writes files itself: an fsync must not stall a cycle).
  bool take_captured_reference(StoredReference& out);
  // Installs a reference loaded at start-up (before the loop runs): the fusion is fitted on its
  // capture, the law, tracker and registration get its image. Refused when the method or the size
  // differs from the configuration's.
  Status install_reference(const StoredReference& r);
  // Where the base stood at the capture (simulation and robots with odometry fill it; optional).
  std::function<bool(double& x, double& y, double& yaw)> capture_pose;

  SpscRing<LogLine, 256>& log_ring() { return log_; }
  SpscRing<TelemetryRow, 1024>& telemetry_ring() { return telemetry_; }
  // The fused image of each servoing frame and the reference, decimated, for telemetry (off until
  // configured: telemetry.image_decimate).
  ImageTap& fused_tap() { return fused_tap_; }
  ImageTap& reference_tap() { return reference_tap_; }

 private:
  void apply_requests(std::int64_t now);
  void enter(LoopState s, std::int64_t now, const char* why);
  void fault(std::uint32_t causes, std::int64_t now, const char* what);
  Status prepare_image(const Cube& cube);
  void finish_image();  // blur and gradients of fused_
  Status add_reference_frame(const Cube& cube, std::int64_t now, bool& done);
  Status use_reference();  // fused_ and valid_ hold the reference: set it in the law, tracker, registration
  Status servo_step(std::int64_t stamp, BaseCommand& out);
  // The start not registered yet, or the search for it: true when this frame's command is a search turn.
  bool search_step(ConstImageView ci, double dt, BaseCommand& out);
  // Docking on the tracked pose: false when tracking was lost near the goal (the law takes over).
  bool docking_step(ConstImageView ci, std::int64_t stamp, std::int64_t last_stamp, double dt, BaseCommand& out);
  // The pose at this frame's exposure predicted from the last estimate; the odometry at the exposure
  // when the base keeps a history.
  PlanarPose predict_docking_pose(std::int64_t stamp, std::int64_t last_stamp, double dt,
                                  std::optional<OdomPose>& odom_at_exposure) const;
  // The reduced DVS law, and the stall test on its commands.
  Status law_step(double dt, BaseCommand& out);
  [[nodiscard]] ConstImageView control_image() const;
  [[nodiscard]] const Mask* tracker_mask() const;
  Status fixed_point_alignment(TrackResult& r);
  // The cycle's stages: the fresh frame and the base's snapshot; the fusion (or the reference);
  // safety and convergence (returns the active causes); the telemetry row and the status copy.
  std::optional<FrameRef> capture(std::int64_t t0, BaseSnapshot& base);
  [[nodiscard]] bool waiting_for_base(const BaseSnapshot& base, std::int64_t t0) const;
  Status fuse_stage(const std::optional<FrameRef>& fr, std::int64_t t1, const Clock& clock, bool waiting_base,
                    bool& have_image);
  std::uint32_t supervise(std::int64_t t0, std::int64_t t2, const BaseSnapshot& base, bool have_image,
                          bool waiting_now);
  void publish(std::int64_t t0, std::int64_t t4, const BaseSnapshot& base, std::uint32_t causes, bool have_image);
  // the blurred fused image, or the fused one
  // The first servoing frame (and each frame of a search): registers it and, when the base is far
  // from the goal, starts docking. False when the registration was refused.
  bool register_start(ConstImageView ci);
  // Far from the goal while approaching: the homography tracker from the predicted pose.
  bool track_far(ConstImageView ci, const PlanarPose& pred, PlanarPose& meas);
  bool converged_now();
  void apply_config();
  void log(int level, std::int64_t now, const char* fmt, ...) __attribute__((format(printf, 4, 5)));
  void time_stage(int s, double ms);

  RunConfig cfg_;
  FrameSource& frames_;
  BaseCommander& base_;
  Fusion& fusion_;
  Dvs dvs_;
  BaseServo servo_;
  SafetyMonitor safety_;
  PlanarTracker tracker_;
  DockingLaw dock_;
  // Global registration of the first servoing frame (control/registration.hpp): a start far from
  // the goal goes straight to docking on the registered pose (servo.register).
  GlobalRegistrar registrar_;
  RegistrationResult reg_res_;
  bool registered_ = false;  // tried in this run
  // Searching: the start was not registered; the base turns in place (left up to servo.search_deg,
  // then right), registering every frame.
  bool searching_ = false;
  double dock_start_m_ = 0;  // distance of a registered start (the divergence guard allows it)
  double search_dir_ = 1, search_yaw0_ = 0;
  bool docking_ = false;
  PlanarPose est_{};
  double base_v_ = 0, base_w_ = 0;  // measured by the base (the docking prediction without odometry)
  BaseSnapshot odom_prev_{}, odom_now_{};
  int final_cycles_ = 0;
  bool base_seen_ready_ = false;  // measured by the base (odometry for the docking prediction)
  TrackResult tres_{};
  Image ref_acc_;      // sum of the fused reference captures
  Cube ref_fit_cube_;  // the capture the fusion was fitted on
  std::mutex captured_m_;
  StoredReference captured_;
  bool captured_pending_ = false;
  int ref_count_ = 0;
  bool dock_after_register_ = false;  // a convergence the tracker did not confirm: dock from the registration
  // The first two captures of the reference (control image and gradients): their noise, measured
  // against the reference, sets the reduced law's noise floor (BaseServo::set_gradient_noise).
  Image noise_img_[2], noise_gu_[2], noise_gv_[2];
  DvsStep step_{};
  BaseServoStep bstep_{};

  LoopState state_ = LoopState::kIdle;
  bool ref_ready_ = false, estop_ = false;
  int iteration_ = 0;
  std::int64_t last_good_frame_ = -1, prev_stamp_ = -1, start_ns_ = -1;
  std::uint64_t frame_seq_ = 0;
  int frameless_ = 0;
  int stalled_ = 0;
  int dvs_since_ = 0;   // iteration at which the DVS law (re)started (the stall window starts there)
  int track_fail_ = 0;  // consecutive tracker failures near the goal while docking
  std::int64_t state_since_ = 0;
  BaseCommand cmd_{};
  std::uint32_t fault_causes_ = 0;
  std::array<char, 120> fault_text_{};

  // Images, sized on the first frame and reused.
  Image fused_, smooth_, tmp_, gu_, gv_;
  Mask valid_;
  std::vector<std::uint8_t> erode_tmp_;
  GoalWindow goals_;     // the estimated goal of each iteration (convergence test)
  StallDetector stall_;  // the law's commands (stall test)

  LoopPerf perf_{};
  mutable std::mutex status_m_;
  LoopStatus pub_status_{};
  LoopPerf pub_perf_{};

  std::mutex req_m_;
  std::array<Request, 16> req_{};
  std::size_t req_n_ = 0;
  std::vector<std::pair<std::string, std::string>> params_;  // pending live changes
  RunConfig staged_;                                         // config with pending changes (validation)
  RunConfig pub_cfg_;                                        // the config in force, for the console
  double pub_dt_ = 0;
  bool params_dirty_ = false;

  SpscRing<LogLine, 256> log_;
  SpscRing<TelemetryRow, 1024> telemetry_;
  // servo.photometric: the control image mapped onto the reference's light (finish_image).
  Photometric photometric_ = Photometric::kNone;
  PhotometricCompensator comp_;
  TrackLight track_light_;  // the tracker's estimate of the light left, warm-starting the next frame
  Mask unsaturated_;        // servo.photometric: the frame's pixels below full scale, eroded
  std::vector<float> comp_px_;
  bool comp_ready_ = false, compensated_ = false;
  ImageTap fused_tap_, reference_tap_;
};

// Fixed-rate driver of a loop on absolute deadlines: wakes at start + k period, runs one cycle, and
// when a cycle ran past one or more deadlines skips them (counted as slips) instead of bursting.
class Sleeper {
 public:
  virtual ~Sleeper() = default;
  virtual void sleep_until(std::int64_t mono_ns) = 0;
};

struct RateStats {
  std::uint64_t cycles = 0, slips = 0;
};

// Runs until `stop` is set, max_cycles (0: no limit) or `done()` returns true.
RateStats run_fixed_rate(ServoLoop& loop, const Clock& clock, Sleeper& sleeper, double rate_hz, std::int64_t max_cycles,
                         const std::atomic<bool>& stop, const std::function<bool()>& done);

}  // namespace msvs
