// libFuzzer target: the shared-memory frame ring read by the firmware while a hostile (or broken)
// bridge writes anything into it. A ring is created and opened once; each input overwrites the
// segment (header and slots) and the reader takes a frame: it must never read outside the segment
// nor trust a count or size the writer changed after the reader opened it.
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>

#include "msvs/drivers/shm_ring.hpp"

namespace {
struct Rig {
  std::unique_ptr<msvs::ShmRing> writer, reader;
  void* map = nullptr;
  std::size_t size = 0;
  Rig() {
    const std::string name = "/msvs-fuzz-ring-" + std::to_string(::getpid());
    writer = std::move(msvs::ShmRing::create(name, 3, 8, 8, 12).value());
    reader = std::move(msvs::ShmRing::open(name).value());
    const int fd = ::shm_open(name.c_str(), O_RDWR, 0);
    size = static_cast<std::size_t>(::lseek(fd, 0, SEEK_END));
    map = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    ::close(fd);
  }
};
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static Rig rig;
  std::memcpy(rig.map, data, std::min(size, rig.size));
  msvs::RawFrame f;
  std::uint64_t after = 0, torn = 0;
  if (rig.reader->take_newest(f, after, &torn) && f.pixels.size() * 2 > rig.size) std::abort();
  return 0;
}
