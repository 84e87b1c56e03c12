// libFuzzer target: WebSocket client frames as the live-view server reads them from a socket
// (drivers/src/telemetry/foxglove_ws.cpp): any byte stream is parsed frame by frame, each frame
// consumed within the input, an oversize or malformed one refused with a reason.
#include <cstdlib>

#include "msvs/drivers/foxglove_ws.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::size_t at = 0;
  msvs::ws::Frame f;
  std::string why;
  while (at < size) {
    std::size_t used = 0;
    const int r = msvs::ws::parse_client_frame(data + at, size - at, 4096, f, used, why);
    if (r == 0) break;
    if (r < 0) {
      if (why.empty()) std::abort();
      break;
    }
    if (used == 0 || used > size - at || f.payload.size() > 4096) std::abort();
    at += used;
  }
  return 0;
}
