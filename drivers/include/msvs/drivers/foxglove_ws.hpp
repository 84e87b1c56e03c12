// A live-view server speaking the Foxglove WebSocket protocol (foxglove.websocket.v1,
// github.com/foxglove/ws-protocol) over RFC 6455 WebSockets: serverInfo and advertise on connect,
// subscribe / unsubscribe, binary message data. Client publishing, parameters and services are not
// offered (a client asking gets a status error).
//
// Its own thread polls the sockets (non-blocking). publish() enqueues a frame per subscribed client;
// a client whose queue is over its limit (it reads slower than we publish, or not at all) loses the
// frame, counted: the producer never waits on a socket.
//
// Written on the RFC rather than with websocketpp: Debian's websocketpp (0.8.2, 2020) is no longer
// maintained, and its asio transport gives no per-client drop policy; the server side of RFC 6455
// that a loopback viewer needs is small.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "msvs/hal/status.hpp"
#include "msvs/hal/telemetry.hpp"

namespace msvs {

namespace ws {
// SHA-1 (FIPS 180-4), only for the handshake's Sec-WebSocket-Accept (RFC 6455 section 4.2.2).
std::array<std::uint8_t, 20> sha1(const std::string& data);
std::string base64(const std::uint8_t* p, std::size_t n);
std::string accept_key(const std::string& client_key);
// A server frame (never masked, RFC 6455 section 5.1): FIN, the opcode, the payload length.
std::vector<std::uint8_t> frame_header(std::uint8_t opcode, std::size_t payload);

struct Frame {
  bool fin = false;
  std::uint8_t opcode = 0;
  std::vector<std::uint8_t> payload;  // unmasked
};
// Parses one client frame from the front of buf. 1: a frame (consumed bytes in `used`); 0: need
// more bytes; -1: a protocol error (`why`): unmasked, reserved bits, oversize.
int parse_client_frame(const std::uint8_t* buf, std::size_t n, std::size_t max_payload, Frame& f, std::size_t& used,
                       std::string& why);
}  // namespace ws

struct WsServerOptions {
  std::string address = "127.0.0.1:8765";  // host:port; port 0 picks a free one
  bool allow_remote = false;               // a non-loopback address must be asked for
  std::string name = "msvs";
  std::size_t client_queue_bytes = 4u << 20;
  int max_clients = 8;
};

struct WsServerStats {
  std::uint64_t clients_total = 0, clients_now = 0, sent = 0, dropped = 0, protocol_errors = 0;
};

class FoxgloveServer final : public TelemetrySink {
 public:
  FoxgloveServer();
  FoxgloveServer(const FoxgloveServer&) = delete;
  FoxgloveServer& operator=(const FoxgloveServer&) = delete;
  ~FoxgloveServer() override;

  // Binds and starts the thread. `latched` channels keep their last message for new subscribers.
  Status start(const WsServerOptions& opt, const std::vector<TelemetryChannel>& channels,
               const std::vector<std::uint16_t>& latched);
  void stop();
  [[nodiscard]] int port() const { return port_; }
  void publish(std::uint16_t channel, std::int64_t time_ns, const std::uint8_t* data, std::size_t n) override;
  [[nodiscard]] std::uint64_t dropped() const override;
  [[nodiscard]] WsServerStats stats() const;

 private:
  struct Client;
  void run();
  void accept_clients();
  void on_readable(Client& c);
  bool handshake(Client& c);
  void on_text(Client& c, const std::string& text);
  void send_json(Client& c, const std::string& text);
  void enqueue(Client& c, std::vector<std::uint8_t> bytes, bool droppable);
  void flush(Client& c);
  void send_data(Client& c, std::uint32_t sub, std::int64_t t, const std::uint8_t* d, std::size_t n);

  WsServerOptions opt_;
  std::vector<TelemetryChannel> channels_;
  std::string advertise_;
  int listen_fd_ = -1, wake_fd_ = -1, port_ = 0;
  std::atomic<bool> stop_{false};
  mutable std::mutex m_;
  std::vector<std::unique_ptr<Client>> clients_;
  std::map<std::uint16_t, std::pair<std::int64_t, std::vector<std::uint8_t>>> latched_;
  WsServerStats stats_;
  std::thread th_;
};

}  // namespace msvs
