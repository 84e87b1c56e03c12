// libFuzzer target: messages from the ROS 2 bridge as msvs decodes them (a hostile or broken
// bridge process on the link socket): refused with a reason, or decoded into a message that
// encodes and decodes to itself.
#include <cstdlib>

#include "msvs/drivers/bridge_link.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto r = msvs::link::decode(data, size);
  if (!r) {
    if (r.error().message.empty()) std::abort();
    return 0;
  }
  const auto b = msvs::link::encode(r.value());
  auto again = msvs::link::decode(b.data(), b.size());
  if (!again || again.value().index() != r.value().index() || msvs::link::encode(again.value()) != b) std::abort();
  return 0;
}
