// libFuzzer target: the firmware's TOML configuration (toml++ and the schema). Any text either
// parses into a configuration that passes the cross-key checks and dumps to a file that reads back
// identically, or is refused with a message naming the file.
#include <cstdlib>

#include "config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto r = msvs::parse_run_config(text, "fuzz.toml");
  if (!r) {
    if (r.error().message.rfind("fuzz.toml", 0) != 0) std::abort();
    return 0;
  }
  const std::string dump = msvs::dump_run_config(r.value());
  auto back = msvs::parse_run_config(dump, "dump");
  if (!back || msvs::dump_run_config(back.value()) != dump) std::abort();
  return 0;
}
