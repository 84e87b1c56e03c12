#include "msvs/drivers/foxglove_ws.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <deque>
#include <nlohmann/json.hpp>

namespace msvs {

namespace ws {

std::array<std::uint8_t, 20> sha1(const std::string& data) {
  std::uint32_t h[5] = {0x67452301u, 0xEFCDAB89u, 0x98BADCFEu, 0x10325476u, 0xC3D2E1F0u};
  std::vector<std::uint8_t> m(data.begin(), data.end());
  const std::uint64_t bits = static_cast<std::uint64_t>(m.size()) * 8;
  m.push_back(0x80);
  while (m.size() % 64 != 56) m.push_back(0);
  for (int i = 7; i >= 0; --i) m.push_back(static_cast<std::uint8_t>(bits >> (8 * i)));
  auto rol = [](std::uint32_t x, int k) { return (x << k) | (x >> (32 - k)); };
  for (std::size_t blk = 0; blk < m.size(); blk += 64) {
    std::uint32_t w[80];
    for (std::size_t i = 0; i < 16; ++i)
      w[i] = (std::uint32_t{m[blk + 4 * i]} << 24) | (std::uint32_t{m[blk + 4 * i + 1]} << 16) |
             (std::uint32_t{m[blk + 4 * i + 2]} << 8) | std::uint32_t{m[blk + 4 * i + 3]};
    for (int i = 16; i < 80; ++i) w[i] = rol(w[i - 3] ^ w[i - 8] ^ w[i - 14] ^ w[i - 16], 1);
    std::uint32_t a = h[0], b = h[1], c = h[2], d = h[3], e = h[4];
    for (int i = 0; i < 80; ++i) {
      std::uint32_t f = 0, k = 0;
      if (i < 20) {
        f = (b & c) | (~b & d);
        k = 0x5A827999u;
      } else if (i < 40) {
        f = b ^ c ^ d;
        k = 0x6ED9EBA1u;
      } else if (i < 60) {
        f = (b & c) | (b & d) | (c & d);
        k = 0x8F1BBCDCu;
      } else {
        f = b ^ c ^ d;
        k = 0xCA62C1D6u;
      }
      const std::uint32_t t = rol(a, 5) + f + e + k + w[i];
      e = d;
      d = c;
      c = rol(b, 30);
      b = a;
      a = t;
    }
    h[0] += a;
    h[1] += b;
    h[2] += c;
    h[3] += d;
    h[4] += e;
  }
  std::array<std::uint8_t, 20> out{};
  for (int i = 0; i < 20; ++i)
    out[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(h[i / 4] >> (24 - 8 * (i % 4)));
  return out;
}

std::string base64(const std::uint8_t* p, std::size_t n) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string s;
  s.reserve((n + 2) / 3 * 4);
  for (std::size_t i = 0; i < n; i += 3) {
    const std::uint32_t v = (std::uint32_t{p[i]} << 16) | (i + 1 < n ? std::uint32_t{p[i + 1]} << 8 : 0u) |
                            (i + 2 < n ? std::uint32_t{p[i + 2]} : 0u);
    s += t[(v >> 18) & 63];
    s += t[(v >> 12) & 63];
    s += i + 1 < n ? t[(v >> 6) & 63] : '=';
    s += i + 2 < n ? t[v & 63] : '=';
  }
  return s;
}

std::string accept_key(const std::string& client_key) {
  const auto d = sha1(client_key + "258EAFA5-E914-47DA-95CA-C5AB0DC85B11");
  return base64(d.data(), d.size());
}

std::vector<std::uint8_t> frame_header(std::uint8_t opcode, std::size_t payload) {
  std::vector<std::uint8_t> h{static_cast<std::uint8_t>(0x80 | opcode)};
  if (payload < 126) {
    h.push_back(static_cast<std::uint8_t>(payload));
  } else if (payload <= 0xFFFF) {
    h.push_back(126);
    h.push_back(static_cast<std::uint8_t>(payload >> 8));
    h.push_back(static_cast<std::uint8_t>(payload));
  } else {
    h.push_back(127);
    for (int i = 7; i >= 0; --i) h.push_back(static_cast<std::uint8_t>(static_cast<std::uint64_t>(payload) >> (8 * i)));
  }
  return h;
}

int parse_client_frame(const std::uint8_t* buf, std::size_t n, std::size_t max_payload, Frame& f, std::size_t& used,
                       std::string& why) {
  if (n < 2) return 0;
  if ((buf[0] & 0x70) != 0) {
    why = "reserved bits set";
    return -1;
  }
  if ((buf[1] & 0x80) == 0) {
    why = "client frame not masked";
    return -1;
  }
  f.fin = (buf[0] & 0x80) != 0;
  f.opcode = buf[0] & 0x0F;
  std::uint64_t len = buf[1] & 0x7F;
  std::size_t at = 2;
  if (len == 126) {
    if (n < 4) return 0;
    len = (std::uint64_t{buf[2]} << 8) | buf[3];
    at = 4;
  } else if (len == 127) {
    if (n < 10) return 0;
    len = 0;
    for (int i = 0; i < 8; ++i) len = (len << 8) | buf[2 + i];
    at = 10;
  }
  if ((f.opcode & 0x08) != 0 && (len > 125 || !f.fin)) {
    why = "malformed control frame";
    return -1;
  }
  if (len > max_payload) {
    why = "frame of " + std::to_string(len) + " bytes (limit " + std::to_string(max_payload) + ")";
    return -1;
  }
  if (n < at + 4 + len) return 0;
  const std::uint8_t* mask = buf + at;
  at += 4;
  f.payload.resize(static_cast<std::size_t>(len));
  for (std::size_t i = 0; i < len; ++i) f.payload[i] = buf[at + i] ^ mask[i & 3];
  used = at + static_cast<std::size_t>(len);
  return 1;
}

}  // namespace ws

namespace {

constexpr std::size_t kMaxRequest = 8192;
constexpr std::size_t kMaxClientMessage = 64 * 1024;
const char* kSubprotocol = "foxglove.websocket.v1";

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  const auto e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

}  // namespace

struct FoxgloveServer::Client {
  int fd = -1;
  bool open = false;     // handshake done
  bool closing = false;  // close after the queue drains (or after 25 polls)
  int closing_polls = 0;
  std::string request;
  std::vector<std::uint8_t> in;
  std::vector<std::uint8_t> message;  // a fragmented text message being assembled
  std::uint8_t message_op = 0;
  std::deque<std::vector<std::uint8_t>> out;
  std::size_t out_front = 0;  // bytes of out.front() already sent
  std::size_t out_bytes = 0;
  std::map<std::uint32_t, std::uint16_t> subs;  // subscription id -> channel
};

FoxgloveServer::FoxgloveServer() = default;
FoxgloveServer::~FoxgloveServer() { stop(); }

Status FoxgloveServer::start(const WsServerOptions& opt, const std::vector<TelemetryChannel>& channels,
                             const std::vector<std::uint16_t>& latched) {
  opt_ = opt;
  channels_ = channels;
  const auto colon = opt.address.rfind(':');
  if (colon == std::string::npos) return bad_input("telemetry.ws: '" + opt.address + "' is not host:port");
  const std::string host = opt.address.substr(0, colon);
  char* end = nullptr;
  const long port = std::strtol(opt.address.c_str() + colon + 1, &end, 10);
  if (end == nullptr || *end != 0 || colon + 1 == opt.address.size() || port < 0 || port > 65535)
    return bad_input("telemetry.ws: bad port in '" + opt.address + "'");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (::inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1)
    return bad_input("telemetry.ws: '" + host + "' is not an IPv4 address");
  if ((ntohl(a.sin_addr.s_addr) >> 24) != 127 && !opt.allow_remote)
    return bad_input("telemetry.ws: " + host + " is not a loopback address (set telemetry.ws_allow_remote = true)");
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) return runtime_error(std::string("telemetry.ws: socket: ") + std::strerror(errno));
  const int one = 1;
  (void)::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_fd_, 8) != 0) {
    const std::string e = std::strerror(errno);
    ::close(listen_fd_);
    listen_fd_ = -1;
    return runtime_error("telemetry.ws: cannot listen on " + opt.address + ": " + e);
  }
  socklen_t len = sizeof a;
  (void)::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  nlohmann::json adv = {{"op", "advertise"}, {"channels", nlohmann::json::array()}};
  for (const TelemetryChannel& c : channels)
    adv["channels"].push_back({{"id", c.id},
                               {"topic", c.topic},
                               {"encoding", c.encoding},
                               {"schemaName", c.schema_name},
                               {"schema", c.schema},
                               {"schemaEncoding", c.schema_encoding}});
  advertise_ = adv.dump();
  for (std::uint16_t id : latched) latched_[id] = {0, {}};
  th_ = std::thread([this] { run(); });
  return ok_status();
}

