#include "run.hpp"

#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <mutex>
#include <sstream>
#include <thread>

#include "config.hpp"
#include "console.hpp"
#include "console_verbs.hpp"
#include "fusion_factory.hpp"
#include "msvs/drivers/agilex_base.hpp"
#include "msvs/drivers/camera_sources.hpp"
#include "msvs/drivers/shm_ring.hpp"
#include "msvs/drivers/sim_can_bus.hpp"
#include "msvs/drivers/socketcan.hpp"
#include "msvs/drivers/thread_pool.hpp"
#include "msvs/drivers/toucan.hpp"
#include "msvs/drivers/v4l2_camera.hpp"
#include "msvs/drivers/wall_world.hpp"
#include "msvs_version.hpp"
#include "reference_store.hpp"
#include "servo_loop.hpp"
#include "thread_class.hpp"

namespace msvs {

bool sd_notify_send(const std::string& state) {
  const char* path = std::getenv("NOTIFY_SOCKET");
  if (path == nullptr || path[0] == 0) return false;
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  const std::size_t n = std::strlen(path);
  if (n >= sizeof a.sun_path) return false;
  std::memcpy(a.sun_path, path, n);
  if (a.sun_path[0] == '@') a.sun_path[0] = 0;  // abstract namespace
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  const auto len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + n);
  const bool ok = ::sendto(fd, state.data(), state.size(), MSG_NOSIGNAL, reinterpret_cast<sockaddr*>(&a), len) ==
                  static_cast<ssize_t>(state.size());
  ::close(fd);
  return ok;
}

