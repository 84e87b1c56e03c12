// Camera transports and the camera service: faults (unplug, truncated frame, sequence gap,
// duplicate) show in the counters and as "no fresh frame"; reconnect re-applies the settings;
// auto-exposure brings a changed light back into its band; replay runs at its recorded rate.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "msvs/drivers/camera_sources.hpp"
#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/socketcan.hpp"  // LinuxClock
#include "msvs/drivers/v4l2_camera.hpp"

namespace msvs {
namespace {

struct StepClock final : Clock {
  std::int64_t t = 1'000'000'000;
  [[nodiscard]] std::int64_t now_ns() const override { return t; }
};

// The service's next frame one 30 Hz period later; true: a good frame.
bool next_frame(CameraService& svc, StepClock& clock, Cube& out) {
  clock.t += 33'000'000;
  auto r = svc.next(out, clock.t, clock.t + 33'000'000);
  EXPECT_TRUE(r.ok());
  return r.ok() && *r;
}

Cube flat_cube(int n, float v) {
  Cube c(10, n, n);
  for (std::size_t i = 0; i < c.size(); ++i) c.data()[i] = v;
  return c;
}

TEST(CameraService, FaultsAreCountedAndNeverReachTheLoop) {
  StepClock clock;
  const ToucanCalibration cal = simulated_toucan_calibration(8, 12);
  int renders = 0;
  SimulatedToucanCamera cam(
      cal,
      [&](Cube& c, const CameraSettings&) {
        c = flat_cube(8, 0.25F + 0.01F * static_cast<float>(renders++ % 10));
        return ok_status();
      },
      clock);
  const CameraSettings settings{8.0, 2.0, 30.0};
  CameraService svc(cam, cal, settings, 100'000'000);
  Cube out;
  auto next = [&] { return next_frame(svc, clock, out); };
  EXPECT_TRUE(next());
  EXPECT_EQ(cam.applied().gain, 2.0);
  EXPECT_NEAR(out.at(0, 0, 0), 0.25F, 1e-3);
  // Truncated transfer: refused, counted.
  cam.truncate_next();
  EXPECT_FALSE(next());
  EXPECT_EQ(svc.health().truncated, 1u);
  EXPECT_TRUE(next());
  // Sequence gap: the frame is good, the loss is counted.
  cam.skip_sequence(3);
  EXPECT_TRUE(next());
  EXPECT_EQ(svc.health().dropped, 3u);
  // Duplicate: refused.
  cam.duplicate_next();
  EXPECT_FALSE(next());
  EXPECT_EQ(svc.health().duplicated, 1u);
  // Unplug: no fresh frame while unplugged, the settings are lost by the body...
  cam.unplug(true);
  EXPECT_FALSE(next());
  EXPECT_NE(svc.status().last_error.find("unplugged"), std::string::npos);
  EXPECT_FALSE(next());
  EXPECT_FALSE(svc.status().connected);
  EXPECT_NE(svc.status().last_error.find("not connected"), std::string::npos);
  EXPECT_EQ(cam.applied().frame_rate_hz, 0.0);
  // ... and re-applied on reconnect.
  cam.unplug(false);
  EXPECT_TRUE(next());
  EXPECT_EQ(cam.applied().frame_rate_hz, 30.0);
  EXPECT_EQ(cam.applied().exposure_ms, 8.0);
  EXPECT_EQ(svc.health().reconnects, 1u);
  EXPECT_GE(svc.status().transport_errors, 1u);
}

TEST(CameraService, LateFramesAreNotFresh) {
  StepClock clock;
  const ToucanCalibration cal = simulated_toucan_calibration(8, 12);
  SimulatedToucanCamera cam(
      cal,
      [&](Cube& c, const CameraSettings&) {
        c = flat_cube(8, 0.5F);
        return ok_status();
      },
      clock);
  CameraService svc(cam, cal, {}, 50'000'000);
  Cube out;
  auto r = svc.next(out, clock.t + 80'000'000, clock.t + 100'000'000);  // stamped at t, checked 80 ms later
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(*r);
  EXPECT_EQ(svc.health().late, 1u);
}

AutoExposureConfig ae_on() {
  AutoExposureConfig c;
  c.enabled = true;
  return c;
}

TEST(AutoExposure, HoldsInItsBandAndStepsToTheTargetOutside) {
  AutoExposure ae(ae_on());  // target 0.4, band [0.32, 0.5]
  const CameraSettings s{10.0, 1.0, 30.0};
  EXPECT_EQ(ae.next(s, 0.33, 0.0).exposure_ms, 10.0);
  EXPECT_EQ(ae.next(s, 0.49, 0.0).exposure_ms, 10.0);
  EXPECT_NEAR(ae.next(s, 0.2, 0.0).exposure_ms, 20.0, 1e-9);  // linear below saturation
  EXPECT_NEAR(ae.next(s, 0.8, 0.0).exposure_ms, 5.0, 1e-9);
  EXPECT_NEAR(ae.next(s, 0.01, 0.0).exposure_ms, 40.0, 1e-9);  // one step is 4x at most
  EXPECT_EQ(ae.next(s, 0.2, 0.0).gain, 1.0);                   // the exposure time, not the gain
  AutoExposureConfig off = ae_on();
  off.enabled = false;
  AutoExposure disabled(off);
  EXPECT_EQ(disabled.next(s, 0.01, 0.9).exposure_ms, 10.0);
}

TEST(AutoExposure, TooManySaturatedPixelsShortenTheExposureButNeverDarkenTheView) {
  AutoExposure ae(ae_on());
  const CameraSettings s{10.0, 1.0, 30.0};
  EXPECT_NEAR(ae.next(s, 0.45, 0.2).exposure_ms, 8.5, 1e-9);                 // in the band: the least shortening
  EXPECT_NEAR(ae.next(s, 0.36, 0.2).exposure_ms, 10.0 * 0.32 / 0.36, 1e-9);  // down to the band's edge
  EXPECT_EQ(ae.next(s, 0.3, 0.2).exposure_ms, 10.0);                         // a dark view: its highlights clip
  EXPECT_NEAR(ae.next(s, 0.9, 0.6).exposure_ms, 10.0 * 0.4 / 0.9, 1e-9);
  AutoExposureConfig lim = ae_on();
  lim.min_ms = 6;
  lim.max_ms = 12;
  AutoExposure limited(lim);
  EXPECT_EQ(limited.next(s, 0.9, 0.0).exposure_ms, 6.0);
  EXPECT_EQ(limited.next(s, 0.1, 0.0).exposure_ms, 12.0);
}

TEST(AutoExposure, ATargetOfZeroHoldsTheFirstFramesLevel) {
  AutoExposureConfig c = ae_on();
  c.target = 0;
  c.deadband = 0.1;
  AutoExposure ae(c);
  const CameraSettings s{10.0, 1.0, 30.0};
  EXPECT_EQ(ae.next(s, 0.3, 0.0).exposure_ms, 10.0);  // adopted, not corrected
  EXPECT_EQ(ae.target(), 0.3);
  EXPECT_EQ(ae.next(s, 0.32, 0.0).exposure_ms, 10.0);  // within 10 %
  EXPECT_NEAR(ae.next(s, 0.6, 0.0).exposure_ms, 5.0, 1e-9);
  // Once out of the band it goes on to within a quarter of it: 0.32 is 6.7 % above the target.
  EXPECT_NEAR(ae.next(s, 0.32, 0.0).exposure_ms, 10.0 * 0.3 / 0.32, 1e-9);
  EXPECT_EQ(ae.next(s, 0.305, 0.0).exposure_ms, 10.0);
  EXPECT_EQ(ae.next(s, 0.32, 0.0).exposure_ms, 10.0);  // back inside: the band is held again
}

TEST(AutoExposure, ABadConfigurationIsRefusedByName) {
  auto bad = [](auto edit) {
    AutoExposureConfig c = ae_on();
    edit(c);
    return validate(c).ok() ? std::string() : validate(c).error().message;
  };
  EXPECT_TRUE(validate(ae_on()).ok());
  EXPECT_NE(bad([](auto& c) { c.target = 1.2; }).find("target"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.deadband = 0; }).find("deadband"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.min_ms = 5, c.max_ms = 1; }).find("limits"), std::string::npos);
  EXPECT_NE(bad([](auto& c) { c.settle_frames = -1; }).find("settle_frames"), std::string::npos);
}

