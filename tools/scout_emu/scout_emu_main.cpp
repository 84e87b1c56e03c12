// msvs-scout-emu: the emulated SCOUT MINI as a static executable on a SocketCAN interface (vcan0 in
// the HIL VM, or any CAN bus). The test (or a person) drives fault injection and reads the true pose
// over stdin/stdout, one command per line, one reply line each:
//   estop|battery|rc_override|rc_lost|motor_fault|silence 0|1   set or clear a fault
//   garbage N      send N malformed or foreign frames (unknown IDs, wrong DLCs, extended, RTR)
//   flood MS       send frames back to back for MS milliseconds (bus flood)
//   busoff|restart send a controller error frame (bus-off / restarted) as a real controller would
//   pose           -> "pose x y yaw v w mode estop accepted ignored cmd_v cmd_w cmd_age_ms left right"
//   teleport X Y YAW_DEG   place the base (a person carrying the robot)
//   quit
// With --world CONFIG --ring NAME it is also the robot's camera: a thread renders the wall world of
// the msvs config ([world], [camera], [mount]) from the true pose, re-mosaics it with the simulated
// TOUCAN unit and publishes the raw frames into the shared-memory ring the firmware reads (the same
// ring the Aravis bridge writes on a real robot).
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <linux/can/error.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "config.hpp"
#include "msvs/control/base_servo.hpp"
#include "msvs/drivers/shm_ring.hpp"
#include "msvs/drivers/toucan.hpp"
#include "msvs/drivers/wall_world.hpp"
#include "servo_loop.hpp"  // run_intrinsics
#include "thread_class.hpp"

#include "msvs/drivers/scout_emulator.hpp"
#include "msvs/drivers/socketcan.hpp"

using namespace msvs;
using namespace msvs::agilex;

namespace {

struct Garbage {
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  std::uint32_t next() {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return static_cast<std::uint32_t>(state);
  }
  CanFrame frame() {
    CanFrame f;
    const std::uint32_t r = next();
    switch (r % 5) {
      case 0:
        f.id = 0x600 + (r >> 8) % 0x100;
        f.dlc = 8;
        break;  // foreign IDs
      case 1:
        f.id = kIdMotionState;
        f.dlc = static_cast<std::uint8_t>((r >> 8) % 8);
        break;  // short V2
      case 2:
        f.id = kIdSystemState;
        f.dlc = static_cast<std::uint8_t>((r >> 8) % 8);
        break;
      case 3:
        f.id = 0x1ABCDE00u + (r >> 8) % 256;
        f.extended = true;
        f.dlc = 8;
        break;
      default:
        f.id = kIdOdometry;
        f.rtr = true;
        f.dlc = 8;
        break;
    }
    for (auto& b : f.data) b = static_cast<std::uint8_t>(next());
    return f;
  }
};

struct EmuArgs {
  std::string iface = "vcan0", world_cfg, ring_name;
};

// Returns -1 to go on, or the exit code.
int parse_args(int argc, char** argv, EmuArgs& a) {
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    if ((s == "--iface" || s == "-i") && i + 1 < argc) {
      a.iface = argv[++i];
    } else if (s == "--world" && i + 1 < argc) {
      a.world_cfg = argv[++i];
    } else if (s == "--ring" && i + 1 < argc) {
      a.ring_name = argv[++i];
    } else if (s == "--rt-priority" && i + 1 < argc) {
      // The real base is its own microcontroller: in a small VM the emulator must not wait for
      // the controller's threads, so its bus loop may run SCHED_FIFO above them.
      sched_param sp{};
      sp.sched_priority = std::atoi(argv[++i]);
      if (sp.sched_priority > 0 && pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0)
        std::fprintf(stderr, "msvs-scout-emu: SCHED_FIFO %d not allowed\n", sp.sched_priority);
    } else if (s == "--help" || s == "-h") {
      std::puts(
          "usage: msvs-scout-emu [--iface vcan0] [--world CONFIG --ring NAME]   (commands on stdin, see the source "
          "header)");
      return 0;
    } else {
      std::fprintf(stderr, "msvs-scout-emu: unknown option '%s'\n", s.c_str());
      return 2;
    }
  }
  return -1;
}

// The emulated base and its bus, shared by the bus loop, the command reader and the camera thread.
struct Session {
  std::unique_ptr<SocketCan> bus;
  ScoutMiniEmulator emu;
  std::mutex emu_m;  // the camera thread reads the true pose
  Garbage garbage;
  std::int64_t flood_until = 0;
  std::uint64_t flood_sent = 0, flood_full = 0;
};

