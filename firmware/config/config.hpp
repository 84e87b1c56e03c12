// The robot service's configuration (`msvs run --config FILE`): a TOML file (Debian's toml++) read
// against one schema table. Every key is typed, has a unit, a range (or a set of choices) and a
// default; an unknown key, a wrong type or a value out of range stops start-up with a message that
// names the file, the key and the line (and suggests the key meant, for a typo). Keys marked live can
// be changed at run time from the console (`param set`); the loop applies them between cycles.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "msvs/hal/status.hpp"

namespace msvs {

struct RunConfig {
  // [loop]
  double loop_rate_hz = 10;
  double loop_budget_capture_ms = 20;
  double loop_budget_fusion_ms = 60;
  double loop_budget_servo_ms = 10;
  double loop_budget_command_ms = 2;
  bool loop_autostart = false;  // capture the reference at start-up, then servo
  bool loop_exit_on_converged = false;
  std::int64_t loop_max_cycles = 0;  // 0: run until stopped
  int loop_converge_cycles = 10;
  int loop_reference_frames = 30;
  double loop_converge_t_m = 0.003;
  double loop_converge_r_deg = 0.2;
  double loop_stall_v_mps = 0.002;  // the law's fixed point: command below these for converge_cycles
  double loop_stall_w_radps = 0.002;
  bool loop_lock_memory = true;
  int loop_rt_priority = 0;  // SCHED_FIFO priority of the loop thread (0: normal scheduling)
  std::string loop_cpus;     // CPU list ("": any)
  // [can]
  std::string can_interface = "sim";  // "sim": the in-process emulated SCOUT MINI; else SocketCAN
  int can_control_mode_dlc = 1;
  int can_stale_periods = 3;
  int can_rt_priority = 0;  // 0: loop_rt_priority + 1 (when that is set)
  std::string can_cpus;
  // [camera]
  std::string camera_transport = "sim";  // sim | shm | v4l2 | replay
  std::string camera_ring = "msvs-camera";
  std::string camera_device = "/dev/video0";
  std::string camera_pixel_format = "Y16";
  std::string camera_calibration;  // TOUCAN unit file; empty: the simulated unit
  int camera_size = 128;           // band width = height (pixels)
  double camera_focal_px = 0;      // 0: a 40-degree horizontal field of view
  double camera_exposure_ms = 10;
  double camera_gain = 1;
  double camera_frame_rate_hz = 30;
  double camera_late_after_ms = 200;
  double camera_max_saturated = 0.05;  // (the simulated configs raise it: additive noise clips)
  bool camera_auto_exposure = false;   // drivers/auto_exposure.hpp
  double camera_ae_target = 0.4, camera_ae_deadband = 0.25, camera_ae_max_saturated = 0.05;
  double camera_ae_min_ms = 0.02, camera_ae_max_ms = 200;
  int camera_ae_settle_frames = 1;
  std::vector<std::string> camera_replay_files;
  // [mount]
  double mount_forward_m = 0.2;
  double mount_lateral_m = 0;
  double mount_height_m = 0.3;
  // [world] (simulated hardware only)
  std::string world_scene = "vehicle";
  std::int64_t world_seed = 1;
  int world_texture_size = 512;
  double world_wall_distance_m = 1.0;
  double world_wall_width_m = 4.0;
  double world_wall_height_m = 2.5;
  double world_noise_mean = 0;
  double world_noise_var = 0;
  std::string world_illum_ref, world_illum;  // drivers/illumination.hpp specs ("": equal energy / the reference's)
  double world_start_x_m = -0.5;
  double world_start_y_m = 0.1;
  double world_start_yaw_deg = 10;
  bool world_displace_after_reference = true;
  // The emulated base's odometry against its true motion (drivers/odometry_errors.hpp): a desk run
  // does not get a perfect dead reckoning. scout_ros issue 5 reports a yaw scale of 1.26.
  double world_odom_scale_v = 1.03, world_odom_scale_w = 1.10;
  double world_odom_slip = 0.02;
  double world_odom_noise_v_mps = 0.005, world_odom_noise_w_radps = 0.01;
  // [fusion]
  std::string fusion_method = "lb";
  std::string fusion_weights;
  std::string fusion_engine = "auto";
  int fusion_threads = 0;  // 0: usable CPUs - 1, at least 1
  int fusion_nice = 10;
  std::string fusion_cpus;
  double fusion_blur_sigma = 1.0;
  int fusion_border = 6;
  // [servo]
  double servo_plane_distance_m = 1.0;
  std::string servo_photometric = "none";  // none | normalised (control/photometric.hpp)
  double servo_mu = 1e-3;
  double servo_gain_v = 0.1;
  double servo_gain_w = 0.05;
  bool servo_adaptive = true;
  double servo_adaptive_gain_at_zero = 4.0;
  double servo_adaptive_gain_at_infinity = 1.0;
  double servo_adaptive_slope_at_zero = 30.0;
  double servo_boost_max = 4.0;
  bool servo_dock = true;      // after the DVS law's fixed point: align on the tracked planar pose
  bool servo_register = true;  // register the first frame of a run globally
  // Registered farther than this along the goal's axis: dock at once. Closer, the 2-DoF DVS law
  // first (it converges from the HIL start, 0.5 m behind, 0.1 m aside, 10 degrees: test_servo_loop).
  double servo_register_dock_m = 0.6;
  double servo_register_min_zncc = 0.5;  // a registration scoring below is refused
  double servo_search_deg = 45;          // refused at the start: turn in place up to this each way
  double servo_search_w_radps = 0.15;
  double servo_dock_v_max = 0.12;
  double servo_dock_back_off_max_m = 0.45;
  double servo_track_filter_gain = 0.3;
  double servo_track_near_m = 0.25;
  double servo_v_max = 0.3;
  double servo_w_max = 0.5;
  double servo_a_max = 0.5;
  double servo_alpha_max = 1.0;
  // [safety]
  double safety_frame_stale_ms = 500;
  double safety_base_ready_timeout_ms = 3000;
  int safety_divergence_cycles = 20;
  double safety_divergence_ratio = 1.5;
  // [reference]
  std::string reference_path;  // "": the reference lives in memory only
  // [console]
  std::string console_device;    // "": none; stdio; pty; or a tty path (e.g. /dev/ttyS1)
  std::string console_pty_link;  // with pty: a symlink to the pty's path
  int console_baud = 115200;
  // [log]
  std::string log_level = "info";  // error | warn | info | debug
  std::string log_telemetry_csv;   // one row per cycle, written by the console/log thread
  std::string log_candump;         // every CAN frame, candump -l format (the CAN thread's tap)
  // [telemetry] (firmware/runtime/telemetry.hpp)
  std::string telemetry_record;  // MCAP file; "": none
  std::string telemetry_ws;      // Foxglove WebSocket host:port; "": no live view
  bool telemetry_ws_allow_remote = false;
  int telemetry_image_decimate = 2;
  int telemetry_status_hz = 5;  // /msvs/base and /msvs/camera
  int telemetry_ws_client_queue_kb = 4096;
  // [bridge] (firmware/runtime/bridge_server.hpp, docs/ros2-bridge.md)
  std::string bridge_socket;  // Unix socket path; "": no bridge
  int bridge_state_hz = 50;
  int bridge_cmd_vel_timeout_ms = 500;
  int bridge_max_rate_hz = 200;
  int bridge_image_hz = 5;  // the fused image to the bridge (telemetry.image_decimate); 0: none
};

enum class ParamType { kDouble, kInt, kBool, kString, kStringList };

struct ParamInfo {
  std::string key;  // section.name
  ParamType type;
  std::string unit;
  double min, max;                   // numbers
  std::vector<std::string> choices;  // strings (empty: any)
  bool live;                         // settable at run time
  std::string doc;
};

const std::vector<ParamInfo>& config_schema();

// Reads and validates a config file (missing keys keep their defaults).
Result<RunConfig> load_run_config(const std::string& path);
Result<RunConfig> parse_run_config(const std::string& text, const std::string& origin);
// Cross-key checks (e.g. the replay transport needs files).
Status validate_run_config(const RunConfig& c, const std::string& origin);

// Value of a key as text; error for an unknown key.
Result<std::string> get_param(const RunConfig& c, const std::string& key);
// Sets a key from text with the same checks as the file; `live_only` refuses keys that are not live.
Status set_param(RunConfig& c, const std::string& key, const std::string& value, bool live_only);
// The closest known key to a misspelt one ("" when nothing is close).
std::string closest_key(const std::string& key);
// Every key with its value, unit, range and doc, as TOML comments + assignments (a valid config).
std::string dump_run_config(const RunConfig& c);

// Levenshtein distance (for suggestions in the config and the console).
std::size_t edit_distance(const std::string& a, const std::string& b);

}  // namespace msvs