namespace {

class LinuxSleeper final : public Sleeper {
 public:
  void sleep_until(std::int64_t t) override {
    timespec ts{static_cast<time_t>(t / 1'000'000'000), static_cast<long>(t % 1'000'000'000)};
    while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
  }
};

// The SCOUT MINI driver on its own thread; the loop hands over commands and reads snapshots.
class CanWorker final : public BaseCommander {
 public:
  CanWorker(CanBus& bus, const agilex::BaseConfig& cfg, const Clock& clock) : bus_(bus), base_(cfg), clock_(clock) {
    out_.reserve(16);
  }
  ~CanWorker() override { stop(); }
  // The thread runs in `cls` (thread_class.hpp): SCHED_FIFO above the loop where allowed, so the
  // 50 Hz commands, the feedback freshness and the command-age cut-off never wait for a fusion stage.
  void start(const ThreadClass& cls) {
    base_.start(clock_.now_ns());
    t_ = std::thread([this, cls] {
      if (const std::string w = apply_thread_class(cls); !w.empty())
        std::fprintf(stderr, "msvs run: warning: %s\n", w.c_str());
      sched_ = describe_current_thread();
      started_ = true;
      run();
    });
    while (!started_) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  // The thread's scheduling as granted (after start()).
  [[nodiscard]] const std::string& sched() const { return sched_; }
  void stop() {
    stop_ = true;
    if (t_.joinable()) t_.join();
  }
  void command(double v, double w, std::int64_t now) override {
    std::lock_guard<std::mutex> l(m_);
    base_.set_command(v, w, now);
  }
  [[nodiscard]] BaseSnapshot snapshot(std::int64_t) const override {
    std::lock_guard<std::mutex> l(m_);
    BaseSnapshot s;
    s.ready = base_.state() == agilex::BaseState::kReady;
    s.state = agilex::to_string(base_.state());
    s.faults = base_.faults();
    s.v_measured = base_.feedback().motion.linear_mps;
    s.w_measured = base_.feedback().motion.angular_radps;
    s.v_sent = base_.last_sent().linear_mps;
    s.w_sent = base_.last_sent().angular_radps;
    s.odom_valid = odom_t_ > 0;
    s.odom_x = ox_;
    s.odom_y = oy_;
    s.odom_yaw = oyaw_;
    return s;
  }
  void clear_errors(std::int64_t now) override {
    std::lock_guard<std::mutex> l(m_);
    base_.clear_errors(now);
  }
  [[nodiscard]] std::optional<OdomSample> odometry_at(std::int64_t t) const override {
    std::lock_guard<std::mutex> l(m_);
    return history_.at(t);
  }
  [[nodiscard]] std::uint64_t heartbeat() const { return beat_.load(); }
  // The bus tap (log.candump): every frame sent and received, for the log thread to drain.
  void enable_tap() { tap_on_ = true; }
  SpscRing<CanRx, 4096>& tap() { return tap_; }
  [[nodiscard]] const std::string& error() const { return err_; }
  std::string report() const {
    const CanStats s = bus_.stats();
    std::lock_guard<std::mutex> l(m_);
    const agilex::BaseCounters& c = base_.counters();
    std::ostringstream o;
    o << "bus " << bus_.name() << ": tx " << s.tx << " tx_full " << s.tx_full << " rx " << s.rx << " errors "
      << s.errors << " overflow " << s.overflow << " bus_off " << s.bus_off << " io_errors " << s.io_errors << "\n"
      << "base " << agilex::to_string(base_.state()) << " faults [" << agilex::fault_names(base_.faults())
      << "]: frames " << c.frames << " decoded " << c.decoded << " unknown_id " << c.unknown_id << " bad_dlc "
      << c.bad_dlc << " bad_format " << c.bad_format << " motion_sent " << c.motion_sent << " fault_entries "
      << c.fault_entries << "\n"
      << "last sent v " << base_.last_sent().linear_mps << " m/s w " << base_.last_sent().angular_radps
      << " rad/s; measured v " << base_.feedback().motion.linear_mps << " w " << base_.feedback().motion.angular_radps;
    return o.str();
  }

 private:
  void run() {
    while (!stop_) {
      // What is already queued first (up to a bound, so a flood cannot hold the commands back): a
      // thread the OS delayed past a feedback deadline must not judge the feedback stale while the
      // frames wait in its socket.
      for (int k = 0; k < 256 && take(clock_.now_ns()); ++k) {
      }
      std::int64_t wake = 0;
      {
        std::lock_guard<std::mutex> l(m_);
        const std::int64_t now = clock_.now_ns();
        out_.clear();
        base_.poll(now, out_);
        base_.on_bus(bus_.stats(), now);
        wake = std::min(base_.next_deadline(), now + 20'000'000);
      }
      for (const CanFrame& f : out_) {
        auto r = bus_.send(f, clock_.now_ns() + 5'000'000);
        if (!r) err_ = r.error().message;
        if (tap_on_ && r && *r == SendOutcome::kSent) tap_.push(CanRx{f, realtime_ns(), clock_.now_ns()});
      }
      while (clock_.now_ns() < wake && take(wake)) {
      }
      beat_.fetch_add(1);
    }
    // Leaving: the last word on the bus is a zero command.
    std::lock_guard<std::mutex> l(m_);
    base_.set_command(0, 0, clock_.now_ns());
    out_.clear();
    base_.poll(clock_.now_ns() + base_.config().command_period_ns, out_);
    for (const CanFrame& f : out_) (void)bus_.send(f, clock_.now_ns() + 5'000'000);
  }

  // One received frame (waiting until `deadline` at most) into the driver; false when none came.
  bool take(std::int64_t deadline) {
    auto rx = bus_.receive(deadline);
    if (!rx) {
      err_ = rx.error().message;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      return false;
    }
    if (!rx->has_value()) return false;
    if (tap_on_) tap_.push(**rx);
    std::lock_guard<std::mutex> l(m_);
    base_.on_frame(**rx);
    if ((*rx)->frame.id == agilex::kIdMotionState && !(*rx)->frame.error) integrate((*rx)->mono_time_ns);
    return true;
  }

  // Dead reckoning on the base's motion-state feedback (midpoint heading), under m_.
  void integrate(std::int64_t t) {
    const double v = base_.feedback().motion.linear_mps, w = base_.feedback().motion.angular_radps;
    if (odom_t_ > 0 && t > odom_t_) {
      const double dt = std::min(static_cast<double>(t - odom_t_) * 1e-9, 0.1);
      const double ym = oyaw_ + 0.5 * w * dt;
      ox_ += v * std::cos(ym) * dt;
      oy_ += v * std::sin(ym) * dt;
      oyaw_ += w * dt;
    }
    odom_t_ = t;
    history_.push({t, ox_, oy_, oyaw_});
  }
  std::int64_t odom_t_ = 0;
  double ox_ = 0, oy_ = 0, oyaw_ = 0;
  OdomHistory history_;

  CanBus& bus_;
  agilex::ScoutMiniBase base_;
  const Clock& clock_;
  mutable std::mutex m_;
  std::vector<CanFrame> out_;
  std::thread t_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> beat_{0};
  std::string err_;
  std::string sched_;
  std::atomic<bool> started_{false};
  bool tap_on_ = false;
  SpscRing<CanRx, 4096> tap_;
};

// Camera thread: grab -> health -> demosaic into a triple buffer; the loop takes the newest.
class CameraWorker final : public FrameSource {
 public:
  CameraWorker(RawCamera& cam, const ToucanCalibration& cal, const CameraSettings& s, std::int64_t late_ns,
               double max_sat, const Clock& clock, bool pace)
      : svc_(cam, cal, s, late_ns, max_sat),
        clock_(clock),
        period_ns_(static_cast<std::int64_t>(1e9 / s.frame_rate_hz)),
        pace_(pace) {}
  ~CameraWorker() override { stop(); }
  void start() {
    t_ = std::thread([this] { run(); });
  }
  void stop() {
    stop_ = true;
    if (t_.joinable()) t_.join();
  }
  std::optional<FrameRef> take_fresh() override {
    if ((latest_.load(std::memory_order_acquire) & kFresh) == 0) return std::nullopt;
    read_ = latest_.exchange(read_, std::memory_order_acq_rel) & 3;
    return FrameRef{&buf_[static_cast<std::size_t>(read_)], stamp_[static_cast<std::size_t>(read_)],
                    seq_[static_cast<std::size_t>(read_)]};
  }
  [[nodiscard]] std::uint64_t frames() const { return frames_.load(); }
  [[nodiscard]] std::int64_t last_frame_ns() const { return last_ns_.load(); }
  std::string report() const {
    std::lock_guard<std::mutex> l(m_);
    std::ostringstream o;
    o << "camera: frames " << h_.frames << " good " << h_.good << " dropped " << h_.dropped << " duplicated "
      << h_.duplicated << " truncated " << h_.truncated << " late " << h_.late << " saturated " << h_.saturated
      << " reconnects " << h_.reconnects << " transport_errors " << st_.transport_errors
      << (st_.connected ? " connected" : " disconnected");
    if (!st_.last_error.empty()) o << "\nlast error: " << st_.last_error;
    return o.str();
  }

