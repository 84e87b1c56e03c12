// The soak: `msvs run` (tests/soak/soak.toml) for N cycles while the camera ring is re-created 100
// times (the firmware reconnects each time) and the bus goes off 100 times (the base recovers each
// time, once the operator clears it), the base carried off the goal now and then so the loop keeps
// servoing. This program is the
// camera bridge (it renders the wall at the goal pose into the ring) and the operator (console pty).
// Passes when the resident memory after warm-up grows by less than 1 MB, the open file descriptors
// are as many at the end as after warm-up, every bus-off recovered and every reconnect happened.
// Prints the cycle time's p50 / p99 / p99.9 / max and the slips.
//   soak MSVS WORKDIR CYCLES
#include <dirent.h>
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <vector>

#include "../hil/hil_process.hpp"
#include "config.hpp"
#include "msvs/drivers/shm_ring.hpp"
#include "msvs/drivers/socketcan.hpp"  // monotonic_ns
#include "msvs/drivers/toucan.hpp"
#include "msvs/drivers/wall_world.hpp"
#include "servo_loop.hpp"  // wall_world_config, run_intrinsics

using namespace msvs;

namespace {

long rss_kb(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string k;
  long v = -1;
  while (f >> k)
    if (k == "VmRSS:") {
      f >> v;
      break;
    }
  return v;
}

int open_fds(pid_t pid) {
  DIR* d = ::opendir(("/proc/" + std::to_string(pid) + "/fd").c_str());
  if (d == nullptr) return -1;
  int n = 0;
  while (dirent* e = ::readdir(d))
    if (e->d_name[0] != '.') ++n;
  ::closedir(d);
  return n;
}

std::string replace_all(std::string s, const std::string& a, const std::string& b) {
  for (std::size_t p = 0; (p = s.find(a, p)) != std::string::npos; p += b.size()) s.replace(p, a.size(), b);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: soak MSVS WORKDIR CYCLES\n");
    return 2;
  }
  const std::string msvs = argv[1], work = argv[2];
  const long cycles = std::atol(argv[3]);
  std::filesystem::create_directories(work);
  const std::string ring = "/msvs-soak-" + std::to_string(::getpid()), pty = work + "/console",
                    csv = work + "/telemetry.csv", cfg_path = work + "/soak.toml";
  {
    std::ifstream in(std::string(MSVS_SOAK_DIR) + "/soak.toml");
    std::stringstream t;
    t << in.rdbuf();
    std::ofstream(cfg_path) << replace_all(replace_all(replace_all(t.str(), "@RING@", ring), "@PTY@", pty), "@CSV@",
                                           csv);
  }
  auto cfg = load_run_config(cfg_path);
  if (!cfg) {
    std::fprintf(stderr, "soak: %s\n", cfg.error().message.c_str());
    return 2;
  }
  // The camera: the wall at the goal pose, rendered anew for every frame (noise), mosaicked.
  auto world = WallWorld::create(wall_world_config(cfg.value()));
  const ToucanCalibration cal = simulated_toucan_calibration(cfg->camera_size, 12);
  auto make_ring = [&] {
    return ShmRing::create(ring, 4, static_cast<std::uint32_t>(cal.width), static_cast<std::uint32_t>(cal.height),
                           static_cast<std::uint32_t>(cal.bit_depth));
  };
  auto rg = make_ring();
  if (!world || !rg) {
    std::fprintf(stderr, "soak: cannot set up the world or the ring\n");
    return 3;
  }
  std::unique_ptr<ShmRing> writer = std::move(rg.value());
  Cube cube;
  Mask mask;
  RawFrame raw;
  std::uint64_t seq = 0;
  auto publish = [&] {
    world.value()->render({0, 0, 0}, cube, mask);
    if (mosaic(cube, cal, raw).ok() && writer)
      writer->publish(raw.pixels.data(), raw.pixels.size(), ++seq, monotonic_ns());
  };
  for (int i = 0; i < 5; ++i) publish();

