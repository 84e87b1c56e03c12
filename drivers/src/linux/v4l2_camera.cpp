// V4L2 raw capture: see the header. Kernel UAPI: Documentation/userspace-api/media/v4l (mmap
// streaming, luma-only formats Y16/Y12/Y10/GREY, VIDIOC_S_PARM for the frame interval,
// V4L2_CID_EXPOSURE_ABSOLUTE in 100 us units).
#include "msvs/drivers/v4l2_camera.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

namespace msvs {
namespace {

int xioctl(int fd, unsigned long req, void* arg) {
  int r = 0;
  do {
    r = ::ioctl(fd, req, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

std::string fourcc_text(std::uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) s += static_cast<char>((f >> (8 * i)) & 0xFF);
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

struct FormatInfo {
  const char* name;
  std::uint32_t fourcc;
  int bytes;
};
constexpr FormatInfo kFormats[] = {
    {"Y16", V4L2_PIX_FMT_Y16, 2},
    {"Y12", V4L2_PIX_FMT_Y12, 2},
    {"Y10", V4L2_PIX_FMT_Y10, 2},
    {"GREY", V4L2_PIX_FMT_GREY, 1},
};

}  // namespace

V4l2Camera::~V4l2Camera() { close_device(); }

Error V4l2Camera::fail(const std::string& what, int err) {
  const std::string msg = "v4l2 " + o_.device + ": " + what + (err != 0 ? std::string(": ") + std::strerror(err) : "");
  close_device();
  return runtime_error(msg);
}

void V4l2Camera::close_device() {
  if (fd_ < 0) return;
  if (streaming_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    (void)xioctl(fd_, VIDIOC_STREAMOFF, &type);
    streaming_ = false;
  }
  for (Mapped& m : bufs_)
    if (m.data != nullptr) ::munmap(m.data, m.length);
  bufs_.clear();
  ::close(fd_);
  fd_ = -1;
}

Status V4l2Camera::open_and_stream() {
  const FormatInfo* fmt_info = nullptr;
  for (const FormatInfo& f : kFormats)
    if (o_.pixel_format == f.name) fmt_info = &f;
  if (fmt_info == nullptr)
    return bad_input("v4l2: pixel format '" + o_.pixel_format + "' is not one of Y16, Y12, Y10, GREY");
  if (o_.width <= 0 || o_.height <= 0) return bad_input("v4l2: no mosaic size (the calibration's sensor size)");

  fd_ = ::open(o_.device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) return fail("cannot open", errno);
  v4l2_capability cap{};
  if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) return fail("not a V4L2 device (VIDIOC_QUERYCAP)", errno);
  card_ = reinterpret_cast<const char*>(cap.card);
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) != 0 ? cap.device_caps : cap.capabilities;
  if ((caps & V4L2_CAP_VIDEO_CAPTURE) == 0) return fail("'" + card_ + "' has no single-planar video capture", 0);
  if ((caps & V4L2_CAP_STREAMING) == 0) return fail("'" + card_ + "' cannot stream (no V4L2_CAP_STREAMING)", 0);

  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  f.fmt.pix.width = static_cast<std::uint32_t>(o_.width);
  f.fmt.pix.height = static_cast<std::uint32_t>(o_.height);
  f.fmt.pix.pixelformat = fmt_info->fourcc;
  f.fmt.pix.field = V4L2_FIELD_NONE;
  if (xioctl(fd_, VIDIOC_S_FMT, &f) < 0) return fail("VIDIOC_S_FMT", errno);
  if (f.fmt.pix.pixelformat != fmt_info->fourcc || f.fmt.pix.width != static_cast<std::uint32_t>(o_.width) ||
      f.fmt.pix.height != static_cast<std::uint32_t>(o_.height)) {
    std::string offered;
    v4l2_fmtdesc d{};
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    for (d.index = 0; xioctl(fd_, VIDIOC_ENUM_FMT, &d) == 0 && d.index < 64; ++d.index)
      offered += (offered.empty() ? "" : ", ") + fourcc_text(d.pixelformat);
    return fail("asked for " + o_.pixel_format + " " + std::to_string(o_.width) + "x" + std::to_string(o_.height) +
                    ", the driver set " + fourcc_text(f.fmt.pix.pixelformat) + " " + std::to_string(f.fmt.pix.width) +
                    "x" + std::to_string(f.fmt.pix.height) + " (it offers " + offered + ")",
                0);
  }
  fourcc_ = f.fmt.pix.pixelformat;
  bytes_per_sample_ = fmt_info->bytes;
  stride_ = std::max<std::uint32_t>(f.fmt.pix.bytesperline, static_cast<std::uint32_t>(o_.width * bytes_per_sample_));
  image_bytes_ = stride_ * static_cast<std::uint32_t>(o_.height);

  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(std::max(2, o_.buffers));
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_REQBUFS, &req) < 0) return fail("VIDIOC_REQBUFS (mmap)", errno);
  if (req.count < 2) return fail("the driver granted " + std::to_string(req.count) + " buffer(s), 2 needed", 0);
  bufs_.resize(req.count);
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(fd_, VIDIOC_QUERYBUF, &b) < 0) return fail("VIDIOC_QUERYBUF", errno);
    void* p = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (p == MAP_FAILED) return fail("mmap of buffer " + std::to_string(i), errno);
    bufs_[i] = {p, b.length};
    if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) return fail("VIDIOC_QBUF", errno);
  }
  return ok_status();
}

