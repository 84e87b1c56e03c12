// Camera transports behind hal/RawCamera, and the camera service the firmware's camera thread runs:
// grab -> frame health -> demosaic, with reconnect and re-applied settings after a transport error.
//   SimulatedToucanCamera: frames rendered by a callback (the simulator at the current pose),
//                          re-mosaicked, with fault injection (unplug, truncated frame, sequence gap,
//                          duplicate); settings reset on reconnect as the vendor driver does.
//   ReplayCamera:          a recorded sequence of cube files (TIFF/ENVI) at its recorded rate.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "msvs/drivers/auto_exposure.hpp"
#include "msvs/drivers/toucan.hpp"
#include "msvs/hal/camera.hpp"
#include "msvs/hal/can.hpp"  // Clock

namespace msvs {

class SimulatedToucanCamera final : public RawCamera {
 public:
  // Renders the scene as seen with the applied settings (exposure and gain scale the light).
  using Render = std::function<Status(Cube&, const CameraSettings&)>;
  SimulatedToucanCamera(ToucanCalibration cal, Render render, const Clock& clock)
      : cal_(std::move(cal)), render_(std::move(render)), clock_(clock) {}
  Status configure(const CameraSettings& s) override;
  Status set_exposure(const CameraSettings& s) override;
  Result<bool> grab(RawFrame& out, std::int64_t deadline_ns) override;
  [[nodiscard]] const char* name() const override { return "toucan-sim"; }

  // Fault injection.
  void unplug(bool u) { unplugged_ = u; }
  void truncate_next() { truncate_ = true; }
  void skip_sequence(std::uint64_t n) { seq_ += n; }
  void duplicate_next() { duplicate_ = true; }
  [[nodiscard]] const CameraSettings& applied() const { return applied_; }
  [[nodiscard]] int configure_calls() const { return configure_calls_; }

 private:
  ToucanCalibration cal_;
  Render render_;
  const Clock& clock_;
  CameraSettings applied_{0, 0, 0};  // what the body runs with (reset on reconnect)
  bool configured_ = false, unplugged_ = false, was_unplugged_ = false, truncate_ = false, duplicate_ = false;
  int configure_calls_ = 0;
  std::uint64_t seq_ = 0;
  Cube cube_;
  RawFrame last_;
};

class ReplayCamera final : public RawCamera {
 public:
  // Cube files in wavelength order at the calibration's band size, replayed at settings.frame_rate_hz.
  static Result<std::unique_ptr<ReplayCamera>> open(const std::vector<std::string>& files, ToucanCalibration cal,
                                                    const Clock& clock, bool loop = true);
  Status configure(const CameraSettings& s) override;
  Result<bool> grab(RawFrame& out, std::int64_t deadline_ns) override;
  [[nodiscard]] const char* name() const override { return "replay"; }
  // Every frame delivered (never true when looping).
  [[nodiscard]] bool finished() const { return !loop_ && next_ >= frames_.size(); }

 private:
  ReplayCamera(std::vector<RawFrame> frames, const Clock& clock, bool loop)
      : frames_(std::move(frames)), clock_(clock), loop_(loop) {}
  std::vector<RawFrame> frames_;
  const Clock& clock_;
  bool loop_;
  double rate_ = 30.0;
  std::size_t next_ = 0;
  std::int64_t start_ = -1;
  std::uint64_t seq_ = 0;
};

struct CameraServiceStatus {
  bool connected = false;
  std::uint64_t transport_errors = 0;
  std::string last_error;
  double exposure_ms = 0;  // what the camera was last configured with
  double mean_level = 0;   // the last good frame's mean (fraction of full scale)
  std::uint64_t exposure_changes = 0;
};

// The camera path the loop reads: only good, fresh, demosaicked cubes come out; anything else is
// "no fresh frame" (false) with the reason counted. With auto-exposure (msvs/drivers/auto_exposure.hpp)
// every demosaicked frame is metered first, so a saturated view still shortens the exposure.
class CameraService {
 public:
  CameraService(RawCamera& cam, ToucanCalibration cal, CameraSettings settings, std::int64_t late_after_ns,
                double max_saturated = 0.05, AutoExposureConfig ae = {})
      : cam_(cam), cal_(std::move(cal)), settings_(settings), health_(late_after_ns, max_saturated), ae_(ae) {}
  Result<bool> next(Cube& out, std::int64_t now_ns, std::int64_t deadline_ns);
  [[nodiscard]] const FrameHealthCounters& health() const { return health_.counters(); }
  [[nodiscard]] const CameraServiceStatus& status() const { return st_; }
  [[nodiscard]] const RawFrame& last_frame() const { return raw_; }

 private:
  // Auto-exposure on a demosaicked frame with `saturated` pixels; false: the frame is held back
  // (taken while a new exposure settles).
  bool meter(const Cube& c, std::size_t saturated);

  RawCamera& cam_;
  ToucanCalibration cal_;
  CameraSettings settings_;
  FrameHealth health_;
  AutoExposure ae_;
  int settling_ = 0;     // frames still to hold back after an exposure change
  bool ae_off_ = false;  // the transport cannot change the exposure while streaming
  CameraServiceStatus st_;
  bool ever_connected_ = false;
  RawFrame raw_;
  Mask sat_;
};

}  // namespace msvs