 private:
  static constexpr int kFresh = 4;
  void run() {
    std::int64_t next = clock_.now_ns();
    while (!stop_) {
      const std::int64_t now = clock_.now_ns();
      auto r = svc_.next(buf_[static_cast<std::size_t>(write_)], now, now + 100'000'000);
      const bool good = r.ok() && *r;
      if (good) {
        stamp_[static_cast<std::size_t>(write_)] = svc_.last_frame().timestamp_ns;
        seq_[static_cast<std::size_t>(write_)] = svc_.last_frame().sequence;
        write_ = latest_.exchange(write_ | kFresh, std::memory_order_acq_rel) & 3;
        frames_.fetch_add(1);
        last_ns_.store(clock_.now_ns());
      }
      {
        std::lock_guard<std::mutex> l(m_);
        h_ = svc_.health();
        st_ = svc_.status();
        if (!r.ok()) st_.last_error = r.error().message;
      }
      if (pace_) {
        next += period_ns_;
        const std::int64_t t = clock_.now_ns();
        if (next < t) next = t;
        std::this_thread::sleep_for(std::chrono::nanoseconds(next - t));
      } else if (!good && !svc_.status().connected) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));  // reconnect back-off
      }
    }
  }

  CameraService svc_;
  const Clock& clock_;
  std::int64_t period_ns_;
  bool pace_;
  std::array<Cube, 3> buf_;
  std::array<std::int64_t, 3> stamp_{};
  std::array<std::uint64_t, 3> seq_{};
  int write_ = 0, read_ = 1;
  std::atomic<int> latest_{2};
  std::atomic<std::uint64_t> frames_{0};
  std::atomic<std::int64_t> last_ns_{-1};
  mutable std::mutex m_;
  FrameHealthCounters h_{};
  CameraServiceStatus st_{};
  std::thread t_;
  std::atomic<bool> stop_{false};
};