// The light doubles under a fixed-exposure camera: most of the view clips, and the frame-health
// check refuses it. With auto-exposure the service shortens the exposure, holds back the frames
// taken before the change settled, and delivers the scene at the reference's level again.
struct RampCamera {
  StepClock clock;
  ToucanCalibration cal = simulated_toucan_calibration(8, 12);
  double light = 1.0;
  // A ramp of reflectance 0.25-0.55 over the view at 10 ms, scaled by the light and the exposure (the
  // sensor clips what is above its full scale).
  SimulatedToucanCamera cam{cal,
                            [this](Cube& c, const CameraSettings& s) {
                              c = flat_cube(8, 0.0F);
                              for (int b = 0; b < c.bands(); ++b)
                                for (int i = 0; i < 64; ++i)
                                  c.band(b)[static_cast<std::size_t>(i)] =
                                      static_cast<float>(light * s.exposure_ms / 10.0 * (0.25 + 0.3 * i / 63.0));
                              return ok_status();
                            },
                            clock};
  bool next(CameraService& svc, Cube& out) { return next_frame(svc, clock, out); }
};

TEST(CameraService, WithoutAutoExposureABrighterLightSaturatesEveryFrame) {
  RampCamera rc;
  CameraService svc(rc.cam, rc.cal, {10.0, 1.0, 30.0}, 100'000'000, 0.05);
  Cube out;
  for (int k = 0; k < 5; ++k) EXPECT_TRUE(rc.next(svc, out));
  rc.light = 2.0;
  for (int k = 0; k < 10; ++k) EXPECT_FALSE(rc.next(svc, out));
  EXPECT_EQ(svc.health().saturated, 10u);
}

