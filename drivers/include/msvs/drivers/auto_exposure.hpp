// Auto-exposure for the camera service: average metering with a dead band and a highlight guard.
//
// The camera service meters every demosaicked frame (the mean of the cube over every band, a
// fraction of full scale, and the fraction of pixels with a band at the sensor's saturation) and
// asks this controller for the next exposure time:
//   - mean within [target / (1 + deadband), target * (1 + deadband)] and few saturated pixels: hold;
//   - outside: scale the exposure by target / mean in one step (within [1/4, 4]), since the level is
//     linear in the exposure time below saturation (a clipped frame's mean is low, so a saturated
//     view takes a few steps), and go on until the mean is within a quarter of the band;
//   - more than `max_saturated` of the pixels saturated: shorten by at least `highlight_step`, but
//     never below the dead band's lower edge (a bright patch in a dark view is let clip rather than
//     the whole view go dark; the frame-health check decides whether such a frame is usable).
// The target is a level of full scale, or 0: the level of the first frame metered (on a robot
// that captures its reference at start-up, the reference's: the run's images are then brought back
// to the reference's level, which is what the photometric law compares against).
// The dead band keeps the exposure fixed while the robot servos under a steady light: the law's
// photometric compensation absorbs what is left, and a level that changes every frame would be a
// gain the tracker has to follow. The frame that triggers a change is still a good frame (taken at
// the old exposure); the `settle_frames` after it (a sensor applies a new exposure a frame or two
// late) do not reach the control law.
// Pure: no I/O, no clock; the camera service applies the settings through RawCamera::set_exposure.
#pragma once

#include "msvs/hal/camera.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct AutoExposureConfig {
  bool enabled = false;
  double target = 0.4;           // mean level, a fraction of full scale; 0: the first frame's
  double deadband = 0.25;        // relative half-width of the band held
  double max_saturated = 0.05;   // saturated-pixel fraction above which the exposure shortens
  double highlight_step = 0.85;  // the least shortening for too many saturated pixels
  double min_ms = 0.02, max_ms = 200;
  int settle_frames = 1;
};

Status validate(const AutoExposureConfig& c);

class AutoExposure {
 public:
  explicit AutoExposure(const AutoExposureConfig& c) : c_(c), target_(c.target) {}
  // Settings for the frames after one taken with `current` (== current: hold).
  [[nodiscard]] CameraSettings next(const CameraSettings& current, double mean_level, double saturated_fraction);
  [[nodiscard]] const AutoExposureConfig& config() const { return c_; }
  // The level held (0 until the first frame when the configured target is 0).
  [[nodiscard]] double target() const { return target_; }

 private:
  AutoExposureConfig c_;
  double target_;
  bool adjusting_ = false;  // left the band: stepping until within a quarter of it
};

}  // namespace msvs
