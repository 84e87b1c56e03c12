// libFuzzer target: the encoder weights file parser (magic, version, architecture, tensor table,
// CRC-32). A corrupt file is an error naming it; a parsed one is internally consistent.
#include <cstdlib>
#include <span>

#include "msvs/fusion/weights.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto r = msvs::parse_weights(std::span<const std::uint8_t>(data, size), "fuzz.msvsw");
  if (!r && r.error().message.find("fuzz.msvsw") == std::string::npos) std::abort();
  return 0;
}