TEST(CameraService, AutoExposureBringsABrighterLightBackIntoItsBand) {
  RampCamera rc;
  CameraService svc(rc.cam, rc.cal, {10.0, 1.0, 30.0}, 100'000'000, 0.05, ae_on());
  Cube out;
  for (int k = 0; k < 5; ++k) EXPECT_TRUE(rc.next(svc, out));  // the ramp's mean 0.4: the target
  EXPECT_EQ(svc.status().exposure_changes, 0u);
  rc.light = 2.0;
  int first = -1, good = 0;
  for (int k = 0; k < 15; ++k) {
    const bool g = rc.next(svc, out);
    if (g && first < 0) first = k;
    good += g ? 1 : 0;
  }
  const CameraServiceStatus& st = svc.status();
  EXPECT_GE(st.exposure_changes, 1u);
  // A change's frame is refused as saturated (it is), the one after it held back while the new
  // exposure settles; from then on every frame is good.
  EXPECT_LE(first, 2 * static_cast<int>(st.exposure_changes));
  EXPECT_EQ(good, 15 - first);
  EXPECT_EQ(svc.health().exposure, st.exposure_changes);
  EXPECT_LE(svc.health().saturated, st.exposure_changes);
  EXPECT_EQ(rc.cam.applied().exposure_ms, st.exposure_ms);
  EXPECT_GE(st.exposure_ms, 4.0);  // the light x2: the band's mean level at 4-6.25 ms
  EXPECT_LE(st.exposure_ms, 6.25);
  EXPECT_GE(st.mean_level, 0.32);
  EXPECT_LE(st.mean_level, 0.5);
  // The light back to the reference's: the exposure follows it up.
  rc.light = 1.0;
  for (int k = 0; k < 10; ++k) rc.next(svc, out);
  EXPECT_GE(svc.status().exposure_ms, 8.0);
  // A reconnect applies the exposure the service settled on, not the configured one.
  const double settled = svc.status().exposure_ms;
  rc.cam.unplug(true);
  EXPECT_FALSE(rc.next(svc, out));
  EXPECT_EQ(rc.cam.applied().exposure_ms, 0.0);  // the body lost its settings
  rc.cam.unplug(false);
  for (int k = 0; k < 2; ++k) rc.next(svc, out);
  EXPECT_EQ(svc.health().reconnects, 1u);
  EXPECT_EQ(rc.cam.applied().exposure_ms, settled);
}

// A transport that cannot change its exposure while streaming (the default of RawCamera).
class FixedExposureCamera final : public RawCamera {
 public:
  FixedExposureCamera(ToucanCalibration cal, const Clock& clock) : cal_(std::move(cal)), clock_(clock) {}
  Status configure(const CameraSettings&) override { return ok_status(); }
  Result<bool> grab(RawFrame& out, std::int64_t) override {
    if (auto st = mosaic(flat_cube(8, level), cal_, out); !st) return st.error();
    out.sequence = ++seq_;
    out.timestamp_ns = clock_.now_ns();
    return true;
  }
  [[nodiscard]] const char* name() const override { return "fixed"; }
  float level = 0.4F;

 private:
  ToucanCalibration cal_;
  const Clock& clock_;
  std::uint64_t seq_ = 0;
};