void FoxgloveServer::stop() {
  if (!th_.joinable()) return;
  stop_ = true;
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof one);
  th_.join();
  for (auto& c : clients_) ::close(c->fd);
  clients_.clear();
  ::close(listen_fd_);
  ::close(wake_fd_);
  listen_fd_ = wake_fd_ = -1;
}

std::uint64_t FoxgloveServer::dropped() const {
  std::lock_guard<std::mutex> l(m_);
  return stats_.dropped;
}

WsServerStats FoxgloveServer::stats() const {
  std::lock_guard<std::mutex> l(m_);
  WsServerStats s = stats_;
  s.clients_now = static_cast<std::uint64_t>(
      std::count_if(clients_.begin(), clients_.end(), [](const auto& c) { return c->open && !c->closing; }));
  return s;
}

void FoxgloveServer::enqueue(Client& c, std::vector<std::uint8_t> bytes, bool droppable) {
  if (c.closing) return;
  // Over the limit with something queued: dropped (a message larger than the limit still goes out
  // to a client that has taken everything before it).
  if (droppable && c.out_bytes > 0 && c.out_bytes + bytes.size() > opt_.client_queue_bytes) {
    ++stats_.dropped;
    return;
  }
  if (c.out_bytes + bytes.size() > 2 * opt_.client_queue_bytes) {  // asks, never reads: hang up
    ++stats_.protocol_errors;
    c.closing = true;
    c.out.clear();
    c.out_bytes = 0;
    return;
  }
  c.out_bytes += bytes.size();
  c.out.push_back(std::move(bytes));
}

