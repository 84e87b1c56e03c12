// Camera value types and interface (interface only; TOUCAN pipeline and transports live in drivers/).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "msvs/hal/status.hpp"

namespace msvs {

// One raw sensor frame as a transport delivers it: a mosaic of `bits`-bit samples in 16-bit words.
struct RawFrame {
  int width = 0, height = 0, bits = 16;
  std::vector<std::uint16_t> pixels;  // row-major, width * height when complete
  std::uint64_t sequence = 0;         // transport's frame counter
  std::int64_t timestamp_ns = 0;      // exposure time stamp (CLOCK_MONOTONIC domain)
  [[nodiscard]] bool complete() const {
    return width > 0 && height > 0 &&
           pixels.size() == static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
};

struct CameraSettings {
  double exposure_ms = 10.0;
  double gain = 1.0;
  double frame_rate_hz = 30.0;
};

class RawCamera {
 public:
  virtual ~RawCamera() = default;
  // Applies exposure, gain and rate (again after every reconnect: the TOUCAN's vendor driver resets them).
  virtual Status configure(const CameraSettings& s) = 0;
  // Exposure time and gain while streaming, without a reconnect (the camera service's
  // auto-exposure); the frame rate stays. A transport that cannot says so by name.
  virtual Status set_exposure(const CameraSettings& s) {
    (void)s;
    return runtime_error(std::string(name()) + ": cannot change the exposure while streaming");
  }
  // Next frame, waiting at most until the deadline (monotonic ns). false: no frame in time.
  virtual Result<bool> grab(RawFrame& out, std::int64_t deadline_ns) = 0;
  [[nodiscard]] virtual const char* name() const = 0;
};

}  // namespace msvs