void V4l2Camera::add_note(const std::string& n) { notes_ += (notes_.empty() ? "" : "; ") + n; }

Status V4l2Camera::apply_exposure(const CameraSettings& s, bool note_missing) {
  // A control the device lacks is a note (the loop can run on the device's own setting); a control
  // it has but refuses is an error.
  auto set_ctrl = [&](std::uint32_t id, double want, const char* what, double* got) -> Status {
    v4l2_queryctrl q{};
    q.id = id;
    if (xioctl(fd_, VIDIOC_QUERYCTRL, &q) < 0 || (q.flags & V4L2_CTRL_FLAG_DISABLED) != 0) {
      if (note_missing) add_note(std::string("no ") + what + " control");
      return ok_status();
    }
    v4l2_control c{};
    c.id = id;
    c.value = static_cast<std::int32_t>(std::clamp<double>(std::round(want), q.minimum, q.maximum));
    if (xioctl(fd_, VIDIOC_S_CTRL, &c) < 0) return fail(std::string("setting ") + what, errno);
    if (xioctl(fd_, VIDIOC_G_CTRL, &c) < 0) return fail(std::string("reading back ") + what, errno);
    if (got != nullptr) *got = c.value;
    return ok_status();
  };
  // Manual exposure and gain first: the automatic modes would override them.
  if (auto st = set_ctrl(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL, "exposure-mode", nullptr); !st) return st;
  double exp_units = 0;
  if (auto st = set_ctrl(V4L2_CID_EXPOSURE_ABSOLUTE, s.exposure_ms * 10.0, "exposure", &exp_units); !st) return st;
  applied_.exposure_ms = exp_units / 10.0;
  if (auto st = set_ctrl(V4L2_CID_AUTOGAIN, 0, "auto-gain", nullptr); !st) return st;
  if (auto st = set_ctrl(V4L2_CID_GAIN, s.gain, "gain", &applied_.gain); !st) return st;
  return ok_status();
}

Status V4l2Camera::apply_settings(const CameraSettings& s) {
  notes_.clear();
  applied_ = {0, 0, 0};
  if (auto st = apply_exposure(s, true); !st) return st;
  v4l2_streamparm p{};
  p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd_, VIDIOC_G_PARM, &p) == 0 && (p.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) != 0) {
    p.parm.capture.timeperframe.numerator = 1000;
    p.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(s.frame_rate_hz * 1000));
    if (xioctl(fd_, VIDIOC_S_PARM, &p) < 0) return fail("VIDIOC_S_PARM (frame rate)", errno);
    const auto& t = p.parm.capture.timeperframe;
    applied_.frame_rate_hz = t.numerator > 0 ? static_cast<double>(t.denominator) / t.numerator : 0;
  } else {
    add_note("no frame-rate control");
  }
  return ok_status();
}

