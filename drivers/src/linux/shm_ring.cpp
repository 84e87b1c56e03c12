#include "msvs/drivers/shm_ring.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <new>
#include <thread>

namespace msvs {
namespace {
constexpr char kMagic[8] = {'M', 'S', 'V', 'S', 'R', 'I', 'N', 'G'};
constexpr std::size_t kHeaderBytes = 128;
std::size_t total_size(std::uint32_t slots, std::uint32_t slot_bytes) {
  return kHeaderBytes + static_cast<std::size_t>(slots) * (sizeof(ShmSlotHeader) + ((slot_bytes + 63u) & ~63u));
}
}  // namespace

ShmRing::ShmRing(void* base, std::size_t size, std::string name, bool owner)
    : base_(base), size_(size), name_(std::move(name)), owner_(owner), hdr_(static_cast<ShmRingHeader*>(base)) {
  // The geometry is read once, here (validated by open/create): the writer is another process and
  // may rewrite the header later; the reader never takes a size or a count from it again.
  slots_ = hdr_->slots;
  slot_bytes_ = hdr_->slot_bytes;
  width_ = hdr_->width;
  height_ = hdr_->height;
  bits_ = hdr_->bits;
}

ShmRing::~ShmRing() {
  ::munmap(base_, size_);
  if (owner_) ::shm_unlink(name_.c_str());
}

ShmSlotHeader* ShmRing::slot(std::uint32_t i) const {
  const std::size_t stride = sizeof(ShmSlotHeader) + ((slot_bytes_ + 63u) & ~63u);
  return reinterpret_cast<ShmSlotHeader*>(static_cast<char*>(base_) + kHeaderBytes + i * stride);
}

Result<std::unique_ptr<ShmRing>> ShmRing::create(const std::string& name, std::uint32_t slots, std::uint32_t width,
                                                 std::uint32_t height, std::uint32_t bits) {
  if (slots < 2 || slots > 64 || width == 0 || height == 0 || width > 16384 || height > 16384)
    return bad_input("shm ring: 2..64 slots and a frame size up to 16384x16384");
  const std::uint32_t slot_bytes = width * height * 2;
  const std::size_t size = total_size(slots, slot_bytes);
  ::shm_unlink(name.c_str());
  const int fd = ::shm_open(name.c_str(), O_CREAT | O_RDWR | O_EXCL, 0600);
  if (fd < 0) return runtime_error("shm ring '" + name + "': shm_open: " + std::strerror(errno));
  if (::ftruncate(fd, static_cast<off_t>(size)) != 0) {
    ::close(fd);
    return runtime_error("shm ring '" + name + "': ftruncate: " + std::strerror(errno));
  }
  void* p = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ::close(fd);
  if (p == MAP_FAILED) return runtime_error("shm ring '" + name + "': mmap: " + std::strerror(errno));
  std::memset(p, 0, size);
  auto* h = new (p) ShmRingHeader{};
  h->version = 1;
  h->slots = slots;
  h->slot_bytes = slot_bytes;
  h->width = width;
  h->height = height;
  h->bits = bits;
  h->written.store(0);
  std::atomic_thread_fence(std::memory_order_release);
  std::memcpy(h->magic, kMagic, 8);  // last: a reader sees a complete header or no magic
  return std::unique_ptr<ShmRing>(new ShmRing(p, size, name, true));
}

Result<std::unique_ptr<ShmRing>> ShmRing::open(const std::string& name) {
  const int fd = ::shm_open(name.c_str(), O_RDWR, 0);
  if (fd < 0) return runtime_error("shm ring '" + name + "': no such segment (is the camera bridge running?)");
  struct stat st {};
  if (::fstat(fd, &st) != 0 || static_cast<std::size_t>(st.st_size) < kHeaderBytes) {
    ::close(fd);
    return runtime_error("shm ring '" + name + "': segment too small");
  }
  const auto size = static_cast<std::size_t>(st.st_size);
  void* p = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  ::close(fd);
  if (p == MAP_FAILED) return runtime_error("shm ring '" + name + "': mmap: " + std::strerror(errno));
  auto* h = static_cast<ShmRingHeader*>(p);
  if (std::memcmp(h->magic, kMagic, 8) != 0 || h->version != 1 || h->slots < 2 || h->slots > 1024 ||
      h->slot_bytes > (1u << 30) || total_size(h->slots, h->slot_bytes) > size || h->width == 0 || h->height == 0 ||
      h->bits == 0 || h->bits > 16 || static_cast<std::uint64_t>(h->width) * h->height * 2 > h->slot_bytes) {
    ::munmap(p, size);
    return runtime_error("shm ring '" + name + "': not an msvs frame ring (bad magic, version or size)");
  }
  return std::unique_ptr<ShmRing>(new ShmRing(p, size, name, false));
}

void ShmRing::publish(const std::uint16_t* pixels, std::size_t count, std::uint64_t sequence,
                      std::int64_t timestamp_ns) {
  const std::uint64_t n = hdr_->written.load(std::memory_order_relaxed) + 1;
  ShmSlotHeader* s = slot(static_cast<std::uint32_t>((n - 1) % slots_));
  s->begin.store(n, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);
  const std::size_t bytes = std::min<std::size_t>(count * 2, slot_bytes_);
  std::memcpy(reinterpret_cast<char*>(s) + sizeof(ShmSlotHeader), pixels, bytes);
  s->frame_sequence = sequence;
  s->timestamp_ns = timestamp_ns;
  s->bytes = static_cast<std::uint32_t>(bytes);
  s->end.store(n, std::memory_order_release);
  hdr_->written.store(n, std::memory_order_release);
}

bool ShmRing::take_newest(RawFrame& out, std::uint64_t& after, std::uint64_t* torn) {
  const std::uint64_t n = hdr_->written.load(std::memory_order_acquire);
  if (n == 0 || n <= after) return false;
  ShmSlotHeader* s = slot(static_cast<std::uint32_t>((n - 1) % slots_));
  const std::uint64_t e = s->end.load(std::memory_order_acquire);
  if (e != n) {
    if (torn != nullptr) ++*torn;
    return false;
  }
  // A byte count other than the frame's (a broken or hostile writer) is a torn frame, never a read
  // past the slot.
  const std::uint32_t bytes = s->bytes;
  if (bytes != width_ * height_ * 2u) {
    if (torn != nullptr) ++*torn;
    return false;
  }
  out.width = static_cast<int>(width_);
  out.height = static_cast<int>(height_);
  out.bits = static_cast<int>(bits_);
  out.pixels.resize(bytes / 2);
  std::memcpy(out.pixels.data(), reinterpret_cast<char*>(s) + sizeof(ShmSlotHeader), bytes);
  out.sequence = s->frame_sequence;
  out.timestamp_ns = s->timestamp_ns;
  std::atomic_thread_fence(std::memory_order_acquire);
  if (s->begin.load(std::memory_order_relaxed) != n) {  // overwritten while we copied
    if (torn != nullptr) ++*torn;
    return false;
  }
  after = n;
  return true;
}

Status ShmRingCamera::configure(const CameraSettings&) {
  auto r = ShmRing::open(name_);
  if (!r) return r.error();
  ring_ = std::move(r.value());
  return ok_status();
}

Result<bool> ShmRingCamera::grab(RawFrame& out, std::int64_t deadline_ns) {
  if (!ring_) return runtime_error("shm-ring: not connected");
  if (last_frame_ns_ < 0) last_frame_ns_ = clock_.now_ns();
  for (;;) {
    if (ring_->take_newest(out, after_, &torn_)) {
      last_frame_ns_ = clock_.now_ns();
      return true;
    }
    const std::int64_t now = clock_.now_ns();
    if (now - last_frame_ns_ > 1'000'000'000) {
      // The bridge died or re-created the segment: reconnect (CameraService calls configure()).
      ring_.reset();
      after_ = 0;
      last_frame_ns_ = -1;
      return runtime_error("shm-ring '" + name_ + "': no frame for 1 s (camera bridge stopped?)");
    }
    if (now >= deadline_ns) return false;
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
}

}  // namespace msvs
