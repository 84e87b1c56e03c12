// V4L2 raw capture behind hal/RawCamera: for camera bodies that have a kernel driver delivering the
// mono mosaic (UVC or a vendor V4L2 driver). Memory-mapped streaming (REQBUFS/QBUF/DQBUF) into a fixed
// set of buffers, poll() bounded by the caller's deadline, the driver's own sequence numbers and
// monotonic timestamps. A buffer flagged V4L2_BUF_FLAG_ERROR or with a short payload comes out as an
// incomplete frame, so FrameHealth counts it as truncated and the loop sees "no fresh frame". Any
// ioctl or poll error closes the device; the next configure() (CameraService calls it after every
// transport error) reopens it and applies format, frame rate, exposure and gain again, as the TOUCAN's
// vendor driver resets them on connect (SILIOS' TOUCAN documentation; docs/camera.md).
//
// Written on the kernel's UAPI (linux/videodev2.h) directly: libv4l2 would add format conversions we
// must not have (a raw mosaic) and is a shared library, while the firmware links statically.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "msvs/hal/camera.hpp"
#include "msvs/hal/can.hpp"  // Clock

namespace msvs {

struct V4l2Options {
  std::string device = "/dev/video0";
  // Y16, Y12, Y10 (16-bit little-endian words, least significant bits used: V4L2's luma-only
  // formats) or GREY (8-bit). The samples are passed on as they are; the calibration's bit depth,
  // black level and saturation describe them.
  std::string pixel_format = "Y16";
  int width = 0, height = 0;  // the mosaic: the calibration's sensor size
  int bits = 12;              // RawFrame::bits (the calibration's bit depth)
  int buffers = 4;
};

class V4l2Camera final : public RawCamera {
 public:
  V4l2Camera(V4l2Options o, const Clock& clock) : o_(std::move(o)), clock_(clock) {}
  ~V4l2Camera() override;
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  Status configure(const CameraSettings& s) override;
  // Exposure and gain controls on the streaming device (no restart).
  Status set_exposure(const CameraSettings& s) override;
  Result<bool> grab(RawFrame& out, std::int64_t deadline_ns) override;
  [[nodiscard]] const char* name() const override { return "v4l2"; }

  [[nodiscard]] bool is_open() const { return fd_ >= 0; }
  // What the device runs with, read back after configure() (a control the device lacks keeps 0).
  [[nodiscard]] const CameraSettings& applied() const { return applied_; }
  // Settings the device cannot take (e.g. "no exposure control"), found at configure().
  [[nodiscard]] const std::string& notes() const { return notes_; }
  [[nodiscard]] const std::string& card() const { return card_; }
  [[nodiscard]] int configure_calls() const { return configure_calls_; }

 private:
  Status open_and_stream();
  Status apply_settings(const CameraSettings& s);
  // Manual exposure and gain (a missing control is a note when note_missing).
  Status apply_exposure(const CameraSettings& s, bool note_missing);
  void add_note(const std::string& n);
  void close_device();
  Error fail(const std::string& what, int err);

  V4l2Options o_;
  const Clock& clock_;
  int fd_ = -1;
  std::uint32_t fourcc_ = 0, stride_ = 0, image_bytes_ = 0;
  int bytes_per_sample_ = 2;
  struct Mapped {
    void* data = nullptr;
    std::size_t length = 0;
  };
  std::vector<Mapped> bufs_;
  bool streaming_ = false;
  CameraSettings applied_{0, 0, 0};
  std::string notes_, card_;
  int configure_calls_ = 0;
};

}  // namespace msvs
