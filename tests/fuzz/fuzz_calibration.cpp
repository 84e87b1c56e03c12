// libFuzzer target: the TOUCAN unit calibration text (sensor, mosaic, bands, crosstalk). Refused
// text names the file; accepted text formats to a calibration that parses back.
#include <cstdlib>

#include "msvs/drivers/toucan.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto r = msvs::parse_toucan_calibration(text, "fuzz.cal", "/nonexistent");
  if (!r) {
    if (r.error().message.find("fuzz.cal") == std::string::npos) std::abort();
    return 0;
  }
  if (!msvs::parse_toucan_calibration(msvs::format_toucan_calibration(r.value()), "back", "/nonexistent")) std::abort();
  return 0;
}
