// V4L2 capture against the kernel's own virtual video driver (vivid, Debian's kernel, loaded in the
// HIL VM by run_vm.sh): the V4L2 transport streams a mono mosaic through the CameraService into
// calibrated cubes; vivid's error-injection controls drop buffers (sequence gaps), flag a buffer as
// corrupt (a truncated frame) and unplug the device; when the device is back the camera reconnects by
// itself and re-applies its gain.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <thread>

#include "msvs/drivers/camera_sources.hpp"
#include "msvs/drivers/socketcan.hpp"  // LinuxClock
#include "msvs/drivers/v4l2_camera.hpp"

namespace msvs {
namespace {

const char* kDevice = "/dev/video0";

// vivid's private controls, found by name (their ids are not UAPI).
class VividControls {
 public:
  bool open() {
    fd_ = ::open(kDevice, O_RDWR);
    return fd_ >= 0;
  }
  ~VividControls() { close(); }
  void close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  std::uint32_t find(const std::string& name) const {
    v4l2_queryctrl q{};
    q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
    while (::ioctl(fd_, VIDIOC_QUERYCTRL, &q) == 0) {
      if (name == reinterpret_cast<const char*>(q.name)) return q.id;
      q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
    }
    return 0;
  }
  bool set(std::uint32_t id, int value) const {
    v4l2_control c{id, value};
    return ::ioctl(fd_, VIDIOC_S_CTRL, &c) == 0;
  }
  int get(std::uint32_t id) const {
    v4l2_control c{id, 0};
    return ::ioctl(fd_, VIDIOC_G_CTRL, &c) == 0 ? c.value : -1;
  }
  bool has_format(std::uint32_t fourcc) const {
    v4l2_fmtdesc d{};
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    for (d.index = 0; ::ioctl(fd_, VIDIOC_ENUM_FMT, &d) == 0; ++d.index)
      if (d.pixelformat == fourcc) return true;
    return false;
  }