void FoxgloveServer::send_json(Client& c, const std::string& text) {
  std::vector<std::uint8_t> f = ws::frame_header(0x1, text.size());
  f.insert(f.end(), text.begin(), text.end());
  enqueue(c, std::move(f), false);
}

// Message data (foxglove.websocket.v1 binary opcode 0x01): subscription id u32, time u64, payload.
void FoxgloveServer::send_data(Client& c, std::uint32_t sub, std::int64_t t, const std::uint8_t* d, std::size_t n) {
  std::vector<std::uint8_t> f = ws::frame_header(0x2, 1 + 4 + 8 + n);
  f.reserve(f.size() + 13 + n);
  f.push_back(0x01);
  for (int i = 0; i < 4; ++i) f.push_back(static_cast<std::uint8_t>(sub >> (8 * i)));
  for (int i = 0; i < 8; ++i) f.push_back(static_cast<std::uint8_t>(static_cast<std::uint64_t>(t) >> (8 * i)));
  f.insert(f.end(), d, d + n);
  enqueue(c, std::move(f), true);
}

void FoxgloveServer::publish(std::uint16_t channel, std::int64_t time_ns, const std::uint8_t* data, std::size_t n) {
  bool pending = false;
  {
    std::lock_guard<std::mutex> l(m_);
    if (auto it = latched_.find(channel); it != latched_.end()) it->second = {time_ns, {data, data + n}};
    for (auto& c : clients_) {
      if (!c->open) continue;
      for (const auto& [sub, ch] : c->subs)
        if (ch == channel) send_data(*c, sub, time_ns, data, n);
      flush(*c);
      pending = pending || !c->out.empty();
    }
  }
  if (pending) {
    const std::uint64_t one = 1;
    (void)!::write(wake_fd_, &one, sizeof one);
  }
}

