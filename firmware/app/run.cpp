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

#include "compose.hpp"
#include "config.hpp"
#include "console_verbs.hpp"
#include "health.hpp"
#include "msvs_version.hpp"
#include "reference_store.hpp"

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

const char* level_name(int l) {
  static const char* const n[] = {"error", "warn", "info", "debug"};
  return l >= 0 && l < 4 ? n[l] : "?";
}

// Memory: lock when it cannot starve later allocations (privileged, or no limit).
void lock_memory(const RunConfig& cfg) {
  if (!cfg.loop_lock_memory) return;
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

// What the console verbs (console_verbs.cpp) act on in the running service.
class RunConsoleTarget final : public ConsoleTarget {
 public:
  explicit RunConsoleTarget(RunGraph& g) : g_(g) {}
  void read_status(LoopStatus& st, LoopPerf& p) const override { g_.loop->read_status(st, p); }
  [[nodiscard]] RunConfig config() const override { return g_.loop->config_copy(); }
  void post(Request r) override { g_.loop->post(r); }
  Status post_param(const std::string& k, const std::string& v) override { return g_.loop->post_param(k, v); }
  [[nodiscard]] std::string can_report() const override { return g_.can->report(); }
  [[nodiscard]] std::string camera_report() const override { return g_.cam->report(); }
  [[nodiscard]] std::string bridge_report() const override {
    return g_.bridge ? g_.bridge->report() : "bridge: off (bridge.socket)";
  }
  [[nodiscard]] std::string telemetry_report() const override {
    if (!g_.pub) return "telemetry: off (telemetry.record, telemetry.ws)";
    const TelemetryCounters c = g_.pub->counters();
    return fmt("telemetry: %llu messages; record %s: %llu written, %llu dropped; live %s: %llu clients, %llu dropped",
               static_cast<unsigned long long>(c.published),
               g_.cfg.telemetry_record.empty() ? "off" : g_.cfg.telemetry_record.c_str(),
               static_cast<unsigned long long>(c.record_written), static_cast<unsigned long long>(c.record_dropped),
               g_.cfg.telemetry_ws.empty() ? "off" : g_.cfg.telemetry_ws.c_str(),
               static_cast<unsigned long long>(c.live_clients), static_cast<unsigned long long>(c.live_dropped));
  }
  [[nodiscard]] std::string truth() const override {
    if (!g_.simbus) return "";
    const agilex::GroundTruth t = g_.simbus->truth();
    return fmt("truth x %+.4f m y %+.4f m yaw %+.3f deg", t.x_m, t.y_m, t.yaw_rad * 180 / M_PI);
  }
  [[nodiscard]] std::string version() const override { return std::string("msvs ") + MSVS_VERSION; }
  std::string sim(const std::string& what, const std::string& rest) override {
    if (!g_.simbus) return ConsoleTarget::sim(what, rest);
    if (what == "busoff") {
      g_.simbus->inject_bus_off();
      return "ok: bus-off injected";
    }
    if (what == "teleport") {
      double x = 0, y = 0, yaw = 0;
      if (std::sscanf(rest.c_str(), "%lf %lf %lf", &x, &y, &yaw) != 3) return "error: usage: sim teleport X Y YAW_DEG";
      g_.simbus->teleport(x, y, yaw * M_PI / 180);
      return "ok: base carried";
    }
    return "error: usage: sim busoff | sim teleport X Y YAW_DEG";
  }

 private:
  RunGraph& g_;
};

// The operator thread's drains: the loop's log lines, the CAN tap, a newly captured reference (to
// its file) and the telemetry rows.
void drain_operator_rings(RunGraph& g, StoredReference& captured) {
  LogLine l;
  while (g.loop->log_ring().pop(l)) {
    std::fprintf(stderr, "msvs: [%s] %.3f %s\n", level_name(l.level), static_cast<double>(l.t_ns) * 1e-9, l.text);
    if (g.pub) g.pub->log(l);
  }
  if (g.candump) {
    CanRx f;
    while (g.can->tap().pop(f)) g.candump->write(f);
  }
  if (!g.cfg.reference_path.empty() && g.loop->take_captured_reference(captured)) {
    const Status st = save_reference(g.cfg.reference_path, captured);
    if (st)
      std::fprintf(stderr, "msvs run: reference saved to %s\n", g.cfg.reference_path.c_str());
    else
      std::fprintf(stderr, "msvs run: error: %s (the reference stays in memory)\n", st.error().message.c_str());
  }
  TelemetryRow t;
  while (g.loop->telemetry_ring().pop(t)) {
    if (g.pub) g.pub->row(t);
    if (g.telemetry != nullptr)
      std::fprintf(g.telemetry, "%.6f,%llu,%s,%d,%.6f,%.6f,%.6f,%.6f,%.5f,%.5f,%.3f,%.4f,%.3f,%.3f,%.3f,%.3f,%.3f,%u\n",
                   static_cast<double>(t.t_ns) * 1e-9, static_cast<unsigned long long>(t.cycle),
                   to_string(static_cast<LoopState>(t.state)), t.iteration, t.rmse, t.gx, t.gy, t.gyaw, t.v, t.w,
                   t.boost, t.dt, t.ms[0], t.ms[1], t.ms[2], t.ms[3], t.ms[4], t.safety);
  }
}

// The images the loop handed out, and (telemetry.status_hz) the base's and the camera's status.
void publish_telemetry(RunGraph& g, std::int64_t now, std::int64_t& next_status, std::vector<float>& px) {
  if (!g.pub) return;
  int w = 0, h = 0;
  std::int64_t t = 0;
  if (g.loop->fused_tap().take(g.fused_seen, px, w, h, t)) g.pub->image(kChFusedImage, px, w, h, t);
  if (g.loop->reference_tap().take(g.reference_seen, px, w, h, t))
    g.pub->image(kChReference, px, w, h, t > 0 ? t : now);
  if (now < next_status) return;
  next_status = now + 1'000'000'000 / g.cfg.telemetry_status_hz;
  g.pub->base(g.can->telemetry(), now);
  g.pub->camera(g.cam->telemetry(), now);
  if (g.bridge) g.pub->bridge(g.bridge->counters(), g.can->teleop_counters(), now);
}

// Operator thread: console, drains, health and sd_notify, until `stop` (then one last drain).
void run_operator(RunGraph& g, const Clock& clock, const std::atomic<bool>& stop) {
  RunConsoleTarget target(g);
  auto handle = [&](const std::string& line) { return console_dispatch(target, line); };
  const char* wd = std::getenv("WATCHDOG_USEC");
  HealthMonitor health(wd != nullptr ? std::atoll(wd) : 0, clock.now_ns());
  StoredReference captured;
  std::vector<std::string> notes;
  std::vector<float> px;
  std::int64_t next_status = 0;
  // Telemetry wants the images at the loop's rate: a shorter poll when it is on.
  const int poll_ms = g.pub ? 20 : 50;
  for (;;) {
    const bool stopping = stop.load();
    if (g.console.is_open()) {
      g.console.poll_once(stopping ? 0 : poll_ms, handle);
    } else if (!stopping) {
      std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
    }
    drain_operator_rings(g, captured);
    const std::int64_t now = clock.now_ns();
    publish_telemetry(g, now, next_status, px);
    if (stopping) break;
    // Health: every stage's thread makes progress and the camera delivers.
    notes.clear();
    if (health.check_due(now)) {
      LoopStatus s;
      LoopPerf p;
      g.loop->read_status(s, p);
      health.check({now, p.cycles, g.can->heartbeat(), g.cam->last_frame_ns(), s.state}, notes);
    }
    health.ping(now, notes);
    for (const std::string& n : notes) sd_notify_send(n);
  }
}

// The summary line and the --json file of a finished run (with ground truth on simulated hardware).
void report_run(const RunGraph& g, const RunCli& cli, LoopState final_state, const RateStats& rate, int sig) {
  LoopStatus s;
  LoopPerf p;
  g.loop->read_status(s, p);
  std::string truth;
  double te = -1, re = -1;
  if (g.simbus) {
    const agilex::GroundTruth t = g.simbus->truth();
    te = std::hypot(t.x_m, t.y_m);
    re = std::abs(t.yaw_rad) * 180 / M_PI;
    truth = fmt("; truth x %+.1f mm y %+.1f mm yaw %+.2f deg", 1000 * t.x_m, 1000 * t.y_m, t.yaw_rad * 180 / M_PI);
  }
  const StagePerf& fp = p.stage[kStageFusion];
  const TelemetryCounters tc = g.pub ? g.pub->counters() : TelemetryCounters{};
  if (g.pub)
    std::fprintf(stderr, "msvs run: telemetry: %llu messages, recorded %llu, dropped %llu (record) %llu (live)\n",
                 static_cast<unsigned long long>(tc.published), static_cast<unsigned long long>(tc.record_written),
                 static_cast<unsigned long long>(tc.record_dropped), static_cast<unsigned long long>(tc.live_dropped));
  std::fprintf(stderr, "msvs run: %s after %llu cycles (%d iterations), %llu slips, fusion mean %.1f ms%s%s\n",
               to_string(final_state), static_cast<unsigned long long>(p.cycles), s.iteration,
               static_cast<unsigned long long>(rate.slips), fp.count ? fp.sum_ms / static_cast<double>(fp.count) : 0.0,
               truth.c_str(), sig != 0 ? " (signal)" : "");
  if (cli.json.empty()) return;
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
  j << "}, \"telemetry\": {\"published\": " << tc.published << ", \"recorded\": " << tc.record_written
    << ", \"record_dropped\": " << tc.record_dropped << ", \"live_dropped\": " << tc.live_dropped << "}";
  const CameraTelemetry ct = g.cam->telemetry();
  j << ", \"camera\": {\"good\": " << ct.health.good << ", \"saturated\": " << ct.health.saturated
    << ", \"exposure_ms\": " << ct.status.exposure_ms << ", \"exposure_changes\": " << ct.status.exposure_changes
    << ", \"exposure_held\": " << ct.health.exposure << ", \"mean_level\": " << ct.status.mean_level << "}";
  if (g.bridge) {
    const BridgeCounters b = g.bridge->counters();
    const CanWorker::TeleopCounters t = g.can->teleop_counters();
    j << ", \"bridge\": {\"connections\": " << b.connections << ", \"refused\": " << b.refused
      << ", \"disconnects\": " << b.disconnects << ", \"received\": " << b.received
      << ", \"malformed\": " << b.malformed << ", \"flooded\": " << b.flooded << ", \"cmd_vel\": " << b.cmd_vel
      << ", \"cmd_vel_ignored\": " << b.cmd_vel_ignored << ", \"commands\": " << b.commands
      << ", \"states_sent\": " << b.states_sent << ", \"images_sent\": " << b.images_sent
      << ", \"teleop_accepted\": " << t.accepted << ", \"teleop_refused\": " << t.refused
      << ", \"teleop_expired\": " << t.expired << "}";
  }
  j << ", \"truth_translation_error_m\": " << (te < 0 ? std::string("null") : std::to_string(te))
    << ", \"truth_rotation_error_deg\": " << (re < 0 ? std::string("null") : std::to_string(re)) << ", \"signal\": "
    << (sig == SIGTERM  ? "\"SIGTERM\""
        : sig == SIGINT ? "\"SIGINT\""
                        : "null")
    << "}\n";
}

}  // namespace

