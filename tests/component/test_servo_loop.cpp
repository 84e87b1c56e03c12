// The servo loop as a component: a steppable clock, a frame source rendering the wall world at the
// pose of a kinematic base, fault-injecting fakes. The real SocketCAN + emulated base version of the
// closed loop is the HIL test (tests/hil/test_hil_loop.cpp).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include "config.hpp"
#include "fusion_factory.hpp"
#include "msvs/drivers/illumination.hpp"
#include "msvs/drivers/wall_world.hpp"
#include "servo_loop.hpp"

// Heap allocations counted per thread (the loop runs on the test's thread here).
namespace {
thread_local std::uint64_t g_allocs = 0;
}
void* operator new(std::size_t n) {
  ++g_allocs;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  ++g_allocs;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace msvs {
namespace {

constexpr std::int64_t kMs = 1'000'000;

struct StepClock final : Clock {
  std::int64_t t = 1'000 * kMs;
  [[nodiscard]] std::int64_t now_ns() const override { return t; }
};

// Unicycle with the commanded twist applied over each period (acceleration limits are the law's).
// Its odometry is the wheels' and its true motion differs by the configured errors
// (drivers/odometry_errors.hpp: the [world] defaults, as the emulated base's).
struct KinematicBase final : BaseCommander {
  BasePose2 pose;  // the truth
  BasePose2 odom;  // the dead reckoning the base reports
  double v = 0, w = 0;
  double v_rep = 0, w_rep = 0;  // the last reported velocities
  OdometryErrorModel model;
  bool ready = true;
  std::uint64_t nonzero_while_not_servoing = 0;
  void command(double v_mps, double w_radps, std::int64_t) override {
    v = v_mps;
    w = w_radps;
  }
  [[nodiscard]] BaseSnapshot snapshot(std::int64_t) const override {
    BaseSnapshot s;
    s.ready = ready;
    s.state = ready ? "READY" : "FAULT";
    s.v_measured = v_rep;
    s.w_measured = w_rep;
    s.odom_valid = true;
    s.odom_x = odom.x;
    s.odom_y = odom.y;
    s.odom_yaw = odom.yaw;
    return s;
  }
  void clear_errors(std::int64_t) override {}
  [[nodiscard]] std::optional<OdomSample> odometry_at(std::int64_t t) const override {
    if (!keep_history) return std::nullopt;
    return history.at(t, 1'000'000'000);
  }
  // The twist held over dt, sampled at the SCOUT MINI's 50 Hz feedback into the history.
  void advance(double dt, std::int64_t t0) {
    const int n = std::max(1, static_cast<int>(std::lround(dt / 0.02)));
    const double h = dt / n;
    for (int i = 0; i < n; ++i) {
      const auto t = t0 + static_cast<std::int64_t>((i + 1) * h * 1e9);
      double vt = 0, wt = 0;
      model.truth(v, w, t, vt, wt);
      const double ym = pose.yaw + 0.5 * wt * h;
      pose.x += vt * std::cos(ym) * h;
      pose.y += vt * std::sin(ym) * h;
      pose.yaw += wt * h;
      model.report(v, w, v_rep, w_rep);
      const double om = odom.yaw + 0.5 * w_rep * h;
      odom.x += v_rep * std::cos(om) * h;
      odom.y += v_rep * std::sin(om) * h;
      odom.yaw += w_rep * h;
      history.push({t, odom.x, odom.y, odom.yaw});
      truth_history.push({t, pose.x, pose.y, pose.yaw});
    }
  }
  bool keep_history = true;
  OdomHistory history;        // the odometry's, as the base reports it
  OdomHistory truth_history;  // where the base really was (the camera renders from it)
};

struct WorldFrames final : FrameSource {
  WallWorld* world = nullptr;
  const KinematicBase* base = nullptr;
  const StepClock* clock = nullptr;
  Cube cube;
  Mask valid;
  std::uint64_t seq = 0;
  bool dead = false;
  // Frames exposed this long before they reach the loop (the HIL VM's fusion stage is ~0.6 s): the
  // base's pose then, from its history.
  std::int64_t latency_ns = 0;
  std::optional<FrameRef> take_fresh() override {
    if (dead) return std::nullopt;
    BasePose2 p = base->pose;
    if (latency_ns > 0)
      if (auto o = base->truth_history.at(clock->t - latency_ns, 0)) p = {o->x, o->y, o->yaw};
    world->render(p, cube, valid);
    return FrameRef{&cube, clock->t - latency_ns, ++seq};
  }
};

// The paper's noise is seeded (7); MSVS_NOISE_SEED draws another realisation (sweeps by hand).
std::uint64_t noise_seed() {
  const char* s = std::getenv("MSVS_NOISE_SEED");
  return s != nullptr ? std::strtoull(s, nullptr, 10) : 7;
}

struct Rig {
  RunConfig cfg;
  StepClock clock;
  KinematicBase base;
  WorldFrames frames;
  std::unique_ptr<WallWorld> world;
  std::unique_ptr<Fusion> fusion;
  std::unique_ptr<ServoLoop> loop;
  std::optional<Illumination> run_light;  // the light once the reference is captured

  explicit Rig(const std::string& method, int size = 96, double noise_var = 0, double noise_mean = 0,
               const Illumination& illum_ref = {}) {
    cfg.camera_size = size;
    cfg.fusion_method = method;
    cfg.loop_autostart = true;
    cfg.loop_rate_hz = 10;
    cfg.loop_reference_frames = 1;  // one capture: a clean scene needs no averaging
    // The controller's plane distance is an estimate, 10 % off the wall's (1 m).
    cfg.servo_plane_distance_m = 1.1 * cfg.world_wall_distance_m;
    WallWorldConfig w;
    w.cam = run_intrinsics(cfg);
    w.bMc = camera_on_base(cfg.mount_forward_m, cfg.mount_lateral_m, cfg.mount_height_m);
    w.wall_distance_m = cfg.world_wall_distance_m;
    w.wall_width_m = cfg.world_wall_width_m;
    w.wall_height_m = cfg.world_wall_height_m;
    w.noise = {noise_mean, noise_var, noise_seed()};
    w.illum = illum_ref;
    world = std::move(WallWorld::create(w).value());
    frames.world = world.get();
    frames.base = &base;
    frames.clock = &clock;
  }
  void build() {
    base.model = OdometryErrorModel(emulator_config(cfg).odometry);
    fusion = std::move(compose_fusion(cfg.fusion_method, "", "auto").value());
    loop = std::make_unique<ServoLoop>(cfg, frames, base, *fusion);
    ASSERT_TRUE(loop->init().ok());
    loop->on_reference_captured = [this] {
      base.pose = {cfg.world_start_x_m, cfg.world_start_y_m, cfg.world_start_yaw_deg * M_PI / 180};
      if (run_light) world->set_illumination(*run_light);
    };
  }
  void step() {
    loop->cycle(clock);
    LogLine l;
    while (loop->log_ring().pop(l))
      if (std::getenv("MSVS_TRACE") != nullptr || std::getenv("MSVS_LOG") != nullptr) std::printf("log: %s\n", l.text);
    if (std::getenv("MSVS_TRACE") != nullptr) {
      LoopStatus s;
      LoopPerf p;
      loop->read_status(s, p);
      std::printf("%3llu %-10s rmse %.4f goal %+.4f %+.4f %+.3f cmd %+.3f %+.3f pose %+.4f %+.4f %+.3f valid %zu\n",
                  static_cast<unsigned long long>(s.cycle), to_string(s.state), s.rmse, s.goal(0), s.goal(1), s.goal(2),
                  s.command.v, s.command.w, base.pose.x, base.pose.y, base.pose.yaw, frames.valid.count());
    }
    const double dt = 1.0 / cfg.loop_rate_hz;
    base.advance(dt, clock.t);
    clock.t += static_cast<std::int64_t>(dt * 1e9);
  }
  int run_until(LoopState s, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i) {
      step();
      if (loop->state() == s) return i + 1;
    }
    return -1;
  }
  [[nodiscard]] double t_err() const { return std::hypot(base.pose.x, base.pose.y); }
  [[nodiscard]] double r_err_deg() const { return std::abs(base.pose.yaw) * 180 / M_PI; }
};

TEST(ServoLoop, ReachesTheGoalWhenNoSidewaysCorrectionIsNeeded) {
  // 0.3 m behind on the goal's axis: learned fusion with the paper's noise (0.05 / 0.020 per band).
  Rig r("lb", 96, 0.02, 0.05);
  r.cfg.world_start_x_m = -0.3;
  r.cfg.world_start_y_m = 0;
  r.cfg.world_start_yaw_deg = 0;
  r.cfg.loop_reference_frames = 30;
  r.build();
  const int n = r.run_until(LoopState::kConverged, 900);
  ASSERT_GT(n, 0) << "did not converge: at " << r.base.pose.x << " " << r.base.pose.y << " " << r.base.pose.yaw;
  EXPECT_LT(r.t_err(), 0.01);
  EXPECT_LT(r.r_err_deg(), 0.5);
  EXPECT_EQ(r.base.v, 0.0);  // CONVERGED commands zero
  std::printf("lb, noise 0.05/0.02, 0.3 m behind: converged in %d cycles, %.2f mm, %.3f deg\n", n, 1000 * r.t_err(),
              r.r_err_deg());
}

TEST(ServoLoop, FromTheHilStartTheReducedLawStopsInItsValley) {
  // 0.5 m behind, 0.1 m to the side, 10 degrees off: the forward error goes, the lateral offset is
  // traded for yaw (control/base_servo.hpp) and, without docking, the loop reports the law's fixed point.
  Rig r("mean");
  r.cfg.servo_dock = false;
  r.build();
  const int n = r.run_until(LoopState::kConverged, 900);
  ASSERT_GT(n, 0);
  // Most of the 0.5 m forward error goes (the valley's fixed point moves with the plane distance's
  // 10 % error and with the odometry's: 31 mm at the last measurement).
  EXPECT_LT(std::abs(r.base.pose.x), 0.05) << "the forward error must go";
  EXPECT_GT(std::abs(r.base.pose.y), 0.01) << "a lateral offset remains (2 DoF)";
  LoopStatus s;
  LoopPerf p;
  r.loop->read_status(s, p);
  EXPECT_LT(s.goal(1), -0.02) << "the planar estimate sees the goal to the right";
  std::printf("HIL start, mean fusion: fixed point after %d cycles: x %.1f mm, y %.1f mm, yaw %.2f deg\n", n,
              1000 * r.base.pose.x, 1000 * r.base.pose.y, r.base.pose.yaw * 180 / M_PI);
}

TEST(ServoLoop, FromTheHilStartDockingTakesOutTheLateralOffset) {
  // The same start; after the DVS law's fixed point the loop tracks the planar pose and backs off and
  // approaches along the goal's axis (control/docking.hpp). Learned fusion, the paper's noise.
  Rig r("lb", 96, 0.02, 0.05);
  r.cfg.loop_reference_frames = 30;
  r.build();
  const int n = r.run_until(LoopState::kConverged, 2000);
  ASSERT_GT(n, 0) << "did not converge: at " << r.base.pose.x << " " << r.base.pose.y << " " << r.base.pose.yaw;
  EXPECT_LT(r.t_err(), 0.01);
  EXPECT_LT(r.r_err_deg(), 0.5);
  std::printf("HIL start, lb, noise 0.05/0.02, docking: converged in %d cycles, %.2f mm, %.3f deg\n", n,
              1000 * r.t_err(), r.r_err_deg());
}

// From far away (1.5 m back, 0.4 m aside, turned 30 degrees towards the goal's side: the
// reference view is off-centre, small and seen at an angle, but in view): the first frame is
// registered globally (control/registration.hpp) and docking starts at once on that pose. Without
// the registration the DVS law diverges from here. Learned fusion, the paper's noise.
TEST(ServoLoop, FromFarAwayTheRegisteredStartDocks) {
  for (const double yaw_deg : {-30.0, 30.0}) {
    Rig r("lb", 128, 0.02, 0.05);
    r.cfg.loop_reference_frames = 30;
    r.cfg.world_start_x_m = -1.5;
    r.cfg.world_start_y_m = yaw_deg < 0 ? 0.4 : -0.4;
    r.cfg.world_start_yaw_deg = yaw_deg;
    r.build();
    const int n = r.run_until(LoopState::kConverged, 3000);
    ASSERT_GT(n, 0) << "did not converge: at " << r.base.pose.x << " " << r.base.pose.y << " " << r.base.pose.yaw;
    EXPECT_LT(r.t_err(), 0.005);
    EXPECT_LT(r.r_err_deg(), 0.3);
    std::printf("1.5 m back, %.1f m aside, %.0f deg: converged in %d cycles, %.2f mm, %.3f deg\n",
                r.cfg.world_start_y_m, yaw_deg, n, 1000 * r.t_err(), r.r_err_deg());
  }
}

// The desk robot's run (firmware/config/sim.toml: 128 px, learned fusion, the paper's noise, the HIL
// start) with the reference captured under 6500 K daylight and the run under another light, with
// servo.photometric = "normalised": a gain and bias per frame, and the tracker estimates the light
// that leaves (gain, bias, tone curve) jointly with the pose. Without the tracker's light estimate
// the exposure x0.5 run docked about 10 mm off (gain and bias only) or did not converge (none).
// (Exposure x2 saturates most of the view under the paper's clipped noise: docs/illumination.md.)
TEST(ServoLoop, UnderAChangedLightTheCompensatedRunConverges) {
  std::vector<std::string> lights = {"6500K,exposure=0.5", "4000K", "10000K"};
  if (const char* one = std::getenv("MSVS_LIGHT")) lights = {one};  // another light, by hand (docs/illumination.md)
  for (const std::string& s : lights) {
    const char* spec = s.c_str();
    const Illumination ref = parse_illumination("6500K").value();
    Rig r("lb", 128, 0.02, 0.05, ref);
    r.cfg.loop_reference_frames = 30;
    r.cfg.camera_max_saturated = 0.5;
    r.cfg.servo_photometric = "normalised";
    r.run_light = parse_illumination(spec).value();
    r.build();
    const int n = r.run_until(LoopState::kConverged, 1500);
    ASSERT_GT(n, 0) << spec << ": did not converge: at " << r.base.pose.x << " " << r.base.pose.y << " "
                    << r.base.pose.yaw;
    EXPECT_LT(r.t_err(), 0.01) << spec;
    EXPECT_LT(r.r_err_deg(), 1.0) << spec;
    std::printf("%s: converged in %d cycles, %.2f mm, %.3f deg\n", spec, n, 1000 * r.t_err(), r.r_err_deg());
  }
}

// After a restart: the reference captured by one process (saved as the operator thread does,
// reference.path) is loaded by the next, which servos to the same goal from elsewhere without a
// new capture. PCA fusion: its fit travels with the reference.
TEST(ServoLoop, AfterARestartTheSavedReferenceServosToTheSameGoal) {
  const std::string path = ::testing::TempDir() + "/msvs-ref-" + std::to_string(::getpid());
  {
    Rig a("pca", 96);
    a.build();
    ASSERT_GT(a.run_until(LoopState::kServoing, 20), 0);
    StoredReference ref;
    ASSERT_TRUE(a.loop->take_captured_reference(ref));
    EXPECT_FALSE(a.loop->take_captured_reference(ref)) << "once per capture";
    EXPECT_TRUE(ref.pose_known == false);
    ASSERT_TRUE(save_reference(path, ref).ok());
  }
  Rig b("pca", 96);
  b.cfg.loop_autostart = false;
  b.build();
  auto ref = load_reference(path);
  ASSERT_TRUE(ref.ok()) << ref.error().message;
  ASSERT_TRUE(b.loop->install_reference(ref.value()).ok());
  b.base.pose = {-0.3, 0.05, 5 * M_PI / 180};
  b.loop->post(Request::kStart);
  const int n = b.run_until(LoopState::kConverged, 2000);
  ASSERT_GT(n, 0) << "did not converge: at " << b.base.pose.x << " " << b.base.pose.y << " " << b.base.pose.yaw;
  EXPECT_LT(b.t_err(), 0.01);
  EXPECT_LT(b.r_err_deg(), 0.5);
  std::printf("restarted with the saved reference: converged in %d cycles, %.2f mm, %.3f deg\n", n, 1000 * b.t_err(),
              b.r_err_deg());
  // A reference made with another fusion or size is refused, by what differs.
  Rig c("mean", 96);
  c.build();
  auto st = c.loop->install_reference(ref.value());
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().message, "it was made with fusion 'pca', the configuration's is 'mean'");
  std::remove(path.c_str());
}

// The HIL VM's settings (tests/hil/hil.toml): 1.25 Hz, the reference of 20 captures, the loop's
// convergence test inside the acceptance.
void vm_rate(RunConfig& c) {
  c.loop_rate_hz = 1.25;
  c.loop_reference_frames = 20;
  c.servo_dock_back_off_max_m = 0.35;
  c.loop_converge_t_m = 0.005;
  c.loop_converge_r_deg = 0.25;
}

TEST(ServoLoop, DockingAtTheHilVmsSlowRate) {
  // The HIL VM's 1.25 Hz: the docking prediction comes from the base's odometry, not velocity x dt.
  Rig r("lb", 96, 0.02, 0.05);
  vm_rate(r.cfg);
  r.build();
  const int n = r.run_until(LoopState::kConverged, 1500);
  ASSERT_GT(n, 0) << "did not converge: at " << r.base.pose.x << " " << r.base.pose.y << " " << r.base.pose.yaw;
  EXPECT_LT(r.t_err(), 0.01);
  EXPECT_LT(r.r_err_deg(), 0.5);
  std::printf("1.25 Hz, lb, noise, docking: converged in %d cycles, %.2f mm, %.3f deg\n", n, 1000 * r.t_err(),
              r.r_err_deg());
}

// As in the HIL VM: 1.25 Hz and every frame 0.6 s old when the loop gets it. The measured pose is
// referred to the frame's exposure with the base's odometry history, and the command to now.
TEST(ServoLoop, DockingWithFrameLatencyAtTheVmsRate) {
  Rig r("lb", 96, 0.02, 0.05);
  vm_rate(r.cfg);
  r.frames.latency_ns = 600 * kMs;
  r.cfg.safety_frame_stale_ms = 2500;  // as hil.toml: frames are old by design here
  r.build();
  const int n = r.run_until(LoopState::kConverged, 1500);
  ASSERT_GT(n, 0) << "did not converge: at " << r.base.pose.x << " " << r.base.pose.y << " " << r.base.pose.yaw;
  // Referred to the exposure the estimate is unbiased: the truth ends inside the loop's own 5 mm
  // (plus noise). Without the history (the motion between cycles instead) it ended at 9.3 mm.
  EXPECT_LT(r.t_err(), 0.007);
  EXPECT_LT(r.r_err_deg(), 0.5);
  std::printf("1.25 Hz, 0.6 s frame latency, lb, noise, docking: converged in %d cycles, %.2f mm, %.3f deg\n", n,
              1000 * r.t_err(), r.r_err_deg());
}

TEST(OdomHistory, InterpolatesHoldsAndRefusesOutsideItsSpan) {
  OdomHistory h;
  EXPECT_FALSE(h.at(0));
  h.push({1000, 0, 0, 0});
  h.push({2000, 1, 2, 0.5});
  h.push({2000, 9, 9, 9});  // time must advance: ignored
  ASSERT_EQ(h.size(), 2u);
  auto m = h.at(1500);
  ASSERT_TRUE(m);
  EXPECT_DOUBLE_EQ(m->x, 0.5);
  EXPECT_DOUBLE_EQ(m->y, 1.0);
  EXPECT_DOUBLE_EQ(m->yaw, 0.25);
  EXPECT_FALSE(h.at(999)) << "before the history";
  ASSERT_TRUE(h.at(2050, 100));
  EXPECT_DOUBLE_EQ(h.at(2050, 100)->x, 1.0) << "held: the next feedback has not come yet";
  EXPECT_FALSE(h.at(2200, 100)) << "too far past the newest sample";
  for (int i = 0; i < 1000; ++i) h.push({3000 + i * 10, static_cast<double>(i), 0, 0});
  EXPECT_EQ(h.size(), OdomHistory::kCapacity);
  EXPECT_FALSE(h.at(2000)) << "overwritten";
  EXPECT_DOUBLE_EQ(h.at(3000 + 995 * 10 + 5)->x, 995.5);
}

TEST(ServoLoop, NoHeapAllocationPerCycle) {
  // Brightness constancy, and the compensation with the saturation mask and the tracker's light.
  for (const char* photometric : {"none", "normalised"}) {
    SCOPED_TRACE(photometric);
    Rig r("lb", 64);
    r.cfg.servo_photometric = photometric;
    r.build();
    for (int i = 0; i < 20; ++i) r.step();  // reference, first frames: buffers sized
    ASSERT_EQ(r.loop->state(), LoopState::kServoing);
    const std::uint64_t before = g_allocs;
    for (int i = 0; i < 100; ++i) r.step();
    EXPECT_EQ(g_allocs - before, 0u) << "operator new called in the cycle";
    EXPECT_EQ(r.loop->perf().cycles, 120u);
    // The docking phase (tracker + manoeuvre) too.
    LoopStatus s;
    LoopPerf p;
    for (int i = 0; i < 400 && !s.docking; ++i) {
      r.step();
      r.loop->read_status(s, p);
    }
    ASSERT_TRUE(s.docking);
    r.step();
    const std::uint64_t before_dock = g_allocs;
    for (int i = 0; i < 50; ++i) r.step();
    EXPECT_EQ(g_allocs - before_dock, 0u) << "operator new called in a docking cycle";
  }
}

TEST(ServoLoop, StaleCameraFaultsWithZeroCommand) {
  Rig r("mean");
  r.cfg.safety_frame_stale_ms = 300;
  r.build();
  for (int i = 0; i < 10; ++i) r.step();
  ASSERT_EQ(r.loop->state(), LoopState::kServoing);
  r.frames.dead = true;
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kServoing);  // one frameless cycle is tolerated
  int cycles = 0;
  while (r.loop->state() == LoopState::kServoing && cycles < 20) {
    r.step();
    ++cycles;
  }
  EXPECT_EQ(r.loop->state(), LoopState::kFault);
  EXPECT_LE(cycles, 4);  // 300 ms at 10 Hz
  EXPECT_EQ(r.base.v, 0.0);
  EXPECT_EQ(r.base.w, 0.0);
  LoopStatus s;
  LoopPerf p;
  r.loop->read_status(s, p);
  EXPECT_NE(std::string(s.fault_text).find("camera-stale"), std::string::npos) << s.fault_text;
  // Clear needs the cause gone; then start resumes.
  r.frames.dead = false;
  r.loop->post(Request::kClear);
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kIdle);
  r.loop->post(Request::kStart);
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kServoing);
  EXPECT_GE(p.no_frame, 3u);
}

