// The shared-memory frame ring between the camera bridge and the firmware: frames round-trip, the
// reader refuses a segment that is not a ring, and a writer that rewrites the header or a slot's byte
// count after the reader opened it gets torn frames, never a read outside the segment (the ASan
// build runs this too; tests/fuzz/fuzz_shm_ring.cpp searches the same ground).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstring>

#include "msvs/drivers/shm_ring.hpp"

namespace msvs {
namespace {

std::string ring_name(const char* tag) {
  return std::string("/msvs-test-ring-") + tag + "-" + std::to_string(::getpid());
}

struct Mapped {
  void* p = nullptr;
  std::size_t n = 0;
  explicit Mapped(const std::string& name) {
    const int fd = ::shm_open(name.c_str(), O_RDWR, 0);
    n = static_cast<std::size_t>(::lseek(fd, 0, SEEK_END));
    p = ::mmap(nullptr, n, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    ::close(fd);
  }
  ~Mapped() { ::munmap(p, n); }
  ShmRingHeader* header() const { return static_cast<ShmRingHeader*>(p); }
  ShmSlotHeader* slot(int i, std::uint32_t slot_bytes) const {
    return reinterpret_cast<ShmSlotHeader*>(static_cast<char*>(p) + 128 +
                                            static_cast<std::size_t>(i) * (64 + ((slot_bytes + 63) & ~63u)));
  }
};

TEST(ShmRing, FramesRoundTripNewestFirst) {
  const std::string name = ring_name("rt");
  auto w = ShmRing::create(name, 3, 4, 2, 12);
  ASSERT_TRUE(w.ok()) << w.error().message;
  auto r = ShmRing::open(name);
  ASSERT_TRUE(r.ok()) << r.error().message;
  std::uint16_t px[8];
  for (std::uint16_t k = 1; k <= 5; ++k) {
    for (int i = 0; i < 8; ++i) px[i] = static_cast<std::uint16_t>(k * 100 + i);
    (*w)->publish(px, 8, k, 1000 * k);
  }
  RawFrame f;
  std::uint64_t after = 0;
  ASSERT_TRUE((*r)->take_newest(f, after));
  EXPECT_EQ(f.sequence, 5u);
  EXPECT_EQ(f.width, 4);
  EXPECT_EQ(f.height, 2);
  ASSERT_EQ(f.pixels.size(), 8u);
  EXPECT_EQ(f.pixels[7], 507);
  EXPECT_FALSE((*r)->take_newest(f, after)) << "nothing newer";
}

TEST(ShmRing, ARingRewrittenByAHostileWriterGivesTornFramesNotReadsOutside) {
  const std::string name = ring_name("hostile");
  auto w = ShmRing::create(name, 2, 4, 2, 12);
  ASSERT_TRUE(w.ok());
  auto r = ShmRing::open(name);
  ASSERT_TRUE(r.ok());
  std::uint16_t px[8] = {};
  (*w)->publish(px, 8, 1, 1);
  Mapped m(name);
  // The slot claims more bytes than it holds.
  ShmSlotHeader* s = m.slot(0, 16);
  s->bytes = 1u << 30;
  RawFrame f;
  std::uint64_t after = 0, torn = 0;
  EXPECT_FALSE((*r)->take_newest(f, after, &torn));
  EXPECT_EQ(torn, 1u);
  // The header now claims one slot of a gigabyte: the reader keeps the geometry it opened with.
  s->bytes = 16;
  m.header()->slots = 1;
  m.header()->slot_bytes = 1u << 30;
  ASSERT_TRUE((*r)->take_newest(f, after, &torn));
  EXPECT_EQ(f.pixels.size(), 8u);
  // Zero slots would divide by zero.
  m.header()->slots = 0;
  (*w)->publish(px, 8, 2, 2);  // the writer's own geometry is fixed too
  EXPECT_TRUE((*r)->take_newest(f, after, &torn));
}

TEST(ShmRing, NotARingIsRefusedAtOpen) {
  const std::string name = ring_name("bad");
  auto w = ShmRing::create(name, 2, 4, 2, 12);
  ASSERT_TRUE(w.ok());
  {
    Mapped m(name);
    m.header()->width = 1000;  // frames larger than their slots
  }
  auto r = ShmRing::open(name);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("not an msvs frame ring"), std::string::npos) << r.error().message;
  EXPECT_FALSE(ShmRing::open(ring_name("none")).ok());
}

}  // namespace
}  // namespace msvs
