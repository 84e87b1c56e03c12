// msvs-aravis-bridge: GenICam camera (USB3 Vision / GigE Vision, through Debian's Aravis) -> the
// shared-memory frame ring the static firmware reads (drivers/shm_ring.hpp). Aravis is a shared
// library with GLib underneath, so it lives in this small dynamic process and never in `msvs`.
// On every (re)connect it applies exposure, gain and frame rate again (the TOUCAN's vendor driver
// resets them on connect); a lost camera is retried every second.
//   msvs-aravis-bridge --camera ID --ring /msvs-camera [--fps 30] [--exposure-ms 10] [--gain 1]
//                      [--frames N] (N > 0: stop after N frames, for tests)
#include <arv.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "msvs/drivers/shm_ring.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

std::int64_t mono_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

int main(int argc, char** argv) {
  std::string id, ring_name = "/msvs-camera";
  double fps = 30, exposure_ms = 10, gain = 1;
  long frames = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* { return i + 1 < argc ? argv[++i] : ""; };
    if (a == "--camera")
      id = next();
    else if (a == "--ring")
      ring_name = next();
    else if (a == "--fps")
      fps = std::atof(next());
    else if (a == "--exposure-ms")
      exposure_ms = std::atof(next());
    else if (a == "--gain")
      gain = std::atof(next());
    else if (a == "--frames")
      frames = std::atol(next());
    else {
      std::fprintf(stderr, "msvs-aravis-bridge: unknown option '%s'\n", a.c_str());
      return 2;
    }
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::unique_ptr<msvs::ShmRing> ring;
  std::vector<std::uint16_t> words;
  std::uint64_t published = 0;
  while (g_stop == 0) {
    GError* err = nullptr;
    ArvCamera* cam = arv_camera_new(id.empty() ? nullptr : id.c_str(), &err);
    if (cam == nullptr) {
      std::fprintf(stderr, "msvs-aravis-bridge: no camera '%s': %s (retrying)\n", id.c_str(), err ? err->message : "?");
      g_clear_error(&err);
      std::this_thread::sleep_for(std::chrono::seconds(1));
      continue;
    }
    // Settings on every connect.
    arv_camera_set_acquisition_mode(cam, ARV_ACQUISITION_MODE_CONTINUOUS, nullptr);
    arv_camera_set_frame_rate(cam, fps, nullptr);
    arv_camera_set_exposure_time(cam, exposure_ms * 1000.0, nullptr);
    if (arv_camera_is_gain_available(cam, nullptr)) arv_camera_set_gain(cam, gain, nullptr);
    gint x = 0, y = 0, w = 0, h = 0;
    arv_camera_get_region(cam, &x, &y, &w, &h, &err);
    g_clear_error(&err);
    const ArvPixelFormat fmt = arv_camera_get_pixel_format(cam, nullptr);
    const int bits = ARV_PIXEL_FORMAT_BIT_PER_PIXEL(fmt) > 8 ? 16 : 8;
    if (!ring || ring->header().width != static_cast<std::uint32_t>(w) ||
        ring->header().height != static_cast<std::uint32_t>(h)) {
      auto r = msvs::ShmRing::create(ring_name, 4, static_cast<std::uint32_t>(w), static_cast<std::uint32_t>(h),
                                     static_cast<std::uint32_t>(bits));
      if (!r) {
        std::fprintf(stderr, "msvs-aravis-bridge: %s\n", r.error().message.c_str());
        g_object_unref(cam);
        return 3;
      }
      ring = std::move(r.value());
    }
    ArvStream* stream = arv_camera_create_stream(cam, nullptr, nullptr, &err);
    if (stream == nullptr) {
      std::fprintf(stderr, "msvs-aravis-bridge: stream: %s\n", err ? err->message : "?");
      g_clear_error(&err);
      g_object_unref(cam);
      std::this_thread::sleep_for(std::chrono::seconds(1));
      continue;
    }
    const gint payload = static_cast<gint>(arv_camera_get_payload(cam, nullptr));
    for (int i = 0; i < 8; ++i) arv_stream_push_buffer(stream, arv_buffer_new(static_cast<size_t>(payload), nullptr));
    arv_camera_start_acquisition(cam, nullptr);
    std::printf("msvs-aravis-bridge: %s %dx%d %d-bit -> %s\n", arv_camera_get_device_id(cam, nullptr), w, h, bits,
                ring_name.c_str());
    std::fflush(stdout);
    int misses = 0;
    while (g_stop == 0 && misses < 20) {
      ArvBuffer* b = arv_stream_timeout_pop_buffer(stream, 200000);
      if (b == nullptr) {
        ++misses;
        continue;
      }
      if (arv_buffer_get_status(b) == ARV_BUFFER_STATUS_SUCCESS) {
        misses = 0;
        size_t size = 0;
        const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(b, &size));
        const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
        words.resize(n);
        if (bits == 8) {
          for (std::size_t i = 0; i < n && i < size; ++i) words[i] = data[i];
        } else {
          std::memcpy(words.data(), data, std::min(size, n * 2));
        }
        ring->publish(words.data(), std::min(n, bits == 8 ? size : size / 2), arv_buffer_get_frame_id(b), mono_ns());
        ++published;
      }
      arv_stream_push_buffer(stream, b);
      if (frames > 0 && published >= static_cast<std::uint64_t>(frames)) g_stop = 1;
    }
    arv_camera_stop_acquisition(cam, nullptr);
    g_object_unref(stream);
    g_object_unref(cam);
    if (g_stop == 0) std::fprintf(stderr, "msvs-aravis-bridge: camera lost, reconnecting\n");
  }
  std::printf("msvs-aravis-bridge: published %llu frames\n", static_cast<unsigned long long>(published));
  return 0;
}
