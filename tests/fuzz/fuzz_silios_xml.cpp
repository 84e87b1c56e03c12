// libFuzzer target: SILIOS' per-unit characteristics XML (libxml2 underneath).
#include <cstdlib>

#include "msvs/drivers/silios_xml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string xml(reinterpret_cast<const char*>(data), size);
  auto r = msvs::parse_silios_characteristics(xml, "fuzz.xml");
  if (!r && r.error().message.find("fuzz.xml") == std::string::npos) std::abort();
  return 0;
}
