// libFuzzer target: msvs mcap recover on any file (a recording cut, corrupted or made up). It must
// stop at the first bad record with a reason, never read outside the input, and whatever it writes
// must read back as a complete file.
#include <cstdlib>

#include "fuzz_util.hpp"
#include "msvs/drivers/mcap.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string in = msvs::fuzz::scratch(".mcap"), out = msvs::fuzz::scratch("-out.mcap"),
                           again = msvs::fuzz::scratch("-again.mcap");
  msvs::fuzz::write_file(in, data, size);
  auto r = msvs::mcap::recover(in, out);
  if (!r) return 0;
  auto back = msvs::mcap::recover(out, again);
  if (!back || !back->had_data_end || back->messages != r->messages) std::abort();
  return 0;
}