  agilex::Firmware fw;
  if (!fw.start(msvs, cfg_path, work + "/msvs.log", work + "/run.json")) return 3;
  agilex::ConsoleClient con;
  if (!con.open(pty, 20000)) {
    std::fprintf(stderr, "soak: no console\n");
    return 3;
  }
  const auto cycles_now = [&] {
    const std::string p = con.ask("perf");
    std::smatch m;
    return std::regex_search(p, m, std::regex("cycles ([0-9]+)")) ? std::stol(m[1]) : -1L;
  };
  const auto frame_period = std::chrono::milliseconds(10);
  auto run_for = [&](std::chrono::milliseconds d) {
    const auto end = std::chrono::steady_clock::now() + d;
    while (std::chrono::steady_clock::now() < end) {
      publish();
      std::this_thread::sleep_for(frame_period);
    }
  };
  // Warm-up: reference, first servoing, every buffer sized.
  run_for(std::chrono::milliseconds(5000));
  const long warm_rss = rss_kb(fw.pid());
  const int warm_fds = open_fds(fw.pid());
  long max_rss = warm_rss;
  int reconnects = 0, busoffs = 0, recovered = 0;
  const long start_cycles = cycles_now();
  // Spread the 100 reconnects and 100 bus-offs over the run (a reconnect costs the firmware's 1 s
  // of silence before it re-opens the ring).
  const long per_event = std::max(150L, (cycles - start_cycles) / 100);
  long next_event = start_cycles + per_event;
  for (long c = start_cycles; c < cycles || reconnects < 100 || busoffs < 100;) {
    run_for(std::chrono::milliseconds(100));
    c = cycles_now();
    max_rss = std::max(max_rss, rss_kb(fw.pid()));
    if (c < next_event) continue;
    next_event = c + per_event;
    if (reconnects < 100) {  // the bridge re-creates the segment
      writer.reset();
      auto r2 = make_ring();
      if (!r2) {
        std::fprintf(stderr, "soak: %s\n", r2.error().message.c_str());
        return 3;
      }
      writer = std::move(r2.value());
      ++reconnects;
    }
    if (busoffs < 100) {
      con.ask("sim busoff");
      ++busoffs;
      run_for(std::chrono::milliseconds(100));
      con.ask("clear");  // the base latches its faults until the operator clears them
      for (int k = 0; k < 30; ++k) {
        run_for(std::chrono::milliseconds(50));
        if (con.ask("status").find("base READY") != std::string::npos) {
          ++recovered;
          break;
        }
      }
    }
    if (reconnects % 10 == 0) {  // keep the loop servoing: carry the base off the goal, start
      con.ask("clear");
      con.ask("sim teleport -0.05 0.01 1");
      con.ask("start");
    }
  }
  // Let the last reconnect settle (the firmware re-opens the ring after 1 s), then measure.
  run_for(std::chrono::milliseconds(3000));
  const long end_rss = rss_kb(fw.pid());
  const int end_fds = open_fds(fw.pid());
  const std::string cam = con.ask("camera stats");
  const int rc = fw.stop();
  // Cycle times from the telemetry (column cycle_ms), after warm-up.
  std::ifstream t(csv);
  std::string line;
  std::getline(t, line);
  std::vector<double> ms;
  int col = -1;
  {
    std::stringstream h(line);
    std::string name;
    for (int i = 0; std::getline(h, name, ','); ++i)
      if (name == "cycle_ms") col = i;
  }
  long row = 0;
  while (std::getline(t, line)) {
    if (++row < start_cycles) continue;
    std::stringstream r(line);
    std::string f;
    for (int i = 0; std::getline(r, f, ','); ++i)
      if (i == col) ms.push_back(std::atof(f.c_str()));
  }
  std::sort(ms.begin(), ms.end());
  auto pct = [&](double p) {
    return ms.empty() ? 0.0 : ms[std::min(ms.size() - 1, static_cast<std::size_t>(p * static_cast<double>(ms.size())))];
  };
  std::ifstream j(work + "/run.json");
  std::stringstream js;
  js << j.rdbuf();
  std::smatch m;
  const std::string jt = js.str();
  const long total = std::regex_search(jt, m, std::regex("\"cycles\": ([0-9]+)")) ? std::stol(m[1]) : -1;
  const long slips = std::regex_search(jt, m, std::regex("\"slips\": ([0-9]+)")) ? std::stol(m[1]) : -1;
  std::printf("soak: %ld cycles (%ld after warm-up), %d ring re-creations, %d bus-offs (%d recovered), exit %d\n",
              total, total - start_cycles, reconnects, busoffs, recovered, rc);
  std::printf("soak: resident memory %ld kB after warm-up, %ld kB at the end (max %ld kB): %+ld kB\n", warm_rss,
              end_rss, max_rss, end_rss - warm_rss);
  std::printf("soak: open file descriptors %d after warm-up, %d at the end\n", warm_fds, end_fds);
  std::printf("soak: cycle time p50 %.3f ms, p99 %.3f ms, p99.9 %.3f ms, max %.3f ms over %zu cycles; slips %ld\n",
              pct(0.5), pct(0.99), pct(0.999), ms.empty() ? 0.0 : ms.back(), ms.size(), slips);
  std::printf("soak: %s\n", cam.c_str());
  bool ok = rc == 0 && total >= cycles && end_rss - warm_rss < 1024 && end_fds == warm_fds && recovered == busoffs &&
            reconnects == 100 && busoffs == 100;
  const std::regex rx("reconnects ([0-9]+)");
  if (std::regex_search(cam, m, rx) && std::stol(m[1]) < 100) {
    std::printf("soak: the camera reconnected %s times, expected 100\n", m[1].str().c_str());
    ok = false;
  }
  std::printf("soak: %s\n", ok ? "PASS" : "FAIL");
  return ok ? 0 : 1;
}