// Sends what the socket takes now (non-blocking); the rest waits for POLLOUT.
void FoxgloveServer::flush(Client& c) {
  while (!c.out.empty()) {
    const std::vector<std::uint8_t>& b = c.out.front();
    const ssize_t k = ::send(c.fd, b.data() + c.out_front, b.size() - c.out_front, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (k < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) return;
      c.closing = true;
      c.out.clear();
      c.out_bytes = 0;
      return;
    }
    c.out_front += static_cast<std::size_t>(k);
    if (c.out_front == b.size()) {
      c.out_bytes -= b.size();
      c.out.pop_front();
      c.out_front = 0;
      ++stats_.sent;
    }
  }
}

void FoxgloveServer::accept_clients() {
  for (;;) {
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;
    if (static_cast<int>(clients_.size()) >= opt_.max_clients) {
      static const char busy[] = "HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\n\r\n";
      (void)!::send(fd, busy, sizeof busy - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
      ::close(fd);
      continue;
    }
    const int one = 1;
    (void)::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    // A bounded kernel buffer: what a slow client cannot take waits in (and drops from) our queue.
    const int sndbuf = 256 * 1024;
    (void)::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof sndbuf);
    auto c = std::make_unique<Client>();
    c->fd = fd;
    clients_.push_back(std::move(c));
  }
}

// The opening handshake (RFC 6455 section 4.2): a GET with Upgrade: websocket, a key, version 13,
// and the subprotocol foxglove.websocket.v1 among those offered. False: the request is refused.
bool FoxgloveServer::handshake(Client& c) {
  std::string key, version, protocols, upgrade;
  std::size_t at = c.request.find("\r\n");
  const bool get = c.request.rfind("GET ", 0) == 0;
  while (at != std::string::npos) {
    const std::size_t next = c.request.find("\r\n", at + 2);
    const std::string line = c.request.substr(at + 2, next == std::string::npos ? std::string::npos : next - at - 2);
    const auto colon = line.find(':');
    if (colon != std::string::npos) {
      const std::string name = lower(trim(line.substr(0, colon)));
      const std::string value = trim(line.substr(colon + 1));
      if (name == "sec-websocket-key") key = value;
      if (name == "sec-websocket-version") version = value;
      if (name == "sec-websocket-protocol") protocols += value + ",";
      if (name == "upgrade") upgrade = lower(value);
    }
    at = next;
  }
  bool has_protocol = false;
  std::size_t p = 0;
  while (p < protocols.size()) {
    const std::size_t q = protocols.find(',', p);
    if (trim(protocols.substr(p, q - p)) == kSubprotocol) has_protocol = true;
    p = q + 1;
  }
  std::string refuse;
  if (!get || upgrade.find("websocket") == std::string::npos || key.empty())
    refuse = "not a WebSocket upgrade request";
  else if (version != "13")
    refuse = "WebSocket version " + version + " (expected 13)";
  else if (!has_protocol)
    refuse = std::string("subprotocol ") + kSubprotocol + " not offered";
  std::string reply;
  if (!refuse.empty()) {
    reply = "HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain\r\nSec-WebSocket-Version: 13\r\nContent-Length: " +
            std::to_string(refuse.size() + 1) + "\r\nConnection: close\r\n\r\n" + refuse + "\n";
  } else {
    reply = "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: " +
            ws::accept_key(key) + "\r\nSec-WebSocket-Protocol: " + kSubprotocol + "\r\n\r\n";
  }
  enqueue(c, std::vector<std::uint8_t>(reply.begin(), reply.end()), false);
  if (!refuse.empty()) {
    ++stats_.protocol_errors;
    flush(c);
    c.closing = true;
    return false;
  }
  c.open = true;
  ++stats_.clients_total;
  nlohmann::json info = {{"op", "serverInfo"},
                         {"name", opt_.name},
                         {"capabilities", nlohmann::json::array()},
                         {"supportedEncodings", nlohmann::json::array()},
                         {"metadata", nlohmann::json::object()},
                         {"sessionId", std::to_string(::getpid())}};
  send_json(c, info.dump());
  send_json(c, advertise_);
  return true;
}

