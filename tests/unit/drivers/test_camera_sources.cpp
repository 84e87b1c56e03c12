// Camera transports and the camera service: faults (unplug, truncated frame, sequence gap,
// duplicate) show in the counters and as "no fresh frame"; reconnect re-applies the settings;
// replay runs at its recorded rate.
#include <gtest/gtest.h>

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
      [&](Cube& c) {
        c = flat_cube(8, 0.25F + 0.01F * static_cast<float>(renders++ % 10));
        return ok_status();
      },
      clock);
  const CameraSettings settings{8.0, 2.0, 30.0};
  CameraService svc(cam, cal, settings, 100'000'000);
  Cube out;
  auto next = [&] {
    clock.t += 33'000'000;
    auto r = svc.next(out, clock.t, clock.t + 33'000'000);
    EXPECT_TRUE(r.ok());
    return r.ok() && *r;
  };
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
      [&](Cube& c) {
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