// The robot's camera: renders the wall world from the true pose, re-mosaics it with the simulated
// TOUCAN unit and publishes the raw frames into the shared-memory ring at the config's frame rate.
class CameraThread {
 public:
  ~CameraThread() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  // Returns an exit code on failure, -1 when running.
  int start(Session& S, const EmuArgs& a) {
    auto cfg = load_run_config(a.world_cfg);
    if (!cfg) return fail(cfg.error(), 2);
    const RunConfig c = cfg.value();
    auto world = WallWorld::create(wall_world_config(c));
    if (!world) return fail(world.error(), 2);
    const ToucanCalibration cal = simulated_toucan_calibration(c.camera_size, 12);
    auto ring =
        ShmRing::create(a.ring_name.empty() ? c.camera_ring : a.ring_name, 4, static_cast<std::uint32_t>(cal.width),
                        static_cast<std::uint32_t>(cal.height), static_cast<std::uint32_t>(cal.bit_depth));
    if (!ring) return fail(ring.error(), 3);
    const auto period = static_cast<std::int64_t>(1e9 / c.camera_frame_rate_hz);
    thread_ = std::thread([this, &S, period, cal, wd = std::move(world.value()), rg = std::move(ring.value())] {
      run(S, period, cal, *wd, *rg);
    });
    return -1;
  }