void FoxgloveServer::on_text(Client& c, const std::string& text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  auto status = [&](int level, const std::string& m) {
    send_json(c, nlohmann::json{{"op", "status"}, {"level", level}, {"message", m}}.dump());
  };
  if (j.is_discarded() || !j.is_object() || !j.contains("op") || !j["op"].is_string()) {
    ++stats_.protocol_errors;
    return status(2, "not a JSON operation");
  }
  const std::string op = j["op"];
  if (op == "subscribe" && j.contains("subscriptions") && j["subscriptions"].is_array()) {
    for (const auto& s : j["subscriptions"]) {
      if (!s.is_object() || !s.contains("id") || !s.contains("channelId") || !s["id"].is_number_unsigned() ||
          !s["channelId"].is_number_unsigned()) {
        status(2, "subscribe: each subscription needs an id and a channelId");
        continue;
      }
      const auto sub = s["id"].get<std::uint32_t>();
      const auto ch = s["channelId"].get<std::uint32_t>();
      const bool known = std::any_of(channels_.begin(), channels_.end(), [&](const auto& x) { return x.id == ch; });
      if (!known || c.subs.count(sub) != 0u) {
        status(2, "subscribe: " + std::string(known ? "subscription id in use" : "no channel ") +
                      (known ? "" : std::to_string(ch)));
        continue;
      }
      c.subs[sub] = static_cast<std::uint16_t>(ch);
      if (auto it = latched_.find(static_cast<std::uint16_t>(ch)); it != latched_.end() && !it->second.second.empty())
        send_data(c, sub, it->second.first, it->second.second.data(), it->second.second.size());
    }
  } else if (op == "unsubscribe" && j.contains("subscriptionIds") && j["subscriptionIds"].is_array()) {
    for (const auto& s : j["subscriptionIds"])
      if (s.is_number_unsigned()) c.subs.erase(s.get<std::uint32_t>());
  } else {
    ++stats_.protocol_errors;
    status(2, "operation '" + op + "' is not supported by this server (read-only live view)");
  }
}