const char* level_name(int l) {
  static const char* const n[] = {"error", "warn", "info", "debug"};
  return l >= 0 && l < 4 ? n[l] : "?";
}

}  // namespace

int cmd_run(const RunCli& cli) {
  auto loaded = load_run_config(cli.config);
  if (!loaded) {
    std::fprintf(stderr, "msvs run: %s\n", loaded.error().message.c_str());
    return 2;
  }
  RunConfig cfg = loaded.value();
  if (cli.check_config) {
    std::printf("%s", dump_run_config(cfg).c_str());
    std::fprintf(stderr, "msvs run: %s: configuration valid\n", cli.config.c_str());
    return 0;
  }
  auto fail = [](const Error& e) {
    std::fprintf(stderr, "msvs run: %s\n", e.message.c_str());
    return exit_code(e);
  };
  LinuxClock clock;

  // Signals are taken by the main thread only (sigtimedwait below).
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGINT);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  // CAN: SocketCAN, or the emulated base in-process.
  std::unique_ptr<SimulatedCanBus> simbus;
  std::unique_ptr<SocketCan> sock;
  CanBus* bus = nullptr;
  if (cfg.can_interface == "sim") {
    simbus = std::make_unique<SimulatedCanBus>(clock);
    bus = simbus.get();
  } else {
    auto s = SocketCan::open(cfg.can_interface);
    if (!s) return fail(s.error());
    sock = std::move(s.value());
    bus = sock.get();
  }
  agilex::BaseConfig bcfg;
  bcfg.control_mode_dlc = static_cast<std::uint8_t>(cfg.can_control_mode_dlc);
  bcfg.stale_periods = cfg.can_stale_periods;
  bcfg.limits.max_linear_mps = cfg.servo_v_max;
  bcfg.limits.max_angular_radps = cfg.servo_w_max;
  // A loop command must outlive a few loop periods before the driver treats it as zero.
  bcfg.command_max_age_ns = std::max<std::int64_t>(200'000'000, static_cast<std::int64_t>(3e9 / cfg.loop_rate_hz));

  // Camera: calibration and transport.
  ToucanCalibration cal = simulated_toucan_calibration(cfg.camera_size, 12);
  if (!cfg.camera_calibration.empty()) {
    auto c = load_toucan_calibration(cfg.camera_calibration);
    if (!c) return fail(c.error());
    cal = std::move(c.value());
  }
  std::unique_ptr<WallWorld> world;
  std::unique_ptr<RawCamera> camera;
  Cube render_cube;
  Mask render_mask;
  if (cfg.camera_transport == "sim") {
    const WallWorldConfig w = wall_world_config(cfg);
    auto wr = WallWorld::create(w);
    if (!wr) return fail(wr.error());
    world = std::move(wr.value());
    SimulatedCanBus* sb = simbus.get();
    WallWorld* wp = world.get();
    camera = std::make_unique<SimulatedToucanCamera>(
        cal,
        [sb, wp, &render_mask](Cube& c) {
          const agilex::GroundTruth t = sb->truth();
          wp->render({t.x_m, t.y_m, t.yaw_rad}, c, render_mask);
          return ok_status();
        },
        clock);
  } else if (cfg.camera_transport == "shm") {
    camera = std::make_unique<ShmRingCamera>(cfg.camera_ring, clock);
  } else if (cfg.camera_transport == "v4l2") {
    V4l2Options vo;
    vo.device = cfg.camera_device;
    vo.pixel_format = cfg.camera_pixel_format;
    vo.width = cal.width;
    vo.height = cal.height;
    vo.bits = cal.bit_depth;
    camera = std::make_unique<V4l2Camera>(vo, clock);
  } else {
    auto r = ReplayCamera::open(cfg.camera_replay_files, cal, clock, true);
    if (!r) return fail(r.error());
    camera = std::move(r.value());
  }
  const CameraSettings cs{cfg.camera_exposure_ms, cfg.camera_gain, cfg.camera_frame_rate_hz};

  // Fusion on a fixed pool created now.
  auto fusion = compose_fusion(cfg.fusion_method, cfg.fusion_weights, cfg.fusion_engine);
  if (!fusion) return fail(fusion.error());
  // Thread classes (thread_class.hpp): CAN above the loop, both above fusion, whose workers do all
  // its work (the loop thread only waits for them) and by default leave one CPU to the others.
  const int cpus = usable_cpus();
  ThreadClass loop_cls{"loop", cfg.loop_rt_priority, 0, parse_cpu_list(cfg.loop_cpus, "loop.cpus").value()};
  ThreadClass can_cls{"can",
                      cfg.can_rt_priority > 0    ? cfg.can_rt_priority
                      : cfg.loop_rt_priority > 0 ? std::min(cfg.loop_rt_priority + 1, 99)
                                                 : 0,
                      0, parse_cpu_list(cfg.can_cpus, "can.cpus").value()};
  ThreadClass fusion_cls{"fusion", 0, cfg.fusion_nice, parse_cpu_list(cfg.fusion_cpus, "fusion.cpus").value()};
  const int fusion_threads = fusion_pool_threads(cfg.fusion_threads, cpus);
  if (cpus > 1 && fusion_threads >= cpus)
    std::fprintf(stderr,
                 "msvs run: note: fusion.threads = %d on %d CPUs: fusion may keep every core busy (it still "
                 "runs below the loop and CAN threads)\n",
                 fusion_threads, cpus);
  std::mutex fusion_sched_m;
  std::string fusion_sched;
  ThreadPoolOptions popt;
  popt.caller_works = false;
  popt.on_start = [&](int worker) {
    const std::string w = apply_thread_class(fusion_cls);
    std::lock_guard<std::mutex> l(fusion_sched_m);
    if (!w.empty()) std::fprintf(stderr, "msvs run: warning: %s\n", w.c_str());
    if (worker == 0) fusion_sched = describe_current_thread();
  };
  ThreadPool pool(fusion_threads, popt);
  fusion.value()->set_parallel(&pool);

  CanWorker can(*bus, bcfg, clock);
  CameraWorker cam(*camera, cal, cs, static_cast<std::int64_t>(cfg.camera_late_after_ms * 1e6),
                   cfg.camera_max_saturated, clock, cfg.camera_transport == "sim");
  ServoLoop loop(cfg, cam, can, *fusion.value());
  if (auto st = loop.init(); !st) return fail(st.error());
  if (simbus) {
    SimulatedCanBus* sb = simbus.get();
    loop.capture_pose = [sb](double& x, double& y, double& yaw) {
      const agilex::GroundTruth t = sb->truth();
      x = t.x_m;
      y = t.y_m;
      yaw = t.yaw_rad;
      return true;
    };
  }
  // The reference kept across restarts: loaded now; a damaged or mismatched one is refused by name
  // and the service stays IDLE without a reference (the operator captures a new one).
  if (!cfg.reference_path.empty() && ::access(cfg.reference_path.c_str(), F_OK) == 0) {
    auto ref = load_reference(cfg.reference_path);
    const Status st = ref ? loop.install_reference(ref.value()) : Status(ref.error());
    if (st) {
      std::fprintf(stderr, "msvs run: reference loaded from %s (%s, %dx%d)\n", cfg.reference_path.c_str(),
                   ref->method.c_str(), ref->fused.width(), ref->fused.height());
      // Simulated hardware: a restarted robot is not where it captured the reference.
      if (simbus && cfg.world_displace_after_reference)
        simbus->teleport(cfg.world_start_x_m, cfg.world_start_y_m, cfg.world_start_yaw_deg * M_PI / 180.0);
    } else {
      std::fprintf(stderr, "msvs run: %s%s%s; no reference until 'ref capture'\n", ref ? "reference " : "",
                   ref ? (cfg.reference_path + " refused: ").c_str() : "", st.error().message.c_str());
    }
  }
  if (simbus && cfg.world_displace_after_reference) {
    SimulatedCanBus* sb = simbus.get();
    loop.on_reference_captured = [sb, &cfg] {
      sb->teleport(cfg.world_start_x_m, cfg.world_start_y_m, cfg.world_start_yaw_deg * M_PI / 180.0);
    };
  }

  Console console;
  if (!cfg.console_device.empty()) {
    if (auto st = console.open(cfg.console_device, cfg.console_pty_link, cfg.console_baud); !st) {
      // A missing serial adapter must not keep the robot's controller down; a pty is a test's.
      if (cfg.console_device == "pty") return fail(st.error());
      std::fprintf(stderr, "msvs run: warning: %s (running without the console)\n", st.error().message.c_str());
    }
    if (!console.pty_path().empty()) std::fprintf(stderr, "msvs run: console on %s\n", console.pty_path().c_str());
  }
  std::unique_ptr<CandumpWriter> candump;
  if (!cfg.log_candump.empty()) {
    auto w = CandumpWriter::open(cfg.log_candump, bus->name());
    if (!w) return fail(bad_input("log.candump: " + w.error().message));
    candump = std::move(w.value());
    can.enable_tap();
  }
  std::FILE* telemetry = nullptr;
  if (!cfg.log_telemetry_csv.empty()) {
    telemetry = std::fopen(cfg.log_telemetry_csv.c_str(), "w");
    if (telemetry == nullptr) return fail(bad_input("log.telemetry_csv: cannot write '" + cfg.log_telemetry_csv + "'"));
    std::fprintf(telemetry,
                 "t_s,cycle,state,iteration,rmse,goal_x_m,goal_y_m,goal_yaw_rad,v,w,boost,dt,capture_ms,"
                 "fusion_ms,servo_ms,command_ms,cycle_ms,safety\n");
  }

  // Memory: lock when it cannot starve later allocations (privileged, or no limit).
  if (cfg.loop_lock_memory) {
    rlimit rl{};
    (void)getrlimit(RLIMIT_MEMLOCK, &rl);
    if (geteuid() == 0 || rl.rlim_cur == RLIM_INFINITY) {
      if (::mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        std::fprintf(stderr, "msvs run: warning: mlockall failed: %s\n", std::strerror(errno));
    } else {
      std::fprintf(stderr, "msvs run: warning: memory not locked (RLIMIT_MEMLOCK %llu bytes; the unit sets infinity)\n",
                   static_cast<unsigned long long>(rl.rlim_cur));
    }
  }

  can.start(can_cls);
  cam.start();
  std::atomic<bool> stop{false}, loop_done{false};
  RateStats rate{};
  std::thread loop_thread([&] {
    if (const std::string w = apply_thread_class(loop_cls); !w.empty())
      std::fprintf(stderr, "msvs run: warning: %s\n", w.c_str());
    {
      const std::string d = describe_current_thread();
      std::lock_guard<std::mutex> l(fusion_sched_m);
      std::fprintf(stderr, "msvs run: threads: can %s; loop %s; fusion %d x %s\n", can.sched().c_str(), d.c_str(),
                   fusion_threads, fusion_sched.c_str());
    }
    LinuxSleeper sleeper;
    rate = run_fixed_rate(loop, clock, sleeper, cfg.loop_rate_hz, cfg.loop_max_cycles, stop, [&] {
      return cfg.loop_exit_on_converged && (loop.state() == LoopState::kConverged || loop.state() == LoopState::kFault);
    });
    loop_done = true;
  });

  // Operator thread: console, log and telemetry drain, sd_notify.
  struct Target final : ConsoleTarget {
    ServoLoop& loop;
    CanWorker& can;
    CameraWorker& cam;
    SimulatedCanBus* sim_bus;
    Target(ServoLoop& l, CanWorker& c, CameraWorker& m, SimulatedCanBus* s) : loop(l), can(c), cam(m), sim_bus(s) {}
    void read_status(LoopStatus& st, LoopPerf& p) const override { loop.read_status(st, p); }
    [[nodiscard]] RunConfig config() const override { return loop.config_copy(); }
    void post(Request r) override { loop.post(r); }
    Status post_param(const std::string& k, const std::string& v) override { return loop.post_param(k, v); }
    [[nodiscard]] std::string can_report() const override { return can.report(); }
    [[nodiscard]] std::string camera_report() const override { return cam.report(); }
    [[nodiscard]] std::string truth() const override {
      if (sim_bus == nullptr) return "";
      const agilex::GroundTruth t = sim_bus->truth();
      return fmt("truth x %+.4f m y %+.4f m yaw %+.3f deg", t.x_m, t.y_m, t.yaw_rad * 180 / M_PI);
    }
    [[nodiscard]] std::string version() const override { return std::string("msvs ") + MSVS_VERSION; }
    std::string sim(const std::string& what, const std::string& rest) override {
      if (this->sim_bus == nullptr) return ConsoleTarget::sim(what, rest);
      if (what == "busoff") {
        this->sim_bus->inject_bus_off();
        return "ok: bus-off injected";
      }
      if (what == "teleport") {
        double x = 0, y = 0, yaw = 0;
        if (std::sscanf(rest.c_str(), "%lf %lf %lf", &x, &y, &yaw) != 3)
          return "error: usage: sim teleport X Y YAW_DEG";
        this->sim_bus->teleport(x, y, yaw * M_PI / 180);
        return "ok: base carried";
      }
      return "error: usage: sim busoff | sim teleport X Y YAW_DEG";
    }
  } target(loop, can, cam, simbus.get());
  auto handle = [&](const std::string& line) { return console_dispatch(target, line); };

  std::atomic<bool> op_stop{false};
  StoredReference captured;
  std::thread op_thread([&] {
    std::int64_t watchdog_ns = 0;
    if (const char* wd = std::getenv("WATCHDOG_USEC")) watchdog_ns = std::atoll(wd) * 1000 / 2;
    bool ready_sent = false;
    std::int64_t last_ping = 0, last_health_check = clock.now_ns();
    std::uint64_t last_cycles = 0, last_can = 0;
    LoopState last_state = LoopState::kIdle;
    bool healthy = false;
    for (;;) {
      const bool stopping = op_stop.load();
      if (console.is_open()) {
        console.poll_once(stopping ? 0 : 50, handle);
      } else if (!stopping) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      LogLine l;
      while (loop.log_ring().pop(l))
        std::fprintf(stderr, "msvs: [%s] %.3f %s\n", level_name(l.level), static_cast<double>(l.t_ns) * 1e-9, l.text);
      if (candump) {
        CanRx f;
        while (can.tap().pop(f)) candump->write(f);
      }
      if (!cfg.reference_path.empty() && loop.take_captured_reference(captured)) {
        const Status st = save_reference(cfg.reference_path, captured);
        if (st)
          std::fprintf(stderr, "msvs run: reference saved to %s\n", cfg.reference_path.c_str());
        else
          std::fprintf(stderr, "msvs run: error: %s (the reference stays in memory)\n", st.error().message.c_str());
      }
      TelemetryRow t;
      while (loop.telemetry_ring().pop(t))
        if (telemetry != nullptr)
          std::fprintf(telemetry,
                       "%.6f,%llu,%s,%d,%.6f,%.6f,%.6f,%.6f,%.5f,%.5f,%.3f,%.4f,%.3f,%.3f,%.3f,%.3f,%.3f,%u\n",
                       static_cast<double>(t.t_ns) * 1e-9, static_cast<unsigned long long>(t.cycle),
                       to_string(static_cast<LoopState>(t.state)), t.iteration, t.rmse, t.gx, t.gy, t.gyaw, t.v, t.w,
                       t.boost, t.dt, t.ms[0], t.ms[1], t.ms[2], t.ms[3], t.ms[4], t.safety);
      if (stopping) break;
      // Health: every stage's thread makes progress and the camera delivers.
      const std::int64_t now = clock.now_ns();
      if (now - last_health_check > 1'000'000'000) {
        LoopStatus s;
        LoopPerf p;
        loop.read_status(s, p);
        const bool loop_ok = p.cycles > last_cycles;
        const bool can_ok = can.heartbeat() > last_can;
        const bool cam_ok = cam.last_frame_ns() > 0 && now - cam.last_frame_ns() < 2'000'000'000;
        healthy = loop_ok && can_ok && cam_ok;
        last_cycles = p.cycles;
        last_can = can.heartbeat();
        last_health_check = now;
        if (healthy && !ready_sent) {
          sd_notify_send("READY=1\nSTATUS=" + std::string(to_string(s.state)));
          ready_sent = true;
        }
        if (s.state != last_state || !healthy) {
          sd_notify_send(std::string("STATUS=") + to_string(s.state) +
                         (healthy ? "" : fmt(" (unhealthy: loop %d can %d camera %d)", loop_ok, can_ok, cam_ok)));
          last_state = s.state;
        }
      }
      if (healthy && watchdog_ns > 0 && now - last_ping > watchdog_ns) {
        sd_notify_send("WATCHDOG=1");
        last_ping = now;
      }
    }
  });

  // Main thread: signals, or the loop ending by itself.
  int sig = 0;
  while (!loop_done) {
    timespec to{0, 100'000'000};
    const int got = sigtimedwait(&sigs, nullptr, &to);
    if (got == SIGTERM || got == SIGINT) {
      sig = got;
      break;
    }
  }
  sd_notify_send("STOPPING=1");
  stop = true;
  loop_thread.join();
  const LoopState final_state = loop.state();
  // Zero command before the CAN thread goes (it also sends a last zero frame).
  can.command(0, 0, clock.now_ns());
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  can.stop();
  cam.stop();
  op_stop = true;
  op_thread.join();
  if (telemetry != nullptr) std::fclose(telemetry);

  LoopStatus s;
  LoopPerf p;
  loop.read_status(s, p);
  std::string truth;
  double te = -1, re = -1;
  if (simbus) {
    const agilex::GroundTruth t = simbus->truth();
    te = std::hypot(t.x_m, t.y_m);
    re = std::abs(t.yaw_rad) * 180 / M_PI;
    truth = fmt("; truth x %+.1f mm y %+.1f mm yaw %+.2f deg", 1000 * t.x_m, 1000 * t.y_m, t.yaw_rad * 180 / M_PI);
  }
  std::fprintf(stderr, "msvs run: %s after %llu cycles (%d iterations), %llu slips, fusion mean %.1f ms%s%s\n",
               to_string(final_state), static_cast<unsigned long long>(p.cycles), s.iteration,
               static_cast<unsigned long long>(rate.slips),
               p.stage[kStageFusion].count
                   ? p.stage[kStageFusion].sum_ms / static_cast<double>(p.stage[kStageFusion].count)
                   : 0.0,
               truth.c_str(), sig != 0 ? " (signal)" : "");
  if (!cli.json.empty()) {
    std::ofstream j(cli.json);
    j << "{\"state\": \"" << to_string(final_state) << "\", \"cycles\": " << p.cycles
      << ", \"iterations\": " << s.iteration << ", \"slips\": " << rate.slips << ", \"no_frame\": " << p.no_frame
      << ", \"fault\": \"" << safety_cause_names(s.fault) << "\", \"estimate\": [" << s.goal(0) << ", " << s.goal(1)
      << ", " << s.goal(2) << "], \"stages_ms_mean\": {";
    for (int k = 0; k < kStageCount; ++k) {
      const StagePerf& sp = p.stage[static_cast<std::size_t>(k)];
      j << (k ? ", " : "") << "\"" << stage_name(k)
        << "\": " << (sp.count ? sp.sum_ms / static_cast<double>(sp.count) : 0.0);
    }
    j << "}, \"overruns\": {";
    for (int k = 0; k < kStageCount; ++k)
      j << (k ? ", " : "") << "\"" << stage_name(k) << "\": " << p.stage[static_cast<std::size_t>(k)].overruns;
    j << "}, \"truth_translation_error_m\": " << (te < 0 ? std::string("null") : std::to_string(te))
      << ", \"truth_rotation_error_deg\": " << (re < 0 ? std::string("null") : std::to_string(re)) << "}\n";
  }
  if (cfg.loop_exit_on_converged && final_state != LoopState::kConverged)
    return final_state == LoopState::kFault ? 3 : 1;
  return 0;
}

}  // namespace msvs
