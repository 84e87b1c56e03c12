#include "msvs/drivers/bridge_link.hpp"

#include <cmath>
#include <cstring>

namespace msvs::link {

namespace {

struct Out {
  std::vector<std::uint8_t> b;
  template <typename T>
  void le(T v) {
    for (std::size_t i = 0; i < sizeof(T); ++i)
      b.push_back(static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i)));
  }
  void f64(double v) {
    std::uint64_t u = 0;
    std::memcpy(&u, &v, 8);
    le(u);
  }
  // A fixed-size text field: NUL-padded, cut at `n` bytes.
  void text(const std::string& s, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) b.push_back(i < s.size() ? static_cast<std::uint8_t>(s[i]) : 0);
  }
};

struct In {
  const std::uint8_t* p;
  std::size_t n, at = 0;
  template <typename T>
  T le() {
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<std::uint64_t>(p[at + i]) << (8 * i);
    at += sizeof(T);
    return static_cast<T>(v);
  }
  double f64() {
    const auto u = le<std::uint64_t>();
    double v = 0;
    std::memcpy(&v, &u, 8);
    return v;
  }
  std::string text(std::size_t k) {
    std::size_t len = 0;
    while (len < k && p[at + len] != 0) ++len;
    std::string s(reinterpret_cast<const char*>(p + at), len);
    at += k;
    return s;
  }
};

constexpr std::size_t kHelloBytes = 2 + 2 + 32;
constexpr std::size_t kWelcomeBytes = 2 + 2 + 4;
constexpr std::size_t kRefusedBytes = 120;
constexpr std::size_t kCmdVelBytes = 16;
constexpr std::size_t kCommandBytes = 1 + 4;
constexpr std::size_t kCommandResultBytes = 4 + 1 + 120;
constexpr std::size_t kStateBytes = 8 + 1 + 3 * 8 + 4 * 8 + 1 + 16 + 16 + 16 + 8 + 3 * 8 + 4 + 8 + 1 + 1 + 1;
constexpr std::size_t kImageHeaderBytes = 8 + 2 + 2;

Type type_of(const Message& m) {
  static constexpr Type kTypes[] = {Type::kHello,   Type::kWelcome,       Type::kRefused, Type::kCmdVel,
                                    Type::kCommand, Type::kCommandResult, Type::kState,   Type::kImage};
  return kTypes[m.index()];
}

void payload(Out& o, const Message& m) {
  if (const auto* h = std::get_if<Hello>(&m)) {
    o.le(h->min_version);
    o.le(h->max_version);
    o.text(h->name, 32);
  } else if (const auto* w = std::get_if<Welcome>(&m)) {
    o.le(w->version);
    o.le(w->state_hz);
    o.le(w->session);
  } else if (const auto* r = std::get_if<Refused>(&m)) {
    o.text(r->reason, 120);
  } else if (const auto* c = std::get_if<CmdVel>(&m)) {
    o.f64(c->v);
    o.f64(c->w);
  } else if (const auto* k = std::get_if<Command>(&m)) {
    o.le(static_cast<std::uint8_t>(k->code));
    o.le(k->id);
  } else if (const auto* cr = std::get_if<CommandResult>(&m)) {
    o.le(cr->id);
    o.le(static_cast<std::uint8_t>(cr->ok ? 1 : 0));
    o.text(cr->text, 120);
  } else if (const auto* s = std::get_if<State>(&m)) {
    o.le(s->stamp_ns);
    o.le(static_cast<std::uint8_t>(s->odom_valid ? 1 : 0));
    for (double v : {s->odom_x, s->odom_y, s->odom_yaw, s->v_measured, s->w_measured, s->v_sent, s->w_sent}) o.f64(v);
    o.le(s->loop_state);
    o.text(s->loop_state_name, 16);
    o.text(s->phase, 16);
    o.text(s->base_state, 16);
    for (double v : {s->photometric_error, s->goal_x, s->goal_y, s->goal_yaw}) o.f64(v);
    o.le(s->faults);
    o.f64(s->battery_v);
    o.le(s->control_mode);
    o.le(s->vehicle_state);
    o.le(static_cast<std::uint8_t>(s->teleop_active ? 1 : 0));
  } else if (const auto* im = std::get_if<ImageMono8>(&m)) {
    o.le(im->stamp_ns);
    o.le(im->width);
    o.le(im->height);
    o.b.insert(o.b.end(), im->data.begin(), im->data.end());
  }
}

std::size_t fixed_size(Type t) {
  switch (t) {
    case Type::kHello:
      return kHelloBytes;
    case Type::kWelcome:
      return kWelcomeBytes;
    case Type::kRefused:
      return kRefusedBytes;
    case Type::kCmdVel:
      return kCmdVelBytes;
    case Type::kCommand:
      return kCommandBytes;
    case Type::kCommandResult:
      return kCommandResultBytes;
    case Type::kState:
      return kStateBytes;
    case Type::kImage:
      return 0;
  }
  return 0;
}