TEST(CameraService, AutoExposureOnATransportThatCannotStopsNamedAndFramesGoOn) {
  StepClock clock;
  const ToucanCalibration cal = simulated_toucan_calibration(8, 12);
  FixedExposureCamera cam(cal, clock);
  CameraService svc(cam, cal, {10.0, 1.0, 30.0}, 100'000'000, 0.05, ae_on());
  Cube out;
  auto next = [&] { return next_frame(svc, clock, out); };
  EXPECT_TRUE(next());
  cam.level = 0.15F;  // darker: the auto-exposure wants a longer exposure
  for (int k = 0; k < 5; ++k) EXPECT_TRUE(next());
  EXPECT_EQ(svc.status().exposure_changes, 0u);
  EXPECT_EQ(svc.status().exposure_ms, 10.0);
  EXPECT_NE(svc.status().last_error.find("auto-exposure off: fixed: cannot change the exposure"), std::string::npos)
      << svc.status().last_error;
  EXPECT_TRUE(svc.status().connected);
  EXPECT_EQ(svc.health().exposure, 0u);
}

TEST(ReplayCamera, PlaysARecordedSequenceAtItsRate) {
  const ToucanCalibration cal = simulated_toucan_calibration(8, 12);
  const std::string dir = std::string(MSVS_TEST_TMP) + "/replay";
  std::filesystem::create_directories(dir);
  std::vector<std::string> files;
  for (int i = 0; i < 3; ++i) {
    files.push_back(dir + "/f" + std::to_string(i) + ".tif");
    ASSERT_TRUE(write_cube(files.back(), flat_cube(8, 0.1F * static_cast<float>(i + 1))).ok());
  }
  LinuxClock clock;
  auto cam = ReplayCamera::open(files, cal, clock, true);
  ASSERT_TRUE(cam.ok()) << cam.error().message;
  CameraService svc(**cam, cal, CameraSettings{10, 1, 50.0}, 1'000'000'000);
  Cube out;
  const std::int64_t t0 = clock.now_ns();
  std::vector<float> seen;
  for (int k = 0; k < 4; ++k) {
    auto r = svc.next(out, clock.now_ns(), clock.now_ns() + 1'000'000'000);
    ASSERT_TRUE(r.ok());
    ASSERT_TRUE(*r);
    seen.push_back(out.at(0, 0, 0));
  }
  const double elapsed = static_cast<double>(clock.now_ns() - t0) * 1e-9;
  EXPECT_NEAR(seen[0], 0.1F, 1e-3);
  EXPECT_NEAR(seen[2], 0.3F, 1e-3);
  EXPECT_NEAR(seen[3], 0.1F, 1e-3);      // loops
  EXPECT_GE(elapsed, 3 * 0.02 - 0.002);  // 50 Hz: frames 1..3 are 20 ms apart
  auto bad = ReplayCamera::open({dir + "/missing.tif"}, cal, clock);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("missing.tif"), std::string::npos);
}

// The V4L2 transport's errors name the device and the problem (the real streaming, unplug and
// reconnect run against the kernel's vivid driver in the VM: tests/hil/test_hil_v4l2.cpp).
TEST(V4l2Camera, ClearErrorsWithoutADevice) {
  StepClock clock;
  V4l2Options o;
  o.width = 640;
  o.height = 480;
  o.device = "/nonexistent/video7";
  V4l2Camera missing(o, clock);
  auto st = missing.configure({});
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().message.find("/nonexistent/video7: cannot open"), std::string::npos) << st.error().message;
  EXPECT_FALSE(missing.is_open());
  RawFrame f;
  EXPECT_FALSE(missing.grab(f, 0)) << "grab on a closed device is an error, not a frame";

  o.device = "/dev/null";
  V4l2Camera not_v4l2(o, clock);
  st = not_v4l2.configure({});
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().message.find("not a V4L2 device"), std::string::npos) << st.error().message;
  EXPECT_FALSE(not_v4l2.is_open()) << "the descriptor is closed on error";

  o.pixel_format = "MJPG";
  V4l2Camera bad_fmt(o, clock);
  st = bad_fmt.configure({});
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().message.find("'MJPG' is not one of"), std::string::npos) << st.error().message;

  // Behind the camera service: a transport error is "no fresh frame", counted, and retried.
  o.pixel_format = "Y16";
  o.device = "/nonexistent/video7";
  V4l2Camera cam(o, clock);
  ToucanCalibration cal = simulated_toucan_calibration(160, 12);
  CameraService svc(cam, cal, {}, 1'000'000'000);
  Cube c;
  for (int i = 0; i < 3; ++i) {
    auto r = svc.next(c, 0, 0);
    ASSERT_TRUE(r);
    EXPECT_FALSE(*r);
  }
  EXPECT_EQ(cam.configure_calls(), 3) << "reconnect attempted on every call";
  EXPECT_NE(svc.status().last_error.find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace msvs
