// SocketCAN raw socket (Linux kernel Documentation/networking/can.rst). Written against the kernel's
// own API rather than a library: Debian has no maintained C++ SocketCAN library, and the raw socket
// is a few system calls.
#include "msvs/drivers/socketcan.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <vector>

namespace msvs {
namespace {

std::string sys_error(const std::string& what, const std::string& iface) {
  return what + " on CAN interface '" + iface + "': " + std::strerror(errno);
}

// Milliseconds to wait until the deadline, rounded up, >= 0.
int poll_timeout_ms(std::int64_t deadline_mono_ns) {
  const std::int64_t left = deadline_mono_ns - monotonic_ns();
  if (left <= 0) return 0;
  return static_cast<int>((left + 999'999) / 1'000'000);
}

}  // namespace

std::int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
std::int64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

Result<std::unique_ptr<SocketCan>> SocketCan::open(const std::string& interface, const SocketCanOptions& opt) {
  if (interface.empty() || interface.size() >= IFNAMSIZ) {
    return bad_input("CAN interface name '" + interface + "' is empty or longer than " + std::to_string(IFNAMSIZ - 1));
  }
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) return runtime_error(sys_error("socket(PF_CAN) failed (kernel without CAN support?)", interface));
  auto fail = [&](const std::string& what) {
    Error e = runtime_error(sys_error(what, interface));
    ::close(fd);
    return e;
  };
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, interface.c_str(), interface.size() + 1);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) return fail("no such interface");
  // Every controller error class: bus-off, error-passive, lost arbitration, overflow...
  const can_err_mask_t err_mask = CAN_ERR_MASK;
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) < 0)
    return fail("CAN_RAW_ERR_FILTER");
  const int on = 1;
  if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0) return fail("SO_TIMESTAMPNS");
  if (::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) < 0) return fail("SO_RXQ_OVFL");
  if (opt.receive_own) {
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &on, sizeof on) < 0) return fail("CAN_RAW_RECV_OWN_MSGS");
  }
  if (opt.receive_buffer_bytes > 0) {
    if (::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &opt.receive_buffer_bytes, sizeof opt.receive_buffer_bytes) < 0) {
      return fail("SO_RCVBUF");
    }
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) return fail("bind");
  return std::unique_ptr<SocketCan>(new SocketCan(fd, interface));
}

SocketCan::~SocketCan() {
  if (fd_ >= 0) ::close(fd_);
}

Result<SendOutcome> SocketCan::send(const CanFrame& frame, std::int64_t deadline_mono_ns) {
  if (frame.dlc > 8) return bad_input("CAN frame with DLC " + std::to_string(frame.dlc) + " > 8 not sent");
  can_frame cf{};
  cf.can_id = frame.id & (frame.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  if (frame.extended) cf.can_id |= CAN_EFF_FLAG;
  if (frame.rtr) cf.can_id |= CAN_RTR_FLAG;
  if (frame.error) cf.can_id = (frame.id & CAN_ERR_MASK) | CAN_ERR_FLAG;  // test injection on vcan
  cf.len = frame.dlc;
  std::memcpy(cf.data, frame.data.data(), 8);
  for (;;) {
    const ssize_t n = ::write(fd_, &cf, sizeof cf);
    if (n == static_cast<ssize_t>(sizeof cf)) {
      ++stats_.tx;
      return SendOutcome::kSent;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == ENOBUFS)) {
      // Queue full. ENOBUFS does not make poll() wait for room, so wait in short steps.
      const int t = poll_timeout_ms(deadline_mono_ns);
      if (t == 0) {
        ++stats_.tx_full;
        return SendOutcome::kFull;
      }
      pollfd p{fd_, POLLOUT, 0};
      ::poll(&p, 1, t < 1 ? t : 1);
      continue;
    }
    ++stats_.io_errors;
    if (errno == ENETDOWN) {
      stats_.bus_off_now = true;
    }
    return runtime_error(sys_error("write", interface_));
  }
}