int cmd_run(const RunCli& cli) {
  auto loaded = load_run_config(cli.config);
  if (!loaded) {
    std::fprintf(stderr, "msvs run: %s\n", loaded.error().message.c_str());
    return 2;
  }
  RunConfig& cfg = loaded.value();
  if (!cli.record.empty()) cfg.telemetry_record = cli.record;
  if (cli.check_config) {
    std::printf("%s", dump_run_config(cfg).c_str());
    std::fprintf(stderr, "msvs run: %s: configuration valid\n", cli.config.c_str());
    return 0;
  }
  LinuxClock clock;
  // Signals are taken by the main thread only (sigtimedwait below).
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGINT);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  auto composed = compose_run(cfg, clock);
  if (!composed) {
    std::fprintf(stderr, "msvs run: %s\n", composed.error().message.c_str());
    return exit_code(composed.error());
  }
  RunGraph& g = *composed.value();
  lock_memory(g.cfg);

  g.can->start(g.can_cls);
  g.cam->start();
  if (g.bridge) {
    if (Status st = g.bridge->start(); !st) {
      std::fprintf(stderr, "msvs run: %s\n", st.error().message.c_str());
      g.can->stop();
      g.cam->stop();
      return exit_code(st.error());
    }
    std::fprintf(stderr, "msvs run: bridge link on %s\n", g.cfg.bridge_socket.c_str());
  }
  std::atomic<bool> stop{false}, loop_done{false}, op_stop{false};
  RateStats rate{};
  std::thread loop_thread([&] {
    if (const std::string w = apply_thread_class(g.loop_cls); !w.empty())
      std::fprintf(stderr, "msvs run: warning: %s\n", w.c_str());
    {
      const std::string d = describe_current_thread();
      std::lock_guard<std::mutex> l(g.fusion_sched_m);
      std::fprintf(stderr, "msvs run: threads: can %s; loop %s; fusion %d x %s\n", g.can->sched().c_str(), d.c_str(),
                   g.fusion_threads, g.fusion_sched.c_str());
    }
    LinuxSleeper sleeper;
    rate = run_fixed_rate(*g.loop, clock, sleeper, g.cfg.loop_rate_hz, g.cfg.loop_max_cycles, stop, [&] {
      const LoopState st = g.loop->state();
      return g.cfg.loop_exit_on_converged && (st == LoopState::kConverged || st == LoopState::kFault);
    });
    loop_done = true;
  });
  std::thread op_thread([&] { run_operator(g, clock, op_stop); });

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
  if (g.bridge) g.bridge->stop();  // no teleoperation from here on
  stop = true;
  loop_thread.join();
  const LoopState final_state = g.loop->state();
  // Zero command before the CAN thread goes (it also sends a last zero frame).
  g.can->command(0, 0, clock.now_ns());
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  g.can->stop();
  g.cam->stop();
  op_stop = true;
  op_thread.join();
  if (g.pub) {
    if (Status st = g.pub->close(); !st)
      std::fprintf(stderr, "msvs run: error: telemetry: %s\n", st.error().message.c_str());
    else if (!g.cfg.telemetry_record.empty())
      std::fprintf(stderr, "msvs run: recorded %s\n", g.cfg.telemetry_record.c_str());
  }

  report_run(g, cli, final_state, rate, sig);
  if (g.cfg.loop_exit_on_converged && final_state != LoopState::kConverged)
    return final_state == LoopState::kFault ? 3 : 1;
  return 0;
}

}  // namespace msvs
