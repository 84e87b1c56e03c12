// Reads frames that msvs-aravis-bridge publishes (from Aravis' simulated GigE camera) through the
// firmware's camera path: ShmRingCamera -> CameraService (frame health, demosaic with a calibration
// for the fake camera's 512x512 8-bit frames). Exit 0 when N good frames arrive in order.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "msvs/drivers/camera_sources.hpp"
#include "msvs/drivers/shm_ring.hpp"
#include "msvs/drivers/socketcan.hpp"  // LinuxClock

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: shm_camera_check RING [FRAMES]\n");
    return 2;
  }
  const int want = argc > 2 ? std::atoi(argv[2]) : 10;
  msvs::LinuxClock clock;
  msvs::ShmRingCamera cam(argv[1], clock);
  msvs::ToucanCalibration cal = msvs::simulated_toucan_calibration(128, 8);  // 4x4 cells on 512x512
  cal.crosstalk.clear();
  msvs::CameraService svc(cam, cal, msvs::CameraSettings{10, 1, 30}, 500'000'000, 1.0);
  msvs::Cube cube;
  int good = 0;
  std::uint64_t last_seq = 0;
  const std::int64_t end = clock.now_ns() + 20'000'000'000;
  while (good < want && clock.now_ns() < end) {
    auto r = svc.next(cube, clock.now_ns(), clock.now_ns() + 200'000'000);
    if (!r) {
      std::fprintf(stderr, "shm_camera_check: %s\n", r.error().message.c_str());
      return 1;
    }
    if (!*r) continue;
    const std::uint64_t seq = svc.last_frame().sequence;
    if (good > 0 && seq <= last_seq) {
      std::fprintf(stderr, "shm_camera_check: sequence went back (%llu after %llu)\n",
                   static_cast<unsigned long long>(seq), static_cast<unsigned long long>(last_seq));
      return 1;
    }
    last_seq = seq;
    ++good;
  }
  const auto& h = svc.health();
  std::printf(
      "shm_camera_check: %d good frames (cube %dx%dx%d), frames %llu dropped %llu truncated %llu late %llu, torn %llu, "
      "reconnects %llu, last error '%s'\n",
      good, cube.width(), cube.height(), cube.bands(), static_cast<unsigned long long>(h.frames),
      static_cast<unsigned long long>(h.dropped), static_cast<unsigned long long>(h.truncated),
      static_cast<unsigned long long>(h.late), static_cast<unsigned long long>(cam.torn()),
      static_cast<unsigned long long>(h.reconnects), svc.status().last_error.c_str());
  return good >= want && cube.width() == 128 && cube.bands() == 10 ? 0 : 1;
}
