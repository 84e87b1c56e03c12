// libFuzzer target for the AgileX V2 decoder and the driver state machine that consumes it.
// Input bytes: [id_hi id_lo flags dlc data0..7] repeated. Checks: decode never crashes or reads past
// the DLC (ASan), re-encoding a decoded frame is a fixed point (encode(decode(encode(decode(f)))) ==
// encode(decode(f))), and the state machine never commands motion unless it is READY.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "msvs/drivers/agilex_base.hpp"
#include "msvs/drivers/agilex_v2.hpp"

using namespace msvs;
using namespace msvs::agilex;

namespace {
CanFrame reencode(const Message& m) {
  return std::visit(
      [](const auto& x) -> CanFrame {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, MotionCommand>) {
          Limits wide;
          wide.max_linear_mps = wide.max_angular_radps = wide.max_lateral_mps = wide.max_steering_rad = 1e9;
          return encode(x, wide);
        } else {
          return encode(x);
        }
      },
      m);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ScoutMiniBase base;
  base.start(0);
  std::vector<CanFrame> out;
  std::int64_t t = 0;
  for (std::size_t off = 0; off + 4 <= size; off += 12) {
    CanFrame f;
    f.id = static_cast<std::uint32_t>((data[off] << 8) | data[off + 1]) & 0x7FF;
    const std::uint8_t flags = data[off + 2];
    f.extended = (flags & 1) != 0;
    f.rtr = (flags & 2) != 0;
    f.error = (flags & 4) != 0;
    if (f.extended) f.id |= static_cast<std::uint32_t>(flags) << 21;
    f.dlc = static_cast<std::uint8_t>(data[off + 3] % 16);  // DLCs above 8 must be rejected
    for (std::size_t i = 0; i < 8 && off + 4 + i < size; ++i) f.data[i] = data[off + 4 + i];
    auto d = decode(f);
    if (auto* m = std::get_if<Message>(&d)) {
      const CanFrame g = reencode(*m);
      auto d2 = decode(g);
      auto* m2 = std::get_if<Message>(&d2);
      if (m2 == nullptr) std::abort();
      const CanFrame h = reencode(*m2);
      if (to_string(g) != to_string(h)) std::abort();
    }
    CanRx rx;
    rx.frame = f;
    t += 1'000'000 * (1 + (flags >> 4));
    rx.mono_time_ns = t;
    base.on_frame(rx);
    base.set_command(1.0, 0.5, t);
    out.clear();
    base.poll(t, out);
    for (const CanFrame& o : out) {
      if (o.id == kIdMotionCommand && base.state() != BaseState::kReady) {
        auto od = decode(o);
        const auto& mc = std::get<MotionCommand>(std::get<Message>(od));
        if (mc.linear_mps != 0.0 || mc.angular_radps != 0.0) std::abort();
      }
    }
  }
  return 0;
}
