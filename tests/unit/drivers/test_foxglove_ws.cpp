// The Foxglove WebSocket server (drivers/src/telemetry/foxglove_ws.cpp): the RFC 6455 pieces against
// the RFC's own examples, and the server against a raw socket client on loopback. Foxglove's client
// library checks it end to end in tests/telemetry/check_live.mjs.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <nlohmann/json.hpp>
#include <thread>

#include "msvs/drivers/foxglove_ws.hpp"

using namespace msvs;

namespace {

std::string hex(const std::array<std::uint8_t, 20>& d) {
  std::string s;
  char b[3];
  for (std::uint8_t v : d) {
    std::snprintf(b, sizeof b, "%02x", v);
    s += b;
  }
  return s;
}

std::string b64(const std::string& s) { return ws::base64(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()); }

// A blocking loopback client that speaks just enough RFC 6455 to test the server.
class RawClient {
 public:
  explicit RawClient(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ok_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~RawClient() { ::close(fd_); }
  [[nodiscard]] bool ok() const { return ok_; }
  void send_raw(const std::string& s) {
    ASSERT_EQ(::send(fd_, s.data(), s.size(), MSG_NOSIGNAL), static_cast<ssize_t>(s.size()));
  }
  // Everything up to the end of the HTTP reply.
  std::string read_http() {
    std::string s;
    char c;
    while (s.find("\r\n\r\n") == std::string::npos && read_exact(&c, 1)) s += c;
    return s;
  }
  bool read_exact(void* p, std::size_t n) {
    auto* d = static_cast<char*>(p);
    while (n > 0) {
      pollfd pf{fd_, POLLIN, 0};
      if (::poll(&pf, 1, 5000) <= 0) return false;
      const ssize_t k = ::recv(fd_, d, n, 0);
      if (k <= 0) return false;
      d += k;
      n -= static_cast<std::size_t>(k);
    }
    return true;
  }
  // One server frame: false on timeout or a masked frame (servers never mask).
  bool read_frame(std::uint8_t& op, std::string& payload) {
    std::uint8_t h[2];
    if (!read_exact(h, 2) || (h[1] & 0x80) != 0) return false;
    op = h[0] & 0x0F;
    std::uint64_t len = h[1] & 0x7F;
    if (len == 126) {
      std::uint8_t e[2];
      if (!read_exact(e, 2)) return false;
      len = (std::uint64_t{e[0]} << 8) | e[1];
    } else if (len == 127) {
      std::uint8_t e[8];
      if (!read_exact(e, 8)) return false;
      len = 0;
      for (std::uint8_t v : e) len = (len << 8) | v;
    }
    payload.resize(static_cast<std::size_t>(len));
    return len == 0 || read_exact(payload.data(), payload.size());
  }
  void send_frame(std::uint8_t op, const std::string& payload) {
    std::string f;
    f += static_cast<char>(0x80 | op);
    const std::uint8_t mask[4] = {0x12, 0x34, 0x56, 0x78};
    if (payload.size() < 126) {
      f += static_cast<char>(0x80 | payload.size());
    } else {
      f += static_cast<char>(0x80 | 126);
      f += static_cast<char>(payload.size() >> 8);
      f += static_cast<char>(payload.size() & 0xFF);
    }
    f.append(reinterpret_cast<const char*>(mask), 4);
    for (std::size_t i = 0; i < payload.size(); ++i)
      f += static_cast<char>(payload[i] ^ static_cast<char>(mask[i & 3]));
    send_raw(f);
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
};

std::string upgrade(const std::string& protocol) {
  return "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
         "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n" +
         (protocol.empty() ? "" : "Sec-WebSocket-Protocol: " + protocol + "\r\n") + "\r\n";
}

std::vector<TelemetryChannel> channels() {
  return {{1, "/msvs/telemetry", "json", "msvs.Telemetry", "jsonschema", "{}"},
          {2, "/msvs/reference", "json", "foxglove.RawImage", "jsonschema", "{}"}};
}

}  // namespace

TEST(WebSocket, Sha1AndBase64MatchTheStandardsVectors) {
  EXPECT_EQ(hex(ws::sha1("abc")), "a9993e364706816aba3e25717850c26c9cd0d89d");  // FIPS 180-4 example
  EXPECT_EQ(hex(ws::sha1("")), "da39a3ee5e6b4b0d3255bfef95601890afd80709");
  EXPECT_EQ(hex(ws::sha1("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "84983e441c3bd26ebaae4aa1f95129e5e54670f1");
  EXPECT_EQ(b64(""), "");  // RFC 4648 section 10
  EXPECT_EQ(b64("f"), "Zg==");
  EXPECT_EQ(b64("fo"), "Zm8=");
  EXPECT_EQ(b64("foo"), "Zm9v");
  EXPECT_EQ(b64("foobar"), "Zm9vYmFy");
  EXPECT_EQ(ws::accept_key("dGhlIHNhbXBsZSBub25jZQ=="), "s3pPLMBiTxaQ9kYGzzhZRbK+xOo=");  // RFC 6455 section 1.3
}

TEST(WebSocket, ClientFramesParseAsTheRfcExamplesAndBadOnesAreRefused) {
  // RFC 6455 section 5.7: a masked text frame "Hello".
  const std::uint8_t hello[] = {0x81, 0x85, 0x37, 0xfa, 0x21, 0x3d, 0x7f, 0x9f, 0x4d, 0x51, 0x58};
  ws::Frame f;
  std::size_t used = 0;
  std::string why;
  ASSERT_EQ(ws::parse_client_frame(hello, sizeof hello, 1024, f, used, why), 1);
  EXPECT_EQ(used, sizeof hello);
  EXPECT_TRUE(f.fin);
  EXPECT_EQ(f.opcode, 1);
  EXPECT_EQ(std::string(f.payload.begin(), f.payload.end()), "Hello");
  for (std::size_t n = 0; n < sizeof hello; ++n)
    EXPECT_EQ(ws::parse_client_frame(hello, n, 1024, f, used, why), 0) << n;  // incomplete: wait
  const std::uint8_t unmasked[] = {0x81, 0x05, 0x48, 0x65, 0x6c, 0x6c, 0x6f};
  EXPECT_EQ(ws::parse_client_frame(unmasked, sizeof unmasked, 1024, f, used, why), -1);
  EXPECT_NE(why.find("masked"), std::string::npos);
  EXPECT_EQ(ws::parse_client_frame(hello, sizeof hello, 4, f, used, why), -1);  // over the limit
  EXPECT_NE(why.find("limit"), std::string::npos);
  const std::uint8_t rsv[] = {0xC1, 0x80, 0, 0, 0, 0};
  EXPECT_EQ(ws::parse_client_frame(rsv, sizeof rsv, 1024, f, used, why), -1);
  const std::uint8_t long_ping[] = {0x89, 0xFE, 0x00, 0x80};
  EXPECT_EQ(ws::parse_client_frame(long_ping, sizeof long_ping, 1024, f, used, why), -1);
  // Server frame headers: 7-bit, 16-bit and 64-bit lengths.
  EXPECT_EQ(ws::frame_header(2, 125).size(), 2u);
  EXPECT_EQ(ws::frame_header(2, 126).size(), 4u);
  EXPECT_EQ(ws::frame_header(2, 70000).size(), 10u);
}

TEST(FoxgloveServer, HandshakeAdvertiseSubscribeDataUnsubscribe) {
  FoxgloveServer srv;
  WsServerOptions o;
  o.address = "127.0.0.1:0";
  ASSERT_TRUE(srv.start(o, channels(), {2}));
  ASSERT_GT(srv.port(), 0);
  const std::string ref = "{\"ref\": 1}";
  srv.publish(2, 5, reinterpret_cast<const std::uint8_t*>(ref.data()), ref.size());  // latched, before anyone

  RawClient c(srv.port());
  ASSERT_TRUE(c.ok());
  c.send_raw(upgrade("foxglove.websocket.v1"));
  const std::string http = c.read_http();
  EXPECT_NE(http.find("101 Switching Protocols"), std::string::npos) << http;
  EXPECT_NE(http.find("Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo="), std::string::npos);
  EXPECT_NE(http.find("Sec-WebSocket-Protocol: foxglove.websocket.v1"), std::string::npos);
  std::uint8_t op = 0;
  std::string p;
  ASSERT_TRUE(c.read_frame(op, p));
  EXPECT_EQ(op, 1);
  EXPECT_EQ(nlohmann::json::parse(p)["op"], "serverInfo");
  ASSERT_TRUE(c.read_frame(op, p));
  const auto adv = nlohmann::json::parse(p);
  EXPECT_EQ(adv["op"], "advertise");
  ASSERT_EQ(adv["channels"].size(), 2u);
  EXPECT_EQ(adv["channels"][1]["schemaName"], "foxglove.RawImage");

  c.send_frame(1, R"({"op":"subscribe","subscriptions":[{"id":7,"channelId":1},{"id":8,"channelId":2}]})");
  // The latched reference comes at once.
  ASSERT_TRUE(c.read_frame(op, p));
  ASSERT_EQ(op, 2);
  ASSERT_GE(p.size(), 13u);
  EXPECT_EQ(static_cast<std::uint8_t>(p[0]), 0x01);
  std::uint32_t sub = 0;
  std::memcpy(&sub, p.data() + 1, 4);
  EXPECT_EQ(sub, 8u);
  EXPECT_EQ(p.substr(13), ref);
  // Live data on subscription 7, with its time stamp.
  const std::string msg = "{\"cycle\": 3}";
  // (the latched frame above came from processing the subscribe: subscription 7 is in place)
  srv.publish(1, 123456789, reinterpret_cast<const std::uint8_t*>(msg.data()), msg.size());
  ASSERT_TRUE(c.read_frame(op, p));
  std::memcpy(&sub, p.data() + 1, 4);
  std::uint64_t t = 0;
  std::memcpy(&t, p.data() + 5, 8);
  EXPECT_EQ(sub, 7u);
  EXPECT_EQ(t, 123456789u);
  EXPECT_EQ(p.substr(13), msg);

  // Client publishing is refused with a status message; a ping gets its pong.
  c.send_frame(2, "\x01xyz");
  ASSERT_TRUE(c.read_frame(op, p));
  EXPECT_EQ(nlohmann::json::parse(p)["op"], "status");
  c.send_frame(9, "hb");
  ASSERT_TRUE(c.read_frame(op, p));
  EXPECT_EQ(op, 0xA);
  EXPECT_EQ(p, "hb");
  srv.stop();
}

TEST(FoxgloveServer, RefusesMissingSubprotocolAndRemoteAddresses) {
  FoxgloveServer srv;
  WsServerOptions o;
  o.address = "127.0.0.1:0";
  ASSERT_TRUE(srv.start(o, channels(), {}));
  RawClient c(srv.port());
  c.send_raw(upgrade(""));
  const std::string http = c.read_http();
  EXPECT_NE(http.find("400"), std::string::npos) << http;
  srv.stop();

  FoxgloveServer remote;
  o.address = "0.0.0.0:0";
  const Status st = remote.start(o, channels(), {});
  ASSERT_FALSE(st);
  EXPECT_NE(st.error().message.find("telemetry.ws_allow_remote"), std::string::npos) << st.error().message;
  o.address = "localhost";
  EXPECT_FALSE(remote.start(o, channels(), {}));
  o.address = "127.0.0.1:99999";
  EXPECT_FALSE(remote.start(o, channels(), {}));
}
