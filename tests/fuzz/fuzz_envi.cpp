// libFuzzer target: the ENVI reader (header text + raw data). Input: the header's length (2 bytes,
// little-endian), the header, then the data file's bytes.
#include <cstdlib>

#include "fuzz_util.hpp"
#include "msvs/drivers/cube_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string hdr = msvs::fuzz::scratch(".hdr"), img = msvs::fuzz::scratch(".img");
  if (size < 2) return 0;
  std::size_t n = data[0] | (static_cast<std::size_t>(data[1]) << 8);
  n = std::min(n, size - 2);
  msvs::fuzz::write_file(hdr, data + 2, n);
  msvs::fuzz::write_file(img, data + 2 + n, size - 2 - n);
  auto r = msvs::read_envi(hdr);
  if (r) {
    const msvs::Cube& c = r.value();
    if (c.bands() <= 0 || c.width() <= 0 || c.height() <= 0) std::abort();
  } else if (r.error().message.find("msvs-fuzz-") == std::string::npos) {
    std::abort();  // every error names the file
  }
  return 0;
}