 private:
  static int fail(const Error& e, int code) {
    std::fprintf(stderr, "msvs-scout-emu: %s\n", e.message.c_str());
    return code;
  }
  void run(Session& S, std::int64_t period, const ToucanCalibration& cal, WallWorld& world, ShmRing& ring) {
    // The camera must not starve the base's 20 ms feedback: rendering runs at SCHED_OTHER, niced
    // (a thread inherits its creator's policy, and the bus loop may be SCHED_FIFO: --rt-priority).
    ThreadClass render{"render", 0, 10, {}};
    if (const std::string why = apply_thread_class(render); !why.empty())
      std::fprintf(stderr, "msvs-scout-emu: %s\n", why.c_str());
    Cube cube;
    Mask mask;
    RawFrame raw;
    std::uint64_t seq = 0;
    std::int64_t next = monotonic_ns();
    while (!stop_) {
      GroundTruth t;
      {
        std::lock_guard<std::mutex> l(S.emu_m);
        t = S.emu.truth();
      }
      const std::int64_t stamp = monotonic_ns();
      world.render({t.x_m, t.y_m, t.yaw_rad}, cube, mask);
      if (mosaic(cube, cal, raw).ok()) ring.publish(raw.pixels.data(), raw.pixels.size(), ++seq, stamp);
      next += period;
      const std::int64_t now = monotonic_ns();
      if (next < now) next = now;  // rendering slower than the rate: as fast as it can
      std::this_thread::sleep_for(std::chrono::nanoseconds(next - now));
    }
  }
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// The base's periodic frames, and the flood when one is on; returns when the loop must wake next.
std::int64_t step_bus(Session& S, std::int64_t now, std::vector<CanFrame>& out) {
  out.clear();
  std::unique_lock<std::mutex> lock(S.emu_m);
  S.emu.step(now, out);
  lock.unlock();
  for (const CanFrame& f : out) (void)S.bus->send(f, now + 5'000'000);
  if (now < S.flood_until) {
    CanFrame f;
    f.id = 0x001;  // highest priority on a real bus
    f.dlc = 8;
    for (int k = 0; k < 64; ++k) {
      auto r = S.bus->send(f, now);
      if (r && *r == SendOutcome::kSent) {
        ++S.flood_sent;
      } else {
        ++S.flood_full;
        break;
      }
    }
  }
  lock.lock();
  return now < S.flood_until ? now : S.emu.next_deadline();
}

void reply(const char* text) {
  std::puts(text);
  std::fflush(stdout);
}

void print_pose(Session& S, std::int64_t now) {
  const GroundTruth& t = S.emu.truth();
  const std::int64_t age = S.emu.last_command_ns() < 0 ? -1 : (now - S.emu.last_command_ns()) / 1'000'000;
  std::printf("pose %.6f %.6f %.6f %.6f %.6f %d %d %llu %llu %.3f %.3f %lld %.6f %.6f\n", t.x_m, t.y_m, t.yaw_rad,
              t.v_mps, t.w_radps, static_cast<int>(S.emu.mode()), S.emu.faults().estop ? 1 : 0,
              static_cast<unsigned long long>(S.emu.counters().commands_accepted),
              static_cast<unsigned long long>(S.emu.counters().commands_ignored), S.emu.last_command().linear_mps,
              S.emu.last_command().angular_radps, static_cast<long long>(age), t.left_m, t.right_m);
  std::fflush(stdout);
}

// One command line of the controlling test; false on quit.
bool handle_command(Session& S, const std::string& cmd) {
  char word[32] = {};
  long arg = 0;
  const int got = std::sscanf(cmd.c_str(), "%31s %ld", word, &arg);
  std::lock_guard<std::mutex> l(S.emu_m);
  const std::string w = got >= 1 ? word : "";
  EmulatorFaults& f = S.emu.faults();
  const std::int64_t now = monotonic_ns();
  const std::pair<const char*, bool EmulatorFaults::*> faults[] = {{"estop", &EmulatorFaults::estop},
                                                                   {"battery", &EmulatorFaults::battery_fault},
                                                                   {"rc_override", &EmulatorFaults::rc_override},
                                                                   {"rc_lost", &EmulatorFaults::rc_lost},
                                                                   {"motor_fault", &EmulatorFaults::motor_fault},
                                                                   {"silence", &EmulatorFaults::silence}};
  for (const auto& [name, member] : faults)
    if (w == name) {
      f.*member = arg != 0;
      reply("ok");
      return true;
    }
  if (w == "garbage") {
    for (long k = 0; k < arg; ++k) (void)S.bus->send(S.garbage.frame(), now + 5'000'000);
  } else if (w == "flood") {
    S.flood_until = now + arg * 1'000'000;
  } else if (w == "busoff" || w == "restart") {
    CanFrame e;
    e.error = true;
    e.id = w == "busoff" ? CAN_ERR_BUSOFF : CAN_ERR_RESTARTED;
    e.dlc = 8;
    if (auto r = S.bus->send(e, now + 5'000'000); !r) {
      std::printf("error %s\n", r.error().message.c_str());
      std::fflush(stdout);
      return true;
    }
  } else if (w == "teleport") {
    double x = 0, y = 0, yaw = 0;
    if (std::sscanf(cmd.c_str(), "%*s %lf %lf %lf", &x, &y, &yaw) != 3) {
      reply("error usage: teleport X Y YAW_DEG");
      return true;
    }
    S.emu.teleport(x, y, yaw * M_PI / 180.0);
  } else if (w == "pose") {
    print_pose(S, now);
    return true;
  } else if (w == "stats") {
    const CanStats s = S.bus->stats();
    std::printf("stats tx %llu rx %llu full %llu flood %llu/%llu\n", static_cast<unsigned long long>(s.tx),
                static_cast<unsigned long long>(s.rx), static_cast<unsigned long long>(s.tx_full),
                static_cast<unsigned long long>(S.flood_sent), static_cast<unsigned long long>(S.flood_full));
    std::fflush(stdout);
    return true;
  } else if (w == "quit") {
    reply("ok");
    return false;
  } else {
    std::printf("error unknown command '%s'\n", cmd.c_str());
    std::fflush(stdout);
    return true;
  }
  reply("ok");
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  EmuArgs args;
  if (const int rc = parse_args(argc, argv, args); rc >= 0) return rc;
  auto bus = SocketCan::open(args.iface);
  if (!bus) {
    std::fprintf(stderr, "msvs-scout-emu: %s\n", bus.error().message.c_str());
    return 3;
  }
  Session S;
  S.bus = std::move(bus.value());
  if (!args.world_cfg.empty()) {  // the simulated world's base: its odometry errors from [world]
    auto cfg = load_run_config(args.world_cfg);
    if (!cfg) {
      std::fprintf(stderr, "msvs-scout-emu: %s\n", cfg.error().message.c_str());
      return 2;
    }
    S.emu = ScoutMiniEmulator(emulator_config(cfg.value()));
  }
  S.emu.start(monotonic_ns());
  CameraThread camera;
  if (!args.world_cfg.empty())
    if (const int rc = camera.start(S, args); rc >= 0) return rc;
  std::vector<CanFrame> out;
  std::string line;
  reply("ready");
  for (;;) {
    const std::int64_t now = monotonic_ns();
    const std::int64_t wake = step_bus(S, now, out);
    int timeout_ms = static_cast<int>((wake - now + 999'999) / 1'000'000);
    if (timeout_ms < 0) timeout_ms = 0;
    pollfd fds[2] = {{S.bus->fd(), POLLIN, 0}, {STDIN_FILENO, POLLIN, 0}};
    if (::poll(fds, 2, timeout_ms) < 0) continue;
    for (;;) {
      auto rx = S.bus->receive(0);
      if (!rx || !rx->has_value()) break;
      std::lock_guard<std::mutex> l(S.emu_m);
      S.emu.on_frame((*rx)->frame, (*rx)->mono_time_ns);
    }
    if ((fds[1].revents & (POLLIN | POLLHUP)) == 0) continue;
    char buf[256];
    const ssize_t n = ::read(STDIN_FILENO, buf, sizeof buf);
    if (n <= 0) return 0;  // the controlling test went away
    line.append(buf, static_cast<std::size_t>(n));
    std::size_t nl;
    while ((nl = line.find('\n')) != std::string::npos) {
      const std::string cmd = line.substr(0, nl);
      line.erase(0, nl + 1);
      if (!handle_command(S, cmd)) return 0;
    }
  }
}