Result<std::optional<CanRx>> SocketCan::receive(std::int64_t deadline_mono_ns) {
  for (;;) {
    can_frame cf{};
    iovec iov{&cf, sizeof cf};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timespec)) + CMSG_SPACE(sizeof(std::uint32_t)) + 64];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN) {
        const int t = poll_timeout_ms(deadline_mono_ns);
        if (t == 0) return std::optional<CanRx>{};
        pollfd p{fd_, POLLIN, 0};
        const int r = ::poll(&p, 1, t);
        if (r < 0 && errno != EINTR) {
          ++stats_.io_errors;
          return runtime_error(sys_error("poll", interface_));
        }
        if (r == 0 && poll_timeout_ms(deadline_mono_ns) == 0) return std::optional<CanRx>{};
        continue;
      }
      ++stats_.io_errors;
      return runtime_error(sys_error("recvmsg", interface_));
    }
    if (n != static_cast<ssize_t>(sizeof cf)) {
      ++stats_.io_errors;  // a CAN FD frame on a classic socket cannot happen; count and skip anything short
      continue;
    }
    CanRx rx;
    rx.mono_time_ns = monotonic_ns();
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SCM_TIMESTAMPNS) {
        timespec ts{};
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        rx.kernel_time_ns = static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        std::uint32_t drops = 0;
        std::memcpy(&drops, CMSG_DATA(c), sizeof drops);
        stats_.overflow += drops - last_drop_count_;  // the kernel's counter is cumulative
        last_drop_count_ = drops;
      }
    }
    CanFrame& f = rx.frame;
    f.dlc = cf.len > 8 ? 8 : cf.len;
    std::memcpy(f.data.data(), cf.data, 8);
    if ((cf.can_id & CAN_ERR_FLAG) != 0) {
      f.error = true;
      f.id = cf.can_id & CAN_ERR_MASK;
      ++stats_.errors;
      if ((f.id & CAN_ERR_BUSOFF) != 0) {
        ++stats_.bus_off;
        stats_.bus_off_now = true;
      }
      if ((f.id & CAN_ERR_RESTARTED) != 0) stats_.bus_off_now = false;
      if ((f.id & CAN_ERR_CRTL) != 0 && (f.data[1] & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) != 0) {
        ++stats_.overflow;
      }
    } else {
      f.extended = (cf.can_id & CAN_EFF_FLAG) != 0;
      f.rtr = (cf.can_id & CAN_RTR_FLAG) != 0;
      f.id = cf.can_id & (f.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
      ++stats_.rx;
      stats_.bus_off_now = false;
    }
    return std::optional<CanRx>{rx};
  }
}

Status SocketCan::set_filters(std::span<const CanFilter> filters) {
  std::vector<can_filter> kf;
  kf.reserve(filters.size());
  for (const CanFilter& f : filters) kf.push_back(can_filter{f.id, f.mask});
  const void* p = kf.empty() ? nullptr : kf.data();
  // An empty list means "accept all": one filter with mask 0.
  can_filter all{0, 0};
  if (kf.empty()) p = &all;
  const socklen_t len = static_cast<socklen_t>((kf.empty() ? 1 : kf.size()) * sizeof(can_filter));
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, p, len) < 0)
    return runtime_error(sys_error("CAN_RAW_FILTER", interface_));
  return ok_status();
}

std::string candump_log_line(const CanRx& rx, const std::string& interface) {
  const std::int64_t t = rx.kernel_time_ns != 0 ? rx.kernel_time_ns : realtime_ns();
  char head[64];
  std::snprintf(head, sizeof head, "(%lld.%06lld) ", static_cast<long long>(t / 1'000'000'000),
                static_cast<long long>((t % 1'000'000'000) / 1000));
  std::string line = head;
  line += interface;
  line += ' ';
  const CanFrame& f = rx.frame;
  char id[16];
  if (f.error) {
    std::snprintf(id, sizeof id, "%08X#", static_cast<unsigned>(f.id | CAN_ERR_FLAG));
  } else if (f.extended) {
    std::snprintf(id, sizeof id, "%08X#", static_cast<unsigned>(f.id));
  } else {
    std::snprintf(id, sizeof id, "%03X#", static_cast<unsigned>(f.id));
  }
  line += id;
  if (f.rtr) {
    line += 'R';
  } else {
    static const char* hex = "0123456789ABCDEF";
    for (int i = 0; i < f.dlc && i < 8; ++i) {
      line += hex[f.data[static_cast<std::size_t>(i)] >> 4];
      line += hex[f.data[static_cast<std::size_t>(i)] & 0xF];
    }
  }
  return line;
}

Result<std::unique_ptr<CandumpWriter>> CandumpWriter::open(const std::string& path, std::string interface) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) return runtime_error("cannot write CAN log '" + path + "': " + std::strerror(errno));
  return std::unique_ptr<CandumpWriter>(new CandumpWriter(f, std::move(interface)));
}
CandumpWriter::~CandumpWriter() {
  if (f_ != nullptr) std::fclose(f_);
}
void CandumpWriter::write(const CanRx& rx) {
  const std::string l = candump_log_line(rx, interface_);
  std::fputs(l.c_str(), f_);
  std::fputc('\n', f_);
  ++lines_;
}

}  // namespace msvs
