// A single-producer frame ring in POSIX shared memory: the Aravis bridge process (dynamic, links
// Aravis) writes raw frames, the static firmware reads them (ShmRingCamera, a hal RawCamera). Each
// slot is guarded by a sequence lock (begin/end counters), so a reader never takes a torn frame;
// the reader takes the newest complete frame. Layout (all little-endian, 64-byte aligned):
//   header: magic "MSVSRING", version 1, slots, slot_bytes, width, height, bits, write count
//   slot i: begin, end, frame sequence, timestamp (ns), byte count, then slot_bytes of pixels
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "msvs/hal/camera.hpp"
#include "msvs/hal/can.hpp"  // Clock

namespace msvs {

struct ShmRingHeader {
  char magic[8];
  std::uint32_t version, slots, slot_bytes, width, height, bits;
  alignas(64) std::atomic<std::uint64_t> written;  // frames published so far
};
struct ShmSlotHeader {
  std::atomic<std::uint64_t> begin, end;  // seqlock: equal and non-zero when the slot is consistent
  std::uint64_t frame_sequence;
  std::int64_t timestamp_ns;
  std::uint32_t bytes;
  std::uint32_t pad_[7];
};
static_assert(sizeof(ShmSlotHeader) == 64);

class ShmRing {
 public:
  // Writer: creates (or re-creates) the named segment.
  static Result<std::unique_ptr<ShmRing>> create(const std::string& name, std::uint32_t slots, std::uint32_t width,
                                                 std::uint32_t height, std::uint32_t bits);
  // Reader: opens an existing segment and checks its header.
  static Result<std::unique_ptr<ShmRing>> open(const std::string& name);
  ~ShmRing();
  ShmRing(const ShmRing&) = delete;
  ShmRing& operator=(const ShmRing&) = delete;

  void publish(const std::uint16_t* pixels, std::size_t count, std::uint64_t sequence, std::int64_t timestamp_ns);
  // Newest complete frame newer than `after` (count of frames written); false when none or torn.
  bool take_newest(RawFrame& out, std::uint64_t& after, std::uint64_t* torn = nullptr);
  [[nodiscard]] const ShmRingHeader& header() const { return *hdr_; }

 private:
  ShmRing(void* base, std::size_t size, std::string name, bool owner);
  ShmSlotHeader* slot(std::uint32_t i) const;
  void* base_;
  std::size_t size_;
  std::string name_;
  bool owner_;
  ShmRingHeader* hdr_;
  std::uint32_t slots_ = 0, slot_bytes_ = 0, width_ = 0, height_ = 0, bits_ = 0;  // fixed at open
};

// The firmware side: frames from the ring as a RawCamera (settings are the bridge's business: it
// applies them on every connect).
class ShmRingCamera final : public RawCamera {
 public:
  ShmRingCamera(std::string name, const Clock& clock) : name_(std::move(name)), clock_(clock) {}
  Status configure(const CameraSettings& s) override;
  Result<bool> grab(RawFrame& out, std::int64_t deadline_ns) override;
  [[nodiscard]] const char* name() const override { return "shm-ring"; }
  [[nodiscard]] std::uint64_t torn() const { return torn_; }

 private:
  std::string name_;
  const Clock& clock_;
  std::unique_ptr<ShmRing> ring_;
  std::uint64_t after_ = 0, torn_ = 0;
  std::int64_t last_frame_ns_ = -1;
};

}  // namespace msvs