TEST(ServoLoop, BaseFaultStopsServoing) {
  Rig r("mean");
  r.build();
  for (int i = 0; i < 5; ++i) r.step();
  ASSERT_EQ(r.loop->state(), LoopState::kServoing);
  r.base.ready = false;
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kFault);
  EXPECT_EQ(r.base.v, 0.0);
}

TEST(ServoLoop, DivergenceFaults) {
  // A reference that the scene cannot match: start far off with the law pushing the wrong way
  // (negative gains are refused by the schema, so the scene moves instead).
  Rig r("mean");
  r.cfg.safety_divergence_cycles = 5;
  r.build();
  for (int i = 0; i < 5; ++i) r.step();
  ASSERT_EQ(r.loop->state(), LoopState::kServoing);
  int n = 0;
  while (r.loop->state() == LoopState::kServoing && n < 100) {
    r.base.pose.x -= 0.03;  // something drags the robot away
    r.base.pose.yaw += 0.01;
    r.step();
    ++n;
  }
  EXPECT_EQ(r.loop->state(), LoopState::kFault);
  LoopStatus s;
  LoopPerf p;
  r.loop->read_status(s, p);
  EXPECT_NE(std::string(s.fault_text).find("divergence"), std::string::npos) << s.fault_text;
}

TEST(ServoLoop, OperatorRequestsAndLiveParameters) {
  Rig r("mean");
  r.cfg.loop_autostart = false;
  r.build();
  r.loop->post(Request::kStart);
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kIdle) << "start without a reference is refused";
  r.loop->post(Request::kRefCapture);
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kIdle);
  r.loop->post(Request::kStart);
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kServoing);
  r.loop->post(Request::kEstop);
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kStopped);
  EXPECT_EQ(r.base.v, 0.0);
  r.loop->post(Request::kStart);
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kStopped) << "e-stop is latched";
  EXPECT_FALSE(r.loop->post_param("servo.v_max", "-1").ok());
  EXPECT_FALSE(r.loop->post_param("loop.rate_hz", "20").ok()) << "not live";
  EXPECT_FALSE(r.loop->post_param("servo.vmax", "0.1").ok());
  ASSERT_TRUE(r.loop->post_param("servo.v_max", "0.05").ok());
  r.loop->post(Request::kClear);
  r.loop->post(Request::kStart);
  r.step();
  EXPECT_EQ(r.loop->state(), LoopState::kServoing);
  EXPECT_EQ(r.loop->config_copy().servo_v_max, 0.05);
  for (int i = 0; i < 30; ++i) {
    r.step();
    EXPECT_LE(std::abs(r.base.v), 0.05 + 1e-12);
  }
}

TEST(FixedRate, SkipsMissedPeriodsInsteadOfBursting) {
  Rig r("mean");
  r.cfg.loop_autostart = false;
  r.build();
  struct SlowSleeper final : Sleeper {
    StepClock* c;
    int calls = 0;
    void sleep_until(std::int64_t t) override {
      ++calls;
      // Every 5th cycle takes 350 ms instead of sleeping to the 100 ms deadline.
      c->t = calls % 5 == 0 ? c->t + 350 * kMs : std::max(c->t, t);
    }
  } sl;
  sl.c = &r.clock;
  std::atomic<bool> stop{false};
  const std::int64_t t0 = r.clock.t;
  const RateStats st = run_fixed_rate(*r.loop, r.clock, sl, 10, 20, stop, {});
  EXPECT_EQ(st.cycles, 20u);
  EXPECT_GT(st.slips, 0u);
  // Wake-ups stay on the 100 ms grid (absolute deadlines).
  EXPECT_EQ((r.clock.t - t0) % (100 * kMs), 0);
  EXPECT_EQ(r.loop->perf().slips, st.slips);
}

}  // namespace
}  // namespace msvs
