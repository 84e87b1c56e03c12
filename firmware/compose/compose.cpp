#include "compose.hpp"

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "fusion_factory.hpp"
#include "msvs/drivers/agilex_base.hpp"
#include "msvs/drivers/camera_sources.hpp"
#include "msvs/drivers/shm_ring.hpp"
#include "msvs/drivers/toucan.hpp"
#include "msvs/drivers/v4l2_camera.hpp"
#include "msvs_version.hpp"
#include "reference_store.hpp"

namespace msvs {

RunGraph::~RunGraph() {
  if (telemetry != nullptr) std::fclose(telemetry);
}

namespace {

agilex::BaseConfig base_config(const RunConfig& cfg) {
  agilex::BaseConfig b;
  b.control_mode_dlc = static_cast<std::uint8_t>(cfg.can_control_mode_dlc);
  b.stale_periods = cfg.can_stale_periods;
  b.limits.max_linear_mps = cfg.servo_v_max;
  b.limits.max_angular_radps = cfg.servo_w_max;
  // A loop command must outlive a few loop periods before the driver treats it as zero.
  b.command_max_age_ns = std::max<std::int64_t>(200'000'000, static_cast<std::int64_t>(3e9 / cfg.loop_rate_hz));
  return b;
}

Status compose_bus(RunGraph& g, const Clock& clock) {
  if (g.cfg.can_interface == "sim") {
    g.simbus = std::make_unique<SimulatedCanBus>(clock, emulator_config(g.cfg));
    g.bus = g.simbus.get();
    return ok_status();
  }
  auto s = SocketCan::open(g.cfg.can_interface);
  if (!s) return s.error();
  g.sock = std::move(s.value());
  g.bus = g.sock.get();
  return ok_status();
}

Status compose_camera(RunGraph& g, const Clock& clock) {
  const RunConfig& cfg = g.cfg;
  g.cal = simulated_toucan_calibration(cfg.camera_size, 12);
  if (!cfg.camera_calibration.empty()) {
    auto c = load_toucan_calibration(cfg.camera_calibration);
    if (!c) return c.error();
    g.cal = std::move(c.value());
  }
  if (cfg.camera_transport == "sim") {
    for (const auto& [key, spec] :
         {std::pair{"world.illum_ref", cfg.world_illum_ref}, {"world.illum", cfg.world_illum}})
      if (auto il = parse_illumination(spec); !il) return bad_input(std::string(key) + ": " + il.error().message);
    auto wr = WallWorld::create(wall_world_config(cfg));
    if (!wr) return wr.error();
    g.world = std::move(wr.value());
    SimulatedCanBus* sb = g.simbus.get();
    WallWorld* wp = g.world.get();
    Mask* mask = &g.render_mask;
    // The light scales with the exposure time and gain the camera runs with (auto-exposure).
    const double nominal = cfg.camera_exposure_ms * cfg.camera_gain;
    g.camera = std::make_unique<SimulatedToucanCamera>(
        g.cal,
        [sb, wp, mask, nominal](Cube& c, const CameraSettings& s) {
          const agilex::GroundTruth t = sb->truth();
          wp->render({t.x_m, t.y_m, t.yaw_rad}, c, *mask, nominal > 0 ? s.exposure_ms * s.gain / nominal : 1.0);
          return ok_status();
        },
        clock);
  } else if (cfg.camera_transport == "shm") {
    g.camera = std::make_unique<ShmRingCamera>(cfg.camera_ring, clock);
  } else if (cfg.camera_transport == "v4l2") {
    V4l2Options vo;
    vo.device = cfg.camera_device;
    vo.pixel_format = cfg.camera_pixel_format;
    vo.width = g.cal.width;
    vo.height = g.cal.height;
    vo.bits = g.cal.bit_depth;
    g.camera = std::make_unique<V4l2Camera>(vo, clock);
  } else {
    auto r = ReplayCamera::open(cfg.camera_replay_files, g.cal, clock, true);
    if (!r) return r.error();
    g.camera = std::move(r.value());
  }
  return ok_status();
}

// Thread classes (thread_class.hpp): CAN above the loop, both above fusion, whose workers do all
// its work (the loop thread only waits for them) and by default leave one CPU to the others.
Status compose_fusion_pool(RunGraph& g) {
  const RunConfig& cfg = g.cfg;
  auto fusion = compose_fusion(cfg.fusion_method, cfg.fusion_weights, cfg.fusion_engine);
  if (!fusion) return fusion.error();
  g.fusion = std::move(fusion.value());
  const int cpus = usable_cpus();
  g.loop_cls = ThreadClass{"loop", cfg.loop_rt_priority, 0, parse_cpu_list(cfg.loop_cpus, "loop.cpus").value()};
  g.can_cls = ThreadClass{"can",
                          cfg.can_rt_priority > 0    ? cfg.can_rt_priority
                          : cfg.loop_rt_priority > 0 ? std::min(cfg.loop_rt_priority + 1, 99)
                                                     : 0,
                          0, parse_cpu_list(cfg.can_cpus, "can.cpus").value()};
  g.fusion_cls = ThreadClass{"fusion", 0, cfg.fusion_nice, parse_cpu_list(cfg.fusion_cpus, "fusion.cpus").value()};
  g.fusion_threads = fusion_pool_threads(cfg.fusion_threads, cpus);
  if (cpus > 1 && g.fusion_threads >= cpus)
    std::fprintf(stderr,
                 "msvs run: note: fusion.threads = %d on %d CPUs: fusion may keep every core busy (it still "
                 "runs below the loop and CAN threads)\n",
                 g.fusion_threads, cpus);
  ThreadPoolOptions popt;
  popt.caller_works = false;
  RunGraph* gp = &g;
  popt.on_start = [gp](int worker) {
    const std::string w = apply_thread_class(gp->fusion_cls);
    std::lock_guard<std::mutex> l(gp->fusion_sched_m);
    if (!w.empty()) std::fprintf(stderr, "msvs run: warning: %s\n", w.c_str());
    if (worker == 0) gp->fusion_sched = describe_current_thread();
  };
  g.pool = std::make_unique<ThreadPool>(g.fusion_threads, popt);
  g.fusion->set_parallel(g.pool.get());
  return ok_status();
}

// The reference kept across restarts: loaded now; a damaged or mismatched one is refused by name
// and the service stays IDLE without a reference (the operator captures a new one).
void load_stored_reference(RunGraph& g) {
  const RunConfig& cfg = g.cfg;
  if (cfg.reference_path.empty() || ::access(cfg.reference_path.c_str(), F_OK) != 0) return;
  auto ref = load_reference(cfg.reference_path);
  const Status st = ref ? g.loop->install_reference(ref.value()) : Status(ref.error());
  if (st) {
    std::fprintf(stderr, "msvs run: reference loaded from %s (%s, %dx%d)\n", cfg.reference_path.c_str(),
                 ref->method.c_str(), ref->fused.width(), ref->fused.height());
    // Simulated hardware: a restarted robot is not where it captured the reference.
    if (g.simbus && cfg.world_displace_after_reference)
      g.simbus->teleport(cfg.world_start_x_m, cfg.world_start_y_m, cfg.world_start_yaw_deg * M_PI / 180.0);
  } else {
    std::fprintf(stderr, "msvs run: %s%s%s; no reference until 'ref capture'\n", ref ? "reference " : "",
                 ref ? (cfg.reference_path + " refused: ").c_str() : "", st.error().message.c_str());
  }
}

Status compose_loop(RunGraph& g, const Clock& clock) {
  const RunConfig& cfg = g.cfg;
  g.can = std::make_unique<CanWorker>(*g.bus, base_config(cfg), clock);
  const CameraSettings cs{cfg.camera_exposure_ms, cfg.camera_gain, cfg.camera_frame_rate_hz};
  AutoExposureConfig ae;
  ae.enabled = cfg.camera_auto_exposure;
  ae.target = cfg.camera_ae_target;
  ae.deadband = cfg.camera_ae_deadband;
  ae.max_saturated = cfg.camera_ae_max_saturated;
  ae.min_ms = cfg.camera_ae_min_ms;
  ae.max_ms = cfg.camera_ae_max_ms;
  ae.settle_frames = cfg.camera_ae_settle_frames;
  if (auto st = validate(ae); !st) return bad_input("camera: " + st.error().message);
  g.cam =
      std::make_unique<CameraWorker>(*g.camera, g.cal, cs, static_cast<std::int64_t>(cfg.camera_late_after_ms * 1e6),
                                     cfg.camera_max_saturated, clock, cfg.camera_transport == "sim", ae);
  g.loop = std::make_unique<ServoLoop>(cfg, *g.cam, *g.can, *g.fusion);
  if (auto st = g.loop->init(); !st) return st;
  if (!cfg.telemetry_record.empty() || !cfg.telemetry_ws.empty()) {  // before a stored reference is installed
    g.loop->fused_tap().configure(cfg.telemetry_image_decimate);
    g.loop->reference_tap().configure(cfg.telemetry_image_decimate);
  } else if (!cfg.bridge_socket.empty() && cfg.bridge_image_hz > 0) {
    g.loop->fused_tap().configure(cfg.telemetry_image_decimate);  // the bridge's /msvs/fused_image
  }
  if (SimulatedCanBus* sb = g.simbus.get()) {
    g.loop->capture_pose = [sb](double& x, double& y, double& yaw) {
      const agilex::GroundTruth t = sb->truth();
      x = t.x_m;
      y = t.y_m;
      yaw = t.yaw_rad;
      return true;
    };
  }
  load_stored_reference(g);
  // The desk run: once the reference is captured, the base is carried to the start pose and the
  // light changes to the run's (world.illum).
  const bool relight = g.world && !cfg.world_illum.empty();
  if ((g.simbus && cfg.world_displace_after_reference) || relight) {
    SimulatedCanBus* sb = cfg.world_displace_after_reference ? g.simbus.get() : nullptr;
    WallWorld* wp = relight ? g.world.get() : nullptr;
    const RunConfig* c = &g.cfg;
    g.loop->on_reference_captured = [sb, wp, c] {
      if (sb != nullptr) sb->teleport(c->world_start_x_m, c->world_start_y_m, c->world_start_yaw_deg * M_PI / 180.0);
      if (auto il = parse_illumination(c->world_illum); wp != nullptr && il) wp->set_illumination(il.value());
    };
  }
  return ok_status();
}

Status compose_operator(RunGraph& g) {
  const RunConfig& cfg = g.cfg;
  if (!cfg.console_device.empty()) {
    if (auto st = g.console.open(cfg.console_device, cfg.console_pty_link, cfg.console_baud); !st) {
      // A missing serial adapter must not keep the robot's controller down; a pty is a test's.
      if (cfg.console_device == "pty") return st;
      std::fprintf(stderr, "msvs run: warning: %s (running without the console)\n", st.error().message.c_str());
    }
    if (!g.console.pty_path().empty()) std::fprintf(stderr, "msvs run: console on %s\n", g.console.pty_path().c_str());
  }
  if (!cfg.log_candump.empty()) {
    auto w = CandumpWriter::open(cfg.log_candump, g.bus->name());
    if (!w) return bad_input("log.candump: " + w.error().message);
    g.candump = std::move(w.value());
    g.can->enable_tap();
  }
  if (!cfg.log_telemetry_csv.empty()) {
    g.telemetry = std::fopen(cfg.log_telemetry_csv.c_str(), "w");
    if (g.telemetry == nullptr) return bad_input("log.telemetry_csv: cannot write '" + cfg.log_telemetry_csv + "'");
    std::fprintf(g.telemetry,
                 "t_s,cycle,state,iteration,rmse,goal_x_m,goal_y_m,goal_yaw_rad,v,w,boost,dt,capture_ms,"
                 "fusion_ms,servo_ms,command_ms,cycle_ms,safety\n");
  }
  return ok_status();
}

// The MCAP recorder and the live view (telemetry.*), with the run's metadata: the version, the
// resolved config, and the camera calibration as an attachment.
Status compose_telemetry(RunGraph& g, const Clock& clock) {
  const RunConfig& cfg = g.cfg;
  if (cfg.telemetry_record.empty() && cfg.telemetry_ws.empty()) return ok_status();
  TelemetryOptions o;
  o.record = cfg.telemetry_record;
  o.ws = cfg.telemetry_ws;
  o.ws_allow_remote = cfg.telemetry_ws_allow_remote;
  o.ws_client_queue_bytes = static_cast<std::size_t>(cfg.telemetry_ws_client_queue_kb) * 1024;
  o.image_decimate = cfg.telemetry_image_decimate;
  o.metadata["msvs"] = {{"version", MSVS_VERSION}, {"command", "msvs run"}, {"can", g.bus->name()}};
  o.metadata["config"] = {{"toml", dump_run_config(cfg)}};
  const Intrinsics k = run_intrinsics(cfg);
  o.attachments.push_back({"camera_calibration.toml", "application/toml",
                           format_toucan_calibration(g.cal) +
                               "\n# intrinsics of the fused image\n[intrinsics]\npx = " + std::to_string(k.px) +
                               "\npy = " + std::to_string(k.py) + "\nu0 = " + std::to_string(k.u0) +
                               "\nv0 = " + std::to_string(k.v0) + "\nwidth = " + std::to_string(k.width) +
                               "\nheight = " + std::to_string(k.height) + "\n"});
  timespec rt{};
  ::clock_gettime(CLOCK_REALTIME, &rt);
  const std::int64_t offset = static_cast<std::int64_t>(rt.tv_sec) * 1'000'000'000 + rt.tv_nsec - clock.now_ns();
  g.pub = std::make_unique<TelemetryPublisher>();
  if (Status st = g.pub->open(o, offset); !st) return st;
  if (!g.pub->previous_recording().empty())
    std::fprintf(stderr, "msvs run: the previous recording is kept as %s\n", g.pub->previous_recording().c_str());
  if (g.pub->live_port() != 0)
    std::fprintf(stderr, "msvs run: live view on ws://%s:%d (Foxglove WebSocket)\n",
                 cfg.telemetry_ws.substr(0, cfg.telemetry_ws.rfind(':')).c_str(), g.pub->live_port());
  return ok_status();
}

}  // namespace

Result<std::unique_ptr<RunGraph>> compose_run(const RunConfig& cfg, const Clock& clock) {
  auto g = std::make_unique<RunGraph>();
  g->cfg = cfg;
  if (auto st = compose_bus(*g, clock); !st) return st.error();
  if (auto st = compose_camera(*g, clock); !st) return st.error();
  if (auto st = compose_fusion_pool(*g); !st) return st.error();
  if (auto st = compose_loop(*g, clock); !st) return st.error();
  if (auto st = compose_operator(*g); !st) return st.error();
  if (auto st = compose_telemetry(*g, clock); !st) return st.error();
  if (!cfg.bridge_socket.empty())
    g->bridge = std::make_unique<BridgeServer>(
        BridgeOptions{cfg.bridge_socket, cfg.bridge_state_hz, cfg.bridge_cmd_vel_timeout_ms, cfg.bridge_max_rate_hz,
                      cfg.bridge_image_hz},
        *g->can, *g->loop, clock);
  return g;
}

Result<SimFusion> compose_sim_fusion(const std::string& method, const std::string& weights, const std::string& engine,
                                     const std::string& gradients, int threads) {
  SimFusion f;
  auto fusion = compose_fusion(method, weights, engine);
  if (!fusion) return fusion.error();
  f.fusion = std::move(fusion.value());
  f.pool = std::make_unique<ThreadPool>(threads);
  f.fusion->set_parallel(f.pool.get());
  if (gradients == "ae") {
    if (method != "lb") return bad_input("sim: --gradients ae needs --fusion lb");
    auto g = compose_gradient_encoders(weights, engine);
    if (!g) return g.error();
    f.grad_ae = std::move(g.value());
    f.grad_ae->set_parallel(f.pool.get());
  } else if (gradients != "computed") {
    return bad_input("sim: --gradients must be ae or computed");
  }
  return f;
}

}  // namespace msvs
