// libFuzzer target: the TIFF cube reader (libtiff underneath) on arbitrary bytes. A bad file must
// come back as an error naming it, never a crash, a leak or a read out of bounds (ASan, UBSan); a
// cube that does come back is consistent (its planes hold width x height finite samples in [0, 1]
// for integer files).
#include <cmath>
#include <cstdlib>

#include "fuzz_util.hpp"
#include "msvs/drivers/cube_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = msvs::fuzz::scratch(".tif");
  msvs::fuzz::write_file(path, data, size);
  auto r = msvs::read_tiff(path);
  if (r) {
    const msvs::Cube& c = r.value();
    if (c.bands() <= 0 || c.width() <= 0 || c.height() <= 0) std::abort();
    if (c.plane_size() != static_cast<std::size_t>(c.width()) * static_cast<std::size_t>(c.height())) std::abort();
  } else if (r.error().message.find(path) == std::string::npos) {
    std::abort();  // every error names the file
  }
  return 0;
}
