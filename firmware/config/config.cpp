// Config schema and parser (see the header). toml++ is built without exceptions, as in drivers/toucan.
#define TOML_EXCEPTIONS 0
#include "config.hpp"
#include "msvs/drivers/ascii_text.hpp"
#include "thread_class.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <variant>

namespace msvs {
namespace {

using Member = std::variant<double RunConfig::*, int RunConfig::*, std::int64_t RunConfig::*, bool RunConfig::*,
                            std::string RunConfig::*, std::vector<std::string> RunConfig::*>;

struct Binding {
  ParamInfo info;
  Member member;
};

Binding num(const char* key, double RunConfig::*m, const char* unit, double lo, double hi, bool live, const char* doc) {
  return {{key, ParamType::kDouble, unit, lo, hi, {}, live, doc}, m};
}
Binding integer(const char* key, int RunConfig::*m, const char* unit, double lo, double hi, bool live,
                const char* doc) {
  return {{key, ParamType::kInt, unit, lo, hi, {}, live, doc}, m};
}
Binding integer64(const char* key, std::int64_t RunConfig::*m, const char* unit, double lo, double hi, bool live,
                  const char* doc) {
  return {{key, ParamType::kInt, unit, lo, hi, {}, live, doc}, m};
}
Binding flag(const char* key, bool RunConfig::*m, bool live, const char* doc) {
  return {{key, ParamType::kBool, "", 0, 1, {}, live, doc}, m};
}
Binding text(const char* key, std::string RunConfig::*m, std::vector<std::string> choices, bool live, const char* doc) {
  return {{key, ParamType::kString, "", 0, 0, std::move(choices), live, doc}, m};
}

// One function per section of the config (the order is the reference document's).
std::vector<Binding> loop_bindings() {
  using C = RunConfig;
  return {
      num("loop.rate_hz", &C::loop_rate_hz, "Hz", 0.5, 200, false, "control loop rate (absolute deadlines)"),
      num("loop.budget_capture_ms", &C::loop_budget_capture_ms, "ms", 0, 10000, true, "time budget: frame hand-over"),
      num("loop.budget_fusion_ms", &C::loop_budget_fusion_ms, "ms", 0, 10000, true, "time budget: fused image"),
      num("loop.budget_servo_ms", &C::loop_budget_servo_ms, "ms", 0, 10000, true, "time budget: control law"),
      num("loop.budget_command_ms", &C::loop_budget_command_ms, "ms", 0, 10000, true, "time budget: command hand-over"),
      flag("loop.autostart", &C::loop_autostart, false, "capture the reference at start-up, then servo"),
      flag("loop.exit_on_converged", &C::loop_exit_on_converged, false, "exit 0 once CONVERGED (simulation runs)"),
      integer64("loop.max_cycles", &C::loop_max_cycles, "cycles", 0, 1e12, false, "stop after this many (0: never)"),
      integer("loop.converge_cycles", &C::loop_converge_cycles, "cycles", 1, 10000, true,
              "cycles the converged test must hold"),
      integer("loop.reference_frames", &C::loop_reference_frames, "frames", 1, 1000, true,
              "captures averaged into the reference view"),
      num("loop.converge_t_m", &C::loop_converge_t_m, "m", 0, 1, true, "converged: estimated position error below"),
      num("loop.converge_r_deg", &C::loop_converge_r_deg, "deg", 0, 45, true,
          "converged: estimated heading error below"),
      num("loop.stall_v_mps", &C::loop_stall_v_mps, "m/s", 0, 1, true,
          "converged (stalled at the law's fixed point): |v| below this for converge_cycles"),
      num("loop.stall_w_radps", &C::loop_stall_w_radps, "rad/s", 0, 1, true, "... and |omega| below this"),
      flag("loop.lock_memory", &C::loop_lock_memory, false, "mlockall when allowed"),
      integer("loop.rt_priority", &C::loop_rt_priority, "", 0, 99, false,
              "SCHED_FIFO priority of the loop thread when allowed (0: normal)"),
      text("loop.cpus", &C::loop_cpus, {}, false, "CPUs of the loop thread, e.g. \"1\" or \"0-2\" (\"\": any)"),
  };
}

std::vector<Binding> can_bindings() {
  using C = RunConfig;
  return {
      text("can.interface", &C::can_interface, {}, false, "SocketCAN interface (can0, vcan0) or sim"),
      integer("can.control_mode_dlc", &C::can_control_mode_dlc, "bytes", 1, 8, false,
              "DLC of the 0x421 control-mode frame (1 manual, 8 SDK)"),
      integer("can.stale_periods", &C::can_stale_periods, "periods", 1, 50, false,
              "feedback older than this many periods is stale"),
      integer("can.rt_priority", &C::can_rt_priority, "", 0, 99, false,
              "SCHED_FIFO priority of the CAN thread when allowed (0: one above loop.rt_priority; normal "
              "scheduling when that is 0 too)"),
      text("can.cpus", &C::can_cpus, {}, false, "CPUs of the CAN thread (\"\": any)"),
  };
}

std::vector<Binding> camera_bindings() {
  using C = RunConfig;
  return {
      text("camera.transport", &C::camera_transport, {"sim", "shm", "v4l2", "replay"}, false, "frame source"),
      text("camera.ring", &C::camera_ring, {}, false, "shared-memory ring name (shm transport)"),
      text("camera.device", &C::camera_device, {}, false, "V4L2 capture device (v4l2 transport)"),
      text("camera.pixel_format", &C::camera_pixel_format, {"Y16", "Y12", "Y10", "GREY"}, false,
           "V4L2 mosaic format (v4l2 transport)"),
      text("camera.calibration", &C::camera_calibration, {}, false,
           "TOUCAN unit calibration file (\"\": simulated unit)"),
      integer("camera.size", &C::camera_size, "px", 16, 4096, false, "band width and height"),
      num("camera.focal_px", &C::camera_focal_px, "px", 0, 1e6, false, "focal length (0: 40-degree field of view)"),
      num("camera.exposure_ms", &C::camera_exposure_ms, "ms", 0.01, 1000, false, "exposure"),
      num("camera.gain", &C::camera_gain, "", 0, 64, false, "analogue gain"),
      num("camera.frame_rate_hz", &C::camera_frame_rate_hz, "Hz", 0.5, 200, false, "frame rate"),
      num("camera.late_after_ms", &C::camera_late_after_ms, "ms", 1, 10000, false, "a frame older than this is late"),
      num("camera.max_saturated", &C::camera_max_saturated, "fraction", 0, 1, false,
          "frames with more saturated pixels are refused"),
      flag("camera.auto_exposure", &C::camera_auto_exposure, false,
           "keep the mean level within ae_deadband of ae_target by the exposure time"),
      num("camera.ae_target", &C::camera_ae_target, "fraction", 0, 0.95, false,
          "auto-exposure: the mean level held, of full scale (0: the first frame's)"),
      num("camera.ae_deadband", &C::camera_ae_deadband, "fraction", 0.05, 0.9, false,
          "auto-exposure: relative half-width of the level band left alone"),
      num("camera.ae_max_saturated", &C::camera_ae_max_saturated, "fraction", 0, 1, false,
          "auto-exposure: a larger saturated fraction shortens the exposure"),
      num("camera.ae_min_ms", &C::camera_ae_min_ms, "ms", 0.01, 1000, false, "auto-exposure: shortest exposure"),
      num("camera.ae_max_ms", &C::camera_ae_max_ms, "ms", 0.01, 1000, false, "auto-exposure: longest exposure"),
      integer("camera.ae_settle_frames", &C::camera_ae_settle_frames, "frames", 0, 100, false,
              "auto-exposure: frames held back after a change (the sensor applies it late)"),
      {{"camera.replay_files", ParamType::kStringList, "", 0, 0, {}, false, "cube files replayed in order (replay)"},
       &C::camera_replay_files},
  };
}

std::vector<Binding> mount_bindings() {
  using C = RunConfig;
  return {
      num("mount.forward_m", &C::mount_forward_m, "m", -5, 5, false, "camera ahead of the base centre"),
      num("mount.lateral_m", &C::mount_lateral_m, "m", -5, 5, false, "camera left of the base centre"),
      num("mount.height_m", &C::mount_height_m, "m", 0, 5, false, "camera above the ground"),
  };
}

std::vector<Binding> world_bindings() {
  using C = RunConfig;
  return {
      text("world.scene", &C::world_scene, {"vehicle", "forest", "rocks", "field"}, false,
           "simulated wall texture (scene family)"),
      integer64("world.seed", &C::world_seed, "", 0, 1e15, false, "scene and noise seed"),
      integer("world.texture_size", &C::world_texture_size, "px", 32, 4096, false, "texture resolution"),
      num("world.wall_distance_m", &C::world_wall_distance_m, "m", 0.1, 50, false,
          "camera to wall at the desired pose"),
      num("world.wall_width_m", &C::world_wall_width_m, "m", 0.1, 100, false, "wall width"),
      num("world.wall_height_m", &C::world_wall_height_m, "m", 0.1, 100, false, "wall height"),
      num("world.noise_mean", &C::world_noise_mean, "", -1, 1, false, "Gaussian noise mean per band (paper: 0.05)"),
      num("world.noise_var", &C::world_noise_var, "", 0, 1, false, "Gaussian noise variance per band (paper: 0.020)"),
      text("world.illum_ref", &C::world_illum_ref, {}, false,
           "light of the reference capture, e.g. \"6500K\" or \"cct=4000,exposure=0.5,shadow=0.3@0\" "
           "(docs/illumination.md; \"\": equal energy)"),
      text("world.illum", &C::world_illum, {}, false, "light once the reference is captured (\"\": the reference's)"),
      num("world.start_x_m", &C::world_start_x_m, "m", -10, 10, false, "start pose relative to the desired (forward)"),
      num("world.start_y_m", &C::world_start_y_m, "m", -10, 10, false, "start pose relative to the desired (left)"),
      num("world.start_yaw_deg", &C::world_start_yaw_deg, "deg", -180, 180, false, "start heading (CCW)"),
      flag("world.displace_after_reference", &C::world_displace_after_reference, false,
           "move the simulated base to the start pose once the reference is captured"),
      num("world.odom_scale_v", &C::world_odom_scale_v, "", 0.5, 2, false,
          "emulated base: odometry / true linear velocity (1: exact)"),
      num("world.odom_scale_w", &C::world_odom_scale_w, "", 0.5, 2, false,
          "emulated base: odometry / true angular velocity (a SCOUT MINI measured 1.26)"),
      num("world.odom_slip", &C::world_odom_slip, "", 0, 0.5, false,
          "emulated base: standard deviation of the fractional wheel slip (redrawn every 100 ms)"),
      num("world.odom_noise_v_mps", &C::world_odom_noise_v_mps, "m/s", 0, 1, false,
          "emulated base: white noise on the reported linear velocity (per 20 ms report)"),
      num("world.odom_noise_w_radps", &C::world_odom_noise_w_radps, "rad/s", 0, 1, false,
          "emulated base: white noise on the reported angular velocity (per 20 ms report)"),
  };
}

std::vector<Binding> fusion_bindings() {
  using C = RunConfig;
  return {
      text("fusion.method", &C::fusion_method, {"lb", "ps", "mean", "snr", "pca"}, false, "fusion method"),
      text("fusion.weights", &C::fusion_weights, {}, false, "lb weights file (\"\": the embedded model)"),
      text("fusion.engine", &C::fusion_engine, {"auto", "float", "fixed"}, false, "lb encoder engine"),
      integer("fusion.threads", &C::fusion_threads, "", 0, 64, false,
              "fusion worker threads, created at start (0: one fewer than the usable CPUs, at least 1)"),
      integer("fusion.nice", &C::fusion_nice, "", 0, 19, false,
              "nice level of the fusion workers (always SCHED_OTHER, below the loop and CAN threads)"),
      text("fusion.cpus", &C::fusion_cpus, {}, false, "CPUs of the fusion workers (\"\": any)"),
      num("fusion.blur_sigma", &C::fusion_blur_sigma, "px", 0, 10, false, "Gaussian smoothing of the fused image"),
      integer("fusion.border", &C::fusion_border, "px", 0, 256, false, "pixels ignored at each side"),
  };
}

std::vector<Binding> servo_bindings() {
  using C = RunConfig;
  return {
      text("servo.photometric", &C::servo_photometric, {"none", "normalised"}, false,
           "photometric compensation of the control image: none (brightness constancy) or normalised (a gain and "
           "bias per frame; the docking tracker estimates the light left with the pose and leaves saturated "
           "pixels out, docs/illumination.md)"),
      num("servo.plane_distance_m", &C::servo_plane_distance_m, "m", 0.05, 100, false,
          "depth of the target plane at the desired pose"),
      num("servo.mu", &C::servo_mu, "", 0, 10, true, "Levenberg-Marquardt damping"),
      num("servo.gain_v", &C::servo_gain_v, "", 1e-6, 10, true, "reduced law: translation gain (paper 0.1)"),
      num("servo.gain_w", &C::servo_gain_w, "", 1e-6, 10, true, "reduced law: rotation gain (paper 0.05)"),
      flag("servo.adaptive", &C::servo_adaptive, true, "adaptive gain (ViSP's formula, bounded)"),
      num("servo.adaptive_gain_at_zero", &C::servo_adaptive_gain_at_zero, "", 1e-6, 100, true, "lambda(0)"),
      num("servo.adaptive_gain_at_infinity", &C::servo_adaptive_gain_at_infinity, "", 1e-6, 100, true, "lambda(inf)"),
      num("servo.adaptive_slope_at_zero", &C::servo_adaptive_slope_at_zero, "", 0, 1e6, true, "lambda'(0)"),
      num("servo.boost_max", &C::servo_boost_max, "", 1, 100, true, "bound of the adaptive boost"),
      flag("servo.dock", &C::servo_dock, true,
           "after the DVS law's fixed point, take out the lateral offset on the tracked pose (docking)"),
      flag("servo.register", &C::servo_register, true,
           "register the first frame of a run against the reference globally (rotation, scale, shift); a "
           "start far from the goal then docks on the registered pose at once"),
      num("servo.register_dock_m", &C::servo_register_dock_m, "m", 0, 10, true,
          "registered farther than this along the goal's axis: dock at once (closer: the DVS law first)"),
      num("servo.register_min_zncc", &C::servo_register_min_zncc, "", -1, 1, false,
          "a registration whose ZNCC is below this is refused"),
      num("servo.search_deg", &C::servo_search_deg, "deg", 0, 180, true,
          "the start not registered: turn in place up to this far left, then right, registering every frame "
          "(0: no search; the DVS law starts)"),
      num("servo.search_w_radps", &C::servo_search_w_radps, "rad/s", 0.01, 2, true, "turn rate of that search"),
      num("servo.dock_v_max", &C::servo_dock_v_max, "m/s", 0.001, 1, true, "speed limit while docking"),
      num("servo.dock_back_off_max_m", &C::servo_dock_back_off_max_m, "m", 0.05, 2, true,
          "farthest the docking manoeuvre backs off"),
      num("servo.track_filter_gain", &C::servo_track_filter_gain, "", 0.01, 1, true,
          "weight of each new alignment in the tracked pose"),
      num("servo.track_near_m", &C::servo_track_near_m, "m", 0.01, 5, true,
          "docking: the alignment corrects the pose only this close to the goal (dead reckoning beyond)"),
      num("servo.v_max", &C::servo_v_max, "m/s", 0.001, 3, true, "linear velocity limit (SCOUT MINI: 3 m/s)"),
      num("servo.w_max", &C::servo_w_max, "rad/s", 0.001, 5, true, "angular velocity limit"),
      num("servo.a_max", &C::servo_a_max, "m/s^2", 0.001, 10, true, "linear acceleration limit"),
      num("servo.alpha_max", &C::servo_alpha_max, "rad/s^2", 0.001, 20, true, "angular acceleration limit"),
  };
}

std::vector<Binding> safety_bindings() {
  using C = RunConfig;
  return {
      num("safety.frame_stale_ms", &C::safety_frame_stale_ms, "ms", 1, 60000, true,
          "no good frame for this long: FAULT"),
      num("safety.base_ready_timeout_ms", &C::safety_base_ready_timeout_ms, "ms", 0, 60000, true,
          "a run may wait this long for the base to become READY"),
      integer("safety.divergence_cycles", &C::safety_divergence_cycles, "cycles", 1, 100000, true,
              "error above ratio x its minimum this long: FAULT"),
      num("safety.divergence_ratio", &C::safety_divergence_ratio, "", 1, 1000, true, "divergence threshold"),
  };
}

std::vector<Binding> reference_bindings() {
  using C = RunConfig;
  return {
      text("reference.path", &C::reference_path, {}, false,
           "the captured reference is kept in this file (replaced atomically) and loaded at start (\"\": in "
           "memory only)"),
  };
}

std::vector<Binding> console_bindings() {
  using C = RunConfig;
  return {
      text("console.device", &C::console_device, {}, false, "\"\" (none), stdio, pty, or a tty path"),
      text("console.pty_link", &C::console_pty_link, {}, false, "with pty: symlink to the pty created"),
      integer("console.baud", &C::console_baud, "bit/s", 1200, 4000000, false, "tty speed"),
  };
}

std::vector<Binding> log_bindings() {
  using C = RunConfig;
  return {
      text("log.level", &C::log_level, {"error", "warn", "info", "debug"}, true, "log level"),
      text("log.telemetry_csv", &C::log_telemetry_csv, {}, false, "per-cycle telemetry file (\"\": none)"),
      text("log.candump", &C::log_candump, {}, false,
           "every CAN frame sent and received, candump -l format, written by the log thread (\"\": none)"),
  };
}

std::vector<Binding> telemetry_bindings() {
  using C = RunConfig;
  return {
      text("telemetry.record", &C::telemetry_record, {}, false,
           "MCAP recording of every channel (docs/telemetry.md), written by its own thread (\"\": none)"),
      text("telemetry.ws", &C::telemetry_ws, {}, false,
           "Foxglove WebSocket live view, host:port, e.g. \"127.0.0.1:8765\" (\"\": none)"),
      flag("telemetry.ws_allow_remote", &C::telemetry_ws_allow_remote, false,
           "allow a telemetry.ws address other than loopback"),
      integer("telemetry.ws_client_queue_kb", &C::telemetry_ws_client_queue_kb, "KiB", 16, 1 << 20, false,
              "a live client's send queue; beyond it (a slow or stalled client) messages are dropped, counted"),
      integer("telemetry.image_decimate", &C::telemetry_image_decimate, "", 1, 16, false,
              "box decimation of the published fused and reference images"),
      integer("telemetry.status_hz", &C::telemetry_status_hz, "Hz", 1, 50, false,
              "rate of the base and camera status messages"),
  };
}

std::vector<Binding> bridge_bindings() {
  using C = RunConfig;
  return {
      text("bridge.socket", &C::bridge_socket, {}, false,
           "Unix socket of the ROS 2 bridge link (docs/ros2-bridge.md), e.g. \"/run/msvs/bridge.sock\" (\"\": none)"),
      integer("bridge.state_hz", &C::bridge_state_hz, "Hz", 1, 200, false, "odometry and status sent to the bridge"),
      integer("bridge.cmd_vel_timeout_ms", &C::bridge_cmd_vel_timeout_ms, "ms", 50, 5000, false,
              "a teleoperation twist (cmd_vel) is zero this long after it came (IDLE only)"),
      integer("bridge.max_rate_hz", &C::bridge_max_rate_hz, "Hz", 1, 1000, false,
              "cmd_vel beyond this rate is a flood: dropped and counted"),
      integer("bridge.image_hz", &C::bridge_image_hz, "Hz", 0, 30, false,
              "the fused image sent to the bridge (/msvs/fused_image), decimated by telemetry.image_decimate; 0: none"),
  };
}

const std::vector<Binding>& bindings() {
  static const std::vector<Binding> b = [] {
    std::vector<Binding> all;
    for (auto* section : {&loop_bindings, &can_bindings, &camera_bindings, &mount_bindings, &world_bindings,
                          &fusion_bindings, &servo_bindings, &safety_bindings, &reference_bindings, &console_bindings,
                          &log_bindings, &telemetry_bindings, &bridge_bindings}) {
      auto part = section();
      all.insert(all.end(), std::make_move_iterator(part.begin()), std::make_move_iterator(part.end()));
    }
    return all;
  }();
  return b;
}

const Binding* find_binding(const std::string& key) {
  for (const Binding& b : bindings())
    if (b.info.key == key) return &b;
  return nullptr;
}

std::string unknown_key_message(const std::string& key) {
  std::string m = "unknown key '" + key + "'";
  const std::string s = closest_key(key);
  if (!s.empty()) m += " (did you mean '" + s + "'?)";
  return m;
}

std::string fmt_double(double v) {
  std::ostringstream o;
  o.precision(10);
  o << v;
  std::string s = o.str();
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string range_text(const ParamInfo& i) {
  std::ostringstream o;
  if (i.type == ParamType::kDouble || i.type == ParamType::kInt) {
    o << "[" << i.min << ", " << i.max << "]";
  } else if (!i.choices.empty()) {
    for (std::size_t k = 0; k < i.choices.size(); ++k) o << (k ? "|" : "") << i.choices[k];
  }
  return o.str();
}

// Checks and stores a number.
Status store_number(RunConfig& c, const Binding& b, double v, bool is_integer, const std::string& where) {
  const ParamInfo& i = b.info;
  if (i.type == ParamType::kInt && !is_integer) return bad_input(where + "'" + i.key + "' must be an integer");
  if (!std::isfinite(v) || v < i.min || v > i.max)
    return bad_input(where + "'" + i.key + "' = " + fmt_double(v) + " is out of range " + range_text(i) +
                     (i.unit.empty() ? "" : " " + i.unit));
  if (auto* d = std::get_if<double RunConfig::*>(&b.member)) {
    c.*(*d) = v;
  } else if (auto* n = std::get_if<int RunConfig::*>(&b.member)) {
    c.*(*n) = static_cast<int>(v);
  } else if (auto* n64 = std::get_if<std::int64_t RunConfig::*>(&b.member)) {
    c.*(*n64) = static_cast<std::int64_t>(v);
  }
  return ok_status();
}

Status store_string(RunConfig& c, const Binding& b, const std::string& v, const std::string& where) {
  const ParamInfo& i = b.info;
  if (!i.choices.empty() && std::find(i.choices.begin(), i.choices.end(), v) == i.choices.end())
    return bad_input(where + "'" + i.key + "' = \"" + v + "\" is not one of " + range_text(i));
  c.*std::get<std::string RunConfig::*>(b.member) = v;
  return ok_status();
}

const char* type_name(ParamType t) {
  switch (t) {
    case ParamType::kDouble:
      return "a number";
    case ParamType::kInt:
      return "an integer";
    case ParamType::kBool:
      return "true or false";
    case ParamType::kString:
      return "a string";
    case ParamType::kStringList:
      return "an array of strings";
  }
  return "?";
}

Status store_node(RunConfig& c, const Binding& b, const toml::node& n, const std::string& where) {
  const ParamInfo& i = b.info;
  const std::string wrong = where + "'" + i.key + "' must be " + type_name(i.type);
  switch (i.type) {
    case ParamType::kDouble:
      if (auto v = n.value_exact<double>()) return store_number(c, b, *v, false, where);
      if (auto v2 = n.value_exact<std::int64_t>()) return store_number(c, b, static_cast<double>(*v2), true, where);
      return bad_input(wrong);
    case ParamType::kInt:
      if (auto v = n.value_exact<std::int64_t>()) return store_number(c, b, static_cast<double>(*v), true, where);
      return bad_input(wrong);
    case ParamType::kBool:
      if (auto v = n.value_exact<bool>()) {
        c.*std::get<bool RunConfig::*>(b.member) = *v;
        return ok_status();
      }
      return bad_input(wrong);
    case ParamType::kString:
      if (auto v = n.value_exact<std::string>()) return store_string(c, b, *v, where);
      return bad_input(wrong);
    case ParamType::kStringList: {
      const toml::array* a = n.as_array();
      if (a == nullptr) return bad_input(wrong);
      std::vector<std::string> out;
      for (const toml::node& e : *a) {
        auto s = e.value_exact<std::string>();
        if (!s) return bad_input(wrong);
        out.push_back(*s);
      }
      c.*std::get<std::vector<std::string> RunConfig::*>(b.member) = std::move(out);
      return ok_status();
    }
  }
  return bad_input(wrong);
}

}  // namespace

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0u : 1u)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

const std::vector<ParamInfo>& config_schema() {
  static const std::vector<ParamInfo> s = [] {
    std::vector<ParamInfo> v;
    for (const Binding& b : bindings()) v.push_back(b.info);
    return v;
  }();
  return s;
}

std::string closest_key(const std::string& key) {
  std::string best;
  std::size_t bd = 4;  // at most 3 edits, or the same name in another section
  for (const Binding& b : bindings()) {
    std::size_t d = edit_distance(key, b.info.key);
    const auto dot = b.info.key.find('.');
    if (key.find('.') == std::string::npos && b.info.key.substr(dot + 1) == key) d = 1;
    if (d < bd) {
      bd = d;
      best = b.info.key;
    }
  }
  return best;
}

Result<RunConfig> parse_run_config(const std::string& text, const std::string& origin) {
  if (auto st = check_ascii(text, origin); !st) return st.error();
  toml::parse_result pr = toml::parse(text, origin);
  if (!pr) {
    std::ostringstream m;
    m << origin << ":" << pr.error().source().begin.line << ": " << pr.error().description();
    return bad_input(m.str());
  }
  RunConfig c;
  for (const auto& [sec, node] : pr.table()) {
    const std::string section(sec.str());
    const toml::table* t = node.as_table();
    if (t == nullptr) {
      const std::string where = origin + ":" + std::to_string(node.source().begin.line) + ": ";
      return bad_input(where + "top-level key '" + section + "' is not a [section]" +
                       (closest_key(section).empty() ? "" : " (did you mean '" + closest_key(section) + "'?)"));
    }
    for (const auto& [k, v] : *t) {
      const std::string key = section + "." + std::string(k.str());
      const std::string where = origin + ":" + std::to_string(v.source().begin.line) + ": ";
      const Binding* b = find_binding(key);
      if (b == nullptr) return bad_input(where + unknown_key_message(key));
      if (auto st = store_node(c, *b, v, where); !st) return st.error();
    }
  }
  if (auto st = validate_run_config(c, origin); !st) return st.error();
  return c;
}

Status validate_run_config(const RunConfig& c, const std::string& origin) {
  const std::string w = origin + ": ";
  if (c.camera_transport == "replay" && c.camera_replay_files.empty())
    return bad_input(w + "camera.transport = \"replay\" needs camera.replay_files");
  if (c.camera_transport == "v4l2" && c.camera_calibration.empty())
    return bad_input(w + "camera.transport = \"v4l2\" needs camera.calibration (the unit's sensor size and mosaic)");
  if (c.camera_ae_min_ms > c.camera_ae_max_ms) return bad_input(w + "camera.ae_min_ms must be <= camera.ae_max_ms");
  if (c.servo_adaptive_gain_at_zero < c.servo_adaptive_gain_at_infinity)
    return bad_input(w + "servo.adaptive_gain_at_zero must be >= servo.adaptive_gain_at_infinity (the gain rises)");
  if (c.camera_transport == "sim" && c.can_interface != "sim")
    return bad_input(w +
                     "camera.transport = \"sim\" renders from the in-process base: it needs can.interface = \"sim\"");
  if (!c.console_pty_link.empty() && c.console_device != "pty")
    return bad_input(w + "console.pty_link needs console.device = \"pty\"");
  for (const auto& [key, list] : {std::pair{"loop.cpus", &c.loop_cpus}, std::pair{"can.cpus", &c.can_cpus},
                                  std::pair{"fusion.cpus", &c.fusion_cpus}})
    if (auto r = parse_cpu_list(*list, key); !r) return bad_input(w + r.error().message);
  return ok_status();
}

Result<RunConfig> load_run_config(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return bad_input("config: cannot open '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_run_config(ss.str(), path);
}

Result<std::string> get_param(const RunConfig& c, const std::string& key) {
  const Binding* b = find_binding(key);
  if (b == nullptr) return bad_input(unknown_key_message(key));
  return std::visit(
      [&](auto m) -> std::string {
        using T = std::decay_t<decltype(c.*m)>;
        if constexpr (std::is_same_v<T, double>) {
          return fmt_double(c.*m);
        } else if constexpr (std::is_same_v<T, bool>) {
          return c.*m ? "true" : "false";
        } else if constexpr (std::is_same_v<T, std::string>) {
          return "\"" + c.*m + "\"";
        } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
          std::string s = "[";
          for (std::size_t i = 0; i < (c.*m).size(); ++i) s += (i ? ", \"" : "\"") + (c.*m)[i] + "\"";
          return s + "]";
        } else {
          return std::to_string(c.*m);
        }
      },
      b->member);
}

Status set_param(RunConfig& c, const std::string& key, const std::string& value, bool live_only) {
  const Binding* b = find_binding(key);
  if (b == nullptr) return bad_input(unknown_key_message(key));
  if (live_only && !b->info.live) return bad_input("'" + key + "' is fixed at start-up (edit the config file)");
  // The value is parsed as the right-hand side of a TOML assignment, so the console and the file
  // accept the same spellings; a bare word is taken as a string.
  std::string v = value;
  if (b->info.type == ParamType::kString && (v.empty() || v.front() != '"')) v = "\"" + v + "\"";
  if (auto st = check_ascii(v, "'" + key + "'"); !st) return st;
  toml::parse_result pr = toml::parse("x = " + v);
  if (!pr) return bad_input("'" + key + "': cannot read value '" + value + "'");
  RunConfig n = c;
  if (auto st = store_node(n, *b, *pr.table().get("x"), ""); !st) return st;
  if (auto st = validate_run_config(n, "param"); !st) return st;
  c = std::move(n);
  return ok_status();
}

std::string dump_run_config(const RunConfig& c) {
  std::ostringstream o;
  std::string section;
  for (const Binding& b : bindings()) {
    const auto dot = b.info.key.find('.');
    const std::string sec = b.info.key.substr(0, dot);
    if (sec != section) {
      o << (section.empty() ? "" : "\n") << "[" << sec << "]\n";
      section = sec;
    }
    o << "# " << b.info.doc;
    if (!b.info.unit.empty()) o << "; " << b.info.unit;
    const std::string r = range_text(b.info);
    if (!r.empty()) o << "; " << r;
    if (b.info.live) o << "; live";
    o << "\n" << b.info.key.substr(dot + 1) << " = " << get_param(c, b.info.key).value() << "\n";
  }
  return o.str();
}

}  // namespace msvs