void FoxgloveServer::on_readable(Client& c) {
  std::uint8_t buf[16384];
  for (;;) {
    const ssize_t k = ::recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
    if (k == 0 || (k < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
      c.closing = true;
      c.out.clear();
      c.out_bytes = 0;
      return;
    }
    if (k < 0) break;
    if (!c.open) {
      c.request.append(reinterpret_cast<const char*>(buf), static_cast<std::size_t>(k));
      const auto end = c.request.find("\r\n\r\n");
      if (end == std::string::npos) {
        if (c.request.size() > kMaxRequest) {
          c.closing = true;
          ++stats_.protocol_errors;
          return;
        }
        continue;
      }
      if (!handshake(c)) return;
      c.in.assign(c.request.begin() + static_cast<std::ptrdiff_t>(end + 4), c.request.end());
      c.request.clear();
    } else {
      c.in.insert(c.in.end(), buf, buf + k);
    }
  }
  ws::Frame f;
  std::size_t used = 0;
  std::string why;
  for (;;) {
    const int r = ws::parse_client_frame(c.in.data(), c.in.size(), kMaxClientMessage, f, used, why);
    if (r == 0) break;
    if (r < 0) {
      ++stats_.protocol_errors;
      std::vector<std::uint8_t> close = ws::frame_header(0x8, 2);
      close.push_back(0x03);  // 1002 protocol error
      close.push_back(0xEA);
      enqueue(c, std::move(close), false);
      c.closing = true;
      return;
    }
    c.in.erase(c.in.begin(), c.in.begin() + static_cast<std::ptrdiff_t>(used));
    if (f.opcode == 0x8) {  // close: echo the status code, then hang up
      const std::size_t keep = std::min<std::size_t>(f.payload.size(), 2);
      std::vector<std::uint8_t> close = ws::frame_header(0x8, keep);
      close.insert(close.end(), f.payload.begin(), f.payload.begin() + static_cast<std::ptrdiff_t>(keep));
      enqueue(c, std::move(close), false);
      c.closing = true;
      return;
    }
    if (f.opcode == 0x9) {  // ping -> pong with the same payload
      std::vector<std::uint8_t> pong = ws::frame_header(0xA, f.payload.size());
      pong.insert(pong.end(), f.payload.begin(), f.payload.end());
      enqueue(c, std::move(pong), false);
      continue;
    }
    if (f.opcode == 0xA) continue;
    if (f.opcode == 0x1 || f.opcode == 0x2) {
      c.message_op = f.opcode;
      c.message = f.payload;
    } else if (f.opcode == 0x0) {
      c.message.insert(c.message.end(), f.payload.begin(), f.payload.end());
    }
    if (c.message.size() > kMaxClientMessage) {
      c.closing = true;
      ++stats_.protocol_errors;
      return;
    }
    if (!f.fin) continue;
    if (c.message_op == 0x1) {
      on_text(c, std::string(c.message.begin(), c.message.end()));
    } else {
      ++stats_.protocol_errors;
      send_json(c, R"({"op":"status","level":2,"message":"client publishing is not supported"})");
    }
    c.message.clear();
  }
}

void FoxgloveServer::run() {
  std::vector<pollfd> fds;
  while (!stop_) {
    fds.clear();
    fds.push_back({listen_fd_, POLLIN, 0});
    fds.push_back({wake_fd_, POLLIN, 0});
    {
      std::lock_guard<std::mutex> l(m_);
      for (auto& c : clients_) fds.push_back({c->fd, static_cast<short>(POLLIN | (c->out.empty() ? 0 : POLLOUT)), 0});
    }
    if (::poll(fds.data(), fds.size(), 200) < 0 && errno != EINTR) break;
    std::uint64_t drain = 0;
    if ((fds[1].revents & POLLIN) != 0) (void)!::read(wake_fd_, &drain, sizeof drain);
    std::lock_guard<std::mutex> l(m_);
    if ((fds[0].revents & POLLIN) != 0) accept_clients();
    for (std::size_t i = 2; i < fds.size() && i - 2 < clients_.size(); ++i) {
      Client& c = *clients_[i - 2];
      if (c.fd != fds[i].fd) continue;
      if ((fds[i].revents & (POLLIN | POLLHUP | POLLERR)) != 0) on_readable(c);
      flush(c);
    }
    // Hang up on closing clients whose last frames went out (or could not).
    clients_.erase(std::remove_if(clients_.begin(), clients_.end(),
                                  [](const std::unique_ptr<Client>& c) {
                                    if (!c->closing) return false;
                                    if (!c->out.empty() && ++c->closing_polls < 25) return false;
                                    ::close(c->fd);
                                    return true;
                                  }),
                   clients_.end());
  }
}

}  // namespace msvs