 private:
  int fd_ = -1;
};

// A 640x480 mosaic (one of vivid's webcam sizes) with the simulated unit's 4x4 macro-pixel: 160x120
// bands.
ToucanCalibration vivid_calibration(int bits) {
  ToucanCalibration cal = simulated_toucan_calibration(160, bits);
  cal.width = 640;
  cal.height = 480;
  cal.bit_depth = bits;
  cal.black_level = 0;
  cal.saturation = (1 << bits) - 1;
  cal.crosstalk.clear();
  cal.dark = Cube{};
  cal.flat = Cube{};
  return cal;
}

// Calls the service until it gives `good` frames or the time is up; returns the good ones.
int pump(CameraService& svc, const LinuxClock& clock, Cube& cube, int good, double seconds) {
  int n = 0;
  const std::int64_t end = clock.now_ns() + static_cast<std::int64_t>(seconds * 1e9);
  while (n < good && clock.now_ns() < end) {
    auto r = svc.next(cube, clock.now_ns(), clock.now_ns() + 300'000'000);
    if (r && *r) ++n;
    if (!r || !*r) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return n;
}

TEST(HilV4l2, StreamsCountsFaultsAndReconnectsToVivid) {
  VividControls ctl;
  ASSERT_TRUE(ctl.open()) << "no " << kDevice << " (vivid not loaded?)";
  const bool y16 = ctl.has_format(V4L2_PIX_FMT_Y16);
  ASSERT_TRUE(y16 || ctl.has_format(V4L2_PIX_FMT_GREY)) << "vivid offers neither Y16 nor GREY";
  const int bits = y16 ? 16 : 8;
  const std::uint32_t drop_id = ctl.find("Percentage of Dropped Buffers");
  const std::uint32_t error_id = ctl.find("Inject V4L2_BUF_FLAG_ERROR");
  const std::uint32_t unplug_id = ctl.find("Disconnect");
  ASSERT_NE(drop_id, 0u);
  ASSERT_NE(error_id, 0u);
  ASSERT_NE(unplug_id, 0u);

  LinuxClock clock;
  const ToucanCalibration cal = vivid_calibration(bits);
  V4l2Options o;
  o.device = kDevice;
  o.pixel_format = y16 ? "Y16" : "GREY";
  o.width = cal.width;
  o.height = cal.height;
  o.bits = bits;
  V4l2Camera cam(o, clock);
  const CameraSettings want{10.0, 31, 10.0};
  CameraService svc(cam, cal, want, 2'000'000'000, 1.0);

  // Streaming: good cubes at the calibration's band size, fresh sequence numbers and stamps.
  Cube cube;
  ASSERT_EQ(pump(svc, clock, cube, 10, 30), 10) << svc.status().last_error;
  EXPECT_EQ(cube.width(), 160);
  EXPECT_EQ(cube.height(), 120);
  EXPECT_EQ(cube.bands(), 10);
  EXPECT_NE(cam.card().find("vivid"), std::string::npos) << cam.card();
  EXPECT_EQ(cam.applied().gain, 31) << "gain applied and read back";
  EXPECT_EQ(cam.applied().frame_rate_hz, 10) << "frame interval 1/10 s applied";
  EXPECT_NE(cam.notes().find("no exposure control"), std::string::npos) << cam.notes();
  EXPECT_EQ(ctl.get(V4L2_CID_GAIN), 31);
  const RawFrame& f = svc.last_frame();
  EXPECT_GT(f.timestamp_ns, 0);
  EXPECT_LE(clock.now_ns() - f.timestamp_ns, 2'000'000'000) << "monotonic stamp of this clock";
  double mean = 0;
  for (const float v : cube.band(0)) mean += static_cast<double>(v);
  mean /= static_cast<double>(cube.plane_size());
  EXPECT_GT(mean, 0.01) << "vivid's test pattern is not black";
  const FrameHealthCounters before = svc.health();
  EXPECT_EQ(before.truncated, 0u);
  std::printf("vivid '%s' %s 640x480 -> 160x120x10; notes: %s; %llu frames, %llu good, %llu dropped\n",
              cam.card().c_str(), o.pixel_format.c_str(), cam.notes().c_str(),
              static_cast<unsigned long long>(before.frames), static_cast<unsigned long long>(before.good),
              static_cast<unsigned long long>(before.dropped));

  // A new exposure while streaming (the camera service's auto-exposure): vivid has no exposure
  // control, so the change is refused by name, and the stream goes on as configured.
  const auto changed = cam.set_exposure(CameraSettings{20.0, 31, 10.0});
  ASSERT_FALSE(changed);
  EXPECT_NE(changed.error().message.find("no exposure control"), std::string::npos) << changed.error().message;
  EXPECT_NE(changed.error().message.find(kDevice), std::string::npos) << changed.error().message;
  EXPECT_EQ(ctl.get(V4L2_CID_GAIN), 31);
  EXPECT_EQ(pump(svc, clock, cube, 4, 30), 4) << svc.status().last_error;

  // Sequence gaps: vivid drops half of its buffers (their sequence numbers are skipped). Frames
  // filled before the control took effect may still be queued (a CI run under load delivered 12
  // frames with a single gap), so pump in fours until the gaps show, up to 48 frames.
  ASSERT_TRUE(ctl.set(drop_id, 50));
  for (int k = 0; k < 12 && svc.health().dropped <= before.dropped + 3; ++k)
    EXPECT_EQ(pump(svc, clock, cube, 4, 30), 4);
  ASSERT_TRUE(ctl.set(drop_id, 0));
  EXPECT_GT(svc.health().dropped, before.dropped + 3) << "sequence gaps counted as dropped";

  // A buffer flagged as corrupt: counted truncated, never delivered.
  const std::uint64_t good_before = svc.health().good;
  ASSERT_TRUE(ctl.set(error_id, 1));
  EXPECT_EQ(pump(svc, clock, cube, 4, 30), 4);
  EXPECT_EQ(svc.health().truncated, 1u);
  EXPECT_EQ(svc.health().good, good_before + 4);

  // Unplug: vivid's "Disconnect" unregisters the node (every call fails, as after a USB unplug)
  // until the last handle is closed, then the device is back. Meanwhile its gain is changed, as the
  // TOUCAN's vendor driver resets it on connect: the camera must re-apply its own after reconnecting.
  ASSERT_TRUE(ctl.set(V4L2_CID_GAIN, 77));
  ASSERT_TRUE(ctl.set(unplug_id, 1));
  ctl.close();
  bool saw_unplug = false;
  for (int i = 0; i < 20 && !saw_unplug; ++i) {
    auto r = svc.next(cube, clock.now_ns(), clock.now_ns() + 300'000'000);
    ASSERT_TRUE(r);
    saw_unplug = !*r && !svc.status().connected;
  }
  ASSERT_TRUE(saw_unplug) << "the unplug reached the camera service as a transport error";
  EXPECT_EQ(svc.status().transport_errors, 1u);
  EXPECT_NE(svc.status().last_error.find(kDevice), std::string::npos) << svc.status().last_error;
  std::printf("unplugged: %s\n", svc.status().last_error.c_str());
  ASSERT_EQ(pump(svc, clock, cube, 5, 30), 5) << svc.status().last_error;
  EXPECT_TRUE(svc.status().connected);
  EXPECT_EQ(svc.health().reconnects, 1u);
  ASSERT_TRUE(ctl.open());
  EXPECT_EQ(ctl.get(V4L2_CID_GAIN), 31) << "gain re-applied after the reconnect";
  std::printf("after reconnect: %llu frames, %llu good, %llu dropped, %llu truncated, %llu reconnects\n",
              static_cast<unsigned long long>(svc.health().frames), static_cast<unsigned long long>(svc.health().good),
              static_cast<unsigned long long>(svc.health().dropped),
              static_cast<unsigned long long>(svc.health().truncated),
              static_cast<unsigned long long>(svc.health().reconnects));
}

}  // namespace
}  // namespace msvs