Result<Message> decode_payload(Type t, In& in) {
  switch (t) {
    case Type::kHello: {
      Hello h;
      h.min_version = in.le<std::uint16_t>();
      h.max_version = in.le<std::uint16_t>();
      h.name = in.text(32);
      if (h.min_version > h.max_version) return bad_input("link: hello: min version above max version");
      return Message{h};
    }
    case Type::kWelcome: {
      Welcome w;
      w.version = in.le<std::uint16_t>();
      w.state_hz = in.le<std::uint16_t>();
      w.session = in.le<std::uint32_t>();
      return Message{w};
    }
    case Type::kRefused:
      return Message{Refused{in.text(120)}};
    case Type::kCmdVel: {
      CmdVel c{in.f64(), in.f64()};
      if (!std::isfinite(c.v) || !std::isfinite(c.w)) return bad_input("link: cmd_vel: non-finite twist");
      return Message{c};
    }
    case Type::kCommand: {
      const auto code = in.le<std::uint8_t>();
      if (code < 1 || code > 3) return bad_input("link: command: unknown code " + std::to_string(code));
      Command k{static_cast<CommandCode>(code), in.le<std::uint32_t>()};
      return Message{k};
    }
    case Type::kCommandResult: {
      CommandResult r;
      r.id = in.le<std::uint32_t>();
      r.ok = in.le<std::uint8_t>() != 0;
      r.text = in.text(120);
      return Message{r};
    }
    case Type::kState: {
      State s;
      s.stamp_ns = in.le<std::int64_t>();
      s.odom_valid = in.le<std::uint8_t>() != 0;
      for (double* v : {&s.odom_x, &s.odom_y, &s.odom_yaw, &s.v_measured, &s.w_measured, &s.v_sent, &s.w_sent})
        *v = in.f64();
      s.loop_state = in.le<std::uint8_t>();
      s.loop_state_name = in.text(16);
      s.phase = in.text(16);
      s.base_state = in.text(16);
      for (double* v : {&s.photometric_error, &s.goal_x, &s.goal_y, &s.goal_yaw}) *v = in.f64();
      s.faults = in.le<std::uint32_t>();
      s.battery_v = in.f64();
      s.control_mode = in.le<std::uint8_t>();
      s.vehicle_state = in.le<std::uint8_t>();
      s.teleop_active = in.le<std::uint8_t>() != 0;
      return Message{s};
    }
    case Type::kImage: {
      if (in.n < kImageHeaderBytes) return bad_input("link: image: " + std::to_string(in.n) + " bytes");
      ImageMono8 im;
      im.stamp_ns = in.le<std::int64_t>();
      im.width = in.le<std::uint16_t>();
      im.height = in.le<std::uint16_t>();
      const std::size_t px = std::size_t{im.width} * im.height;
      if (px != in.n - kImageHeaderBytes)
        return bad_input("link: image: " + std::to_string(im.width) + "x" + std::to_string(im.height) + " but " +
                         std::to_string(in.n - kImageHeaderBytes) + " pixel bytes");
      im.data.assign(in.p + in.at, in.p + in.n);
      return Message{im};
    }
  }
  return bad_input("link: unknown message type");
}

}  // namespace

std::vector<std::uint8_t> encode(const Message& m) {
  Out body;
  payload(body, m);
  Out o;
  o.b = {'M', 'S', 'V', 'B'};
  o.le(kVersion);
  o.le(static_cast<std::uint16_t>(type_of(m)));
  o.le(static_cast<std::uint32_t>(body.b.size()));
  o.b.insert(o.b.end(), body.b.begin(), body.b.end());
  return std::move(o.b);
}

Result<Message> decode(const std::uint8_t* p, std::size_t n) {
  if (n < kHeaderBytes) return bad_input("link: message of " + std::to_string(n) + " bytes (header is 12)");
  if (std::memcmp(p, "MSVB", 4) != 0) return bad_input("link: bad magic");
  In h{p, kHeaderBytes, 4};
  const auto version = h.le<std::uint16_t>();
  const auto type = h.le<std::uint16_t>();
  const auto len = h.le<std::uint32_t>();
  if (version != kVersion)
    return bad_input("link: protocol version " + std::to_string(version) + " (this msvs speaks " +
                     std::to_string(kVersion) + ")");
  if (len != n - kHeaderBytes)
    return bad_input("link: payload length " + std::to_string(len) + " but " + std::to_string(n - kHeaderBytes) +
                     " bytes follow");
  const auto t = static_cast<Type>(type);
  const bool known = (type >= 1 && type <= 3) || (type >= 10 && type <= 12) || type == 20 || type == 21;
  if (!known) return bad_input("link: unknown message type " + std::to_string(type));
  const std::size_t want = fixed_size(t);
  if (t != Type::kImage && len != want)
    return bad_input("link: message type " + std::to_string(type) + " of " + std::to_string(len) + " bytes (expected " +
                     std::to_string(want) + ")");
  In in{p + kHeaderBytes, len};
  return decode_payload(t, in);
}

}  // namespace msvs::link
