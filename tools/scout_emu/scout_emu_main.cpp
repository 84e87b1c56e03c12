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

}  // namespace

int main(int argc, char** argv) {
  std::string iface = "vcan0", world_cfg, ring_name;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--iface" || a == "-i") && i + 1 < argc) {
      iface = argv[++i];
    } else if (a == "--world" && i + 1 < argc) {
      world_cfg = argv[++i];
    } else if (a == "--ring" && i + 1 < argc) {
      ring_name = argv[++i];
    } else if (a == "--rt-priority" && i + 1 < argc) {
      // The real base is its own microcontroller: in a small VM the emulator must not wait for
      // the controller's threads, so its bus loop may run SCHED_FIFO above them.
      sched_param sp{};
      sp.sched_priority = std::atoi(argv[++i]);
      if (sp.sched_priority > 0 && pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0)
        std::fprintf(stderr, "msvs-scout-emu: SCHED_FIFO %d not allowed\n", sp.sched_priority);
    } else if (a == "--help" || a == "-h") {
      std::puts(
          "usage: msvs-scout-emu [--iface vcan0] [--world CONFIG --ring NAME]   (commands on stdin, see the source "
          "header)");
      return 0;
    } else {
      std::fprintf(stderr, "msvs-scout-emu: unknown option '%s'\n", a.c_str());
      return 2;
    }
  }
  auto bus = SocketCan::open(iface);
  if (!bus) {
    std::fprintf(stderr, "msvs-scout-emu: %s\n", bus.error().message.c_str());
    return 3;
  }
  ScoutMiniEmulator emu;
  std::mutex emu_m;  // the camera thread reads the true pose
  emu.start(monotonic_ns());
  std::atomic<bool> stop_camera{false};
  std::thread camera;
  if (!world_cfg.empty()) {
    auto cfg = load_run_config(world_cfg);
    if (!cfg) {
      std::fprintf(stderr, "msvs-scout-emu: %s\n", cfg.error().message.c_str());
      return 2;
    }
    const RunConfig c = cfg.value();
    const WallWorldConfig w = wall_world_config(c);
    auto world = WallWorld::create(w);
    if (!world) {
      std::fprintf(stderr, "msvs-scout-emu: %s\n", world.error().message.c_str());
      return 2;
    }
    const ToucanCalibration cal = simulated_toucan_calibration(c.camera_size, 12);
    auto ring = ShmRing::create(ring_name.empty() ? c.camera_ring : ring_name, 4, static_cast<std::uint32_t>(cal.width),
                                static_cast<std::uint32_t>(cal.height), static_cast<std::uint32_t>(cal.bit_depth));
    if (!ring) {
      std::fprintf(stderr, "msvs-scout-emu: %s\n", ring.error().message.c_str());
      return 3;
    }
    const auto period = static_cast<std::int64_t>(1e9 / c.camera_frame_rate_hz);
    camera = std::thread([&stop_camera, &emu, &emu_m, period, cal, wd = std::move(world.value()),
                          rg = std::move(ring.value())]() mutable {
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
      while (!stop_camera) {
        GroundTruth t;
        {
          std::lock_guard<std::mutex> l(emu_m);
          t = emu.truth();
        }
        const std::int64_t stamp = monotonic_ns();
        wd->render({t.x_m, t.y_m, t.yaw_rad}, cube, mask);
        if (mosaic(cube, cal, raw).ok()) rg->publish(raw.pixels.data(), raw.pixels.size(), ++seq, stamp);
        next += period;
        const std::int64_t now = monotonic_ns();
        if (next < now) next = now;  // rendering slower than the rate: as fast as it can
        std::this_thread::sleep_for(std::chrono::nanoseconds(next - now));
      }
    });
  }
  struct CameraJoin {
    std::atomic<bool>& s;
    std::thread& t;
    ~CameraJoin() {
      s = true;
      if (t.joinable()) t.join();
    }
  } camera_join{stop_camera, camera};
  std::vector<CanFrame> out;
  Garbage garbage;
  std::int64_t flood_until = 0;
  std::uint64_t flood_sent = 0, flood_full = 0;
  std::string line;
  std::puts("ready");
  std::fflush(stdout);
  for (;;) {
    std::int64_t now = monotonic_ns();
    out.clear();
    std::unique_lock<std::mutex> lock(emu_m);
    emu.step(now, out);
    lock.unlock();
    for (const CanFrame& f : out) (void)(*bus)->send(f, now + 5'000'000);
    if (now < flood_until) {
      CanFrame f;
      f.id = 0x001;  // highest priority on a real bus
      f.dlc = 8;
      for (int k = 0; k < 64; ++k) {
        auto r = (*bus)->send(f, now);
        if (r && *r == SendOutcome::kSent) {
          ++flood_sent;
        } else {
          ++flood_full;
          break;
        }
      }
    }
    lock.lock();
    const std::int64_t wake = now < flood_until ? now : emu.next_deadline();
    lock.unlock();
    int timeout_ms = static_cast<int>((wake - now + 999'999) / 1'000'000);
    if (timeout_ms < 0) timeout_ms = 0;
    pollfd fds[2] = {{(*bus)->fd(), POLLIN, 0}, {STDIN_FILENO, POLLIN, 0}};
    if (::poll(fds, 2, timeout_ms) < 0) continue;
    for (;;) {
      auto rx = (*bus)->receive(0);
      if (!rx || !rx->has_value()) break;
      std::lock_guard<std::mutex> l(emu_m);
      emu.on_frame((*rx)->frame, (*rx)->mono_time_ns);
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
      char word[32] = {};
      long arg = 0;
      const int got = std::sscanf(cmd.c_str(), "%31s %ld", word, &arg);
      std::lock_guard<std::mutex> l(emu_m);
      const std::string w = got >= 1 ? word : "";
      EmulatorFaults& f = emu.faults();
      now = monotonic_ns();
      if (w == "estop") {
        f.estop = arg != 0;
      } else if (w == "battery") {
        f.battery_fault = arg != 0;
      } else if (w == "rc_override") {
        f.rc_override = arg != 0;
      } else if (w == "rc_lost") {
        f.rc_lost = arg != 0;
      } else if (w == "motor_fault") {
        f.motor_fault = arg != 0;
      } else if (w == "silence") {
        f.silence = arg != 0;
      } else if (w == "garbage") {
        for (long k = 0; k < arg; ++k) (void)(*bus)->send(garbage.frame(), now + 5'000'000);
      } else if (w == "flood") {
        flood_until = now + arg * 1'000'000;
      } else if (w == "busoff" || w == "restart") {
        CanFrame e;
        e.error = true;
        e.id = w == "busoff" ? CAN_ERR_BUSOFF : CAN_ERR_RESTARTED;
        e.dlc = 8;
        auto r = (*bus)->send(e, now + 5'000'000);
        if (!r) {
          std::printf("error %s\n", r.error().message.c_str());
          std::fflush(stdout);
          continue;
        }
      } else if (w == "teleport") {
        double x = 0, y = 0, yaw = 0;
        if (std::sscanf(cmd.c_str(), "%*s %lf %lf %lf", &x, &y, &yaw) != 3) {
          std::puts("error usage: teleport X Y YAW_DEG");
          std::fflush(stdout);
          continue;
        }
        emu.teleport(x, y, yaw * M_PI / 180.0);
      } else if (w == "pose") {
        const GroundTruth& t = emu.truth();
        const std::int64_t age = emu.last_command_ns() < 0 ? -1 : (now - emu.last_command_ns()) / 1'000'000;
        std::printf("pose %.6f %.6f %.6f %.6f %.6f %d %d %llu %llu %.3f %.3f %lld %.6f %.6f\n", t.x_m, t.y_m, t.yaw_rad,
                    t.v_mps, t.w_radps, static_cast<int>(emu.mode()), f.estop ? 1 : 0,
                    static_cast<unsigned long long>(emu.counters().commands_accepted),
                    static_cast<unsigned long long>(emu.counters().commands_ignored), emu.last_command().linear_mps,
                    emu.last_command().angular_radps, static_cast<long long>(age), t.left_m, t.right_m);
        std::fflush(stdout);
        continue;
      } else if (w == "stats") {
        const CanStats s = (*bus)->stats();
        std::printf("stats tx %llu rx %llu full %llu flood %llu/%llu\n", static_cast<unsigned long long>(s.tx),
                    static_cast<unsigned long long>(s.rx), static_cast<unsigned long long>(s.tx_full),
                    static_cast<unsigned long long>(flood_sent), static_cast<unsigned long long>(flood_full));
        std::fflush(stdout);
        continue;
      } else if (w == "quit") {
        std::puts("ok");
        return 0;
      } else {
        std::printf("error unknown command '%s'\n", cmd.c_str());
        std::fflush(stdout);
        continue;
      }
      std::puts("ok");
      std::fflush(stdout);
    }
  }
}