Status V4l2Camera::set_exposure(const CameraSettings& s) {
  if (fd_ < 0 || !streaming_) return runtime_error("v4l2 " + o_.device + ": not streaming");
  if (auto st = apply_exposure(s, false); !st) return st;
  if (applied_.exposure_ms <= 0) return runtime_error("v4l2 " + o_.device + ": no exposure control");
  return ok_status();
}

Status V4l2Camera::configure(const CameraSettings& s) {
  ++configure_calls_;
  close_device();  // a reconnect starts from a fresh open: the device may be a new one after an unplug
  if (auto st = open_and_stream(); !st) return st;
  if (auto st = apply_settings(s); !st) return st;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (xioctl(fd_, VIDIOC_STREAMON, &type) < 0) return fail("VIDIOC_STREAMON", errno);
  streaming_ = true;
  return ok_status();
}

Result<bool> V4l2Camera::grab(RawFrame& out, std::int64_t deadline_ns) {
  if (fd_ < 0) return runtime_error("v4l2 " + o_.device + ": not open");
  const std::int64_t wait_ns = std::max<std::int64_t>(0, deadline_ns - clock_.now_ns());
  pollfd pfd{fd_, POLLIN, 0};
  const int n = ::poll(&pfd, 1, static_cast<int>(std::min<std::int64_t>(wait_ns / 1'000'000, 60'000)));
  if (n < 0) {
    if (errno == EINTR) return false;
    return fail("poll", errno);
  }
  if (n == 0) return false;
  if ((pfd.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0 && (pfd.revents & POLLIN) == 0)
    return fail("device error or gone (poll)", 0);

  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  if (xioctl(fd_, VIDIOC_DQBUF, &b) < 0) {
    if (errno == EAGAIN) return false;
    return fail("VIDIOC_DQBUF", errno);
  }
  if (b.index >= bufs_.size()) return fail("VIDIOC_DQBUF returned buffer " + std::to_string(b.index), 0);

  out.width = o_.width;
  out.height = o_.height;
  out.bits = o_.bits;
  out.sequence = b.sequence;
  out.timestamp_ns = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC
                         ? static_cast<std::int64_t>(b.timestamp.tv_sec) * 1'000'000'000 +
                               static_cast<std::int64_t>(b.timestamp.tv_usec) * 1000
                         : clock_.now_ns();
  // Only whole rows that arrived are kept; an errored buffer keeps none. Either way the frame is
  // incomplete and FrameHealth counts it as truncated.
  const std::uint32_t used = (b.flags & V4L2_BUF_FLAG_ERROR) != 0 ? 0 : std::min(b.bytesused, image_bytes_);
  const int rows = static_cast<int>(used / stride_);
  out.pixels.resize(static_cast<std::size_t>(rows) * static_cast<std::size_t>(o_.width));
  const auto* base = static_cast<const std::uint8_t*>(bufs_[b.index].data);
  for (int y = 0; y < rows; ++y) {
    const std::uint8_t* src = base + static_cast<std::size_t>(y) * stride_;
    std::uint16_t* dst = out.pixels.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(o_.width);
    if (bytes_per_sample_ == 2)
      std::memcpy(dst, src, static_cast<std::size_t>(o_.width) * 2);  // little-endian words (x86-64, aarch64)
    else
      for (int x = 0; x < o_.width; ++x) dst[x] = src[x];
  }
  if (xioctl(fd_, VIDIOC_QBUF, &b) < 0) return fail("VIDIOC_QBUF", errno);
  return true;
}

}  // namespace msvs
