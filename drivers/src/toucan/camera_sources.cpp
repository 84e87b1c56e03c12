#include "msvs/drivers/camera_sources.hpp"

#include <chrono>
#include <cmath>
#include <thread>

#include "msvs/drivers/cube_io.hpp"

namespace msvs {

Status SimulatedToucanCamera::configure(const CameraSettings& s) {
  ++configure_calls_;
  if (unplugged_) return runtime_error("toucan-sim: camera not connected");
  if (!(s.frame_rate_hz > 0) || s.frame_rate_hz > 200 || !(s.exposure_ms > 0) || s.gain < 0)
    return bad_input("toucan-sim: settings out of range (rate 0..200 Hz, exposure > 0 ms, gain >= 0)");
  applied_ = s;
  configured_ = true;
  was_unplugged_ = false;
  return ok_status();
}

Status SimulatedToucanCamera::set_exposure(const CameraSettings& s) {
  if (unplugged_ || !configured_) return runtime_error("toucan-sim: camera not configured");
  if (!(s.exposure_ms > 0) || s.gain < 0) return bad_input("toucan-sim: exposure must be > 0 ms and gain >= 0");
  applied_.exposure_ms = s.exposure_ms;
  applied_.gain = s.gain;
  return ok_status();
}

Result<bool> SimulatedToucanCamera::grab(RawFrame& out, std::int64_t deadline_ns) {
  if (unplugged_) {
    // As the vendor driver: a reconnect comes back with default settings.
    was_unplugged_ = true;
    configured_ = false;
    applied_ = CameraSettings{0, 0, 0};
    return runtime_error("toucan-sim: camera unplugged");
  }
  if (was_unplugged_ || !configured_) return runtime_error("toucan-sim: camera not configured since it connected");
  (void)deadline_ns;
  if (duplicate_ && !last_.pixels.empty()) {
    duplicate_ = false;
    out = last_;
    return true;
  }
  // The exposure time stamp is when the scene was sampled (before rendering), as a sensor stamps
  // the start of exposure: a frame rendered across a change of the world is older than that change.
  const std::int64_t exposure = clock_.now_ns();
  if (auto st = render_(cube_, applied_); !st) return st.error();
  if (auto st = mosaic(cube_, cal_, out); !st) return st.error();
  out.sequence = ++seq_;
  out.timestamp_ns = exposure;
  if (truncate_) {
    truncate_ = false;
    out.pixels.resize(out.pixels.size() / 3);  // a USB transfer cut short
  }
  last_ = out;
  return true;
}

Result<std::unique_ptr<ReplayCamera>> ReplayCamera::open(const std::vector<std::string>& files, ToucanCalibration cal,
                                                         const Clock& clock, bool loop) {
  if (files.empty()) return bad_input("replay: no files given");
  std::vector<RawFrame> frames;
  for (const std::string& f : files) {
    auto c = read_cube(f);
    if (!c) return c.error();
    RawFrame r;
    if (auto st = mosaic(*c, cal, r); !st) return bad_input("replay: " + f + ": " + st.error().message);
    frames.push_back(std::move(r));
  }
  return std::unique_ptr<ReplayCamera>(new ReplayCamera(std::move(frames), clock, loop));
}

Status ReplayCamera::configure(const CameraSettings& s) {
  if (!(s.frame_rate_hz > 0) || s.frame_rate_hz > 1000) return bad_input("replay: frame rate must be in (0, 1000] Hz");
  rate_ = s.frame_rate_hz;
  return ok_status();
}

Result<bool> ReplayCamera::grab(RawFrame& out, std::int64_t deadline_ns) {
  if (next_ >= frames_.size()) {
    if (!loop_) return false;
    next_ = 0;
  }
  const std::int64_t now = clock_.now_ns();
  if (start_ < 0) start_ = now;
  // Frame k is due at start + k / rate: the recorded rate, not as fast as the files load.
  const auto due = start_ + static_cast<std::int64_t>(std::llround(static_cast<double>(seq_) * 1e9 / rate_));
  if (due > deadline_ns) return false;
  if (due > now) std::this_thread::sleep_for(std::chrono::nanoseconds(due - now));
  out = frames_[next_++];
  out.sequence = ++seq_;
  out.timestamp_ns = due;
  return true;
}

Result<bool> CameraService::next(Cube& out, std::int64_t now_ns, std::int64_t deadline_ns) {
  if (!st_.connected) {
    // (Re)connect: apply exposure, gain and rate again every time.
    if (auto s = cam_.configure(settings_); !s) {
      st_.last_error = s.error().message;
      return false;
    }
    st_.connected = true;
    st_.exposure_ms = settings_.exposure_ms;
    if (ever_connected_) health_.count_reconnect();
    ever_connected_ = true;
  }
  auto g = cam_.grab(raw_, deadline_ns);
  if (!g) {
    st_.connected = false;
    ++st_.transport_errors;
    st_.last_error = g.error().message;
    return false;  // no fresh frame; the next call reconnects
  }
  if (!*g) return false;
  if (health_.check(raw_, now_ns, cal_.width, cal_.height) != FrameVerdict::kGood) return false;
  if (auto st = demosaic(raw_, cal_, {}, out, &sat_); !st) return st.error();
  std::size_t n = 0;
  for (std::size_t i = 0; i < sat_.size(); ++i) n += sat_.data()[i] == 0 ? 1u : 0u;
  if (ae_.config().enabled && !ae_off_ && !meter(out, n)) return false;
  return health_.check_saturation(n, sat_.size()) == FrameVerdict::kGood;
}

bool CameraService::meter(const Cube& c, std::size_t saturated) {
  double sum = 0;
  for (std::size_t i = 0; i < c.size(); ++i) sum += static_cast<double>(c.data()[i]);
  st_.mean_level = c.empty() ? 0 : sum / static_cast<double>(c.size());
  if (settling_ > 0) {  // exposed before the last change reached the sensor
    --settling_;
    health_.count_exposure_hold();
    return false;
  }
  const double sat = sat_.size() == 0 ? 0 : static_cast<double>(saturated) / static_cast<double>(sat_.size());
  const CameraSettings want = ae_.next(settings_, st_.mean_level, sat);
  if (want.exposure_ms == settings_.exposure_ms) return true;
  if (auto s = cam_.set_exposure(want); !s) {
    // A transport that cannot (the shared-memory ring, whose bridge owns the camera; a replay):
    // the auto-exposure stops, named, and the frames go on at the configured exposure.
    ae_off_ = true;
    st_.last_error = "auto-exposure off: " + s.error().message;
    return true;
  }
  settings_ = want;  // also what a reconnect applies
  st_.exposure_ms = want.exposure_ms;
  ++st_.exposure_changes;
  settling_ = ae_.config().settle_frames;
  return true;  // this frame was taken at the old exposure: still good
}

}  // namespace msvs
