// msvs' end of the link to its ROS 2 bridge (docs/ros2-bridge.md; the protocol is
// msvs/drivers/bridge_link.hpp): one bridge at a time on a Unix SOCK_SEQPACKET socket
// (bridge.socket), served by its own thread.
//   - It sends the base's odometry and status and the loop's state at bridge.state_hz, and the
//     fused image (mono8, decimated) at bridge.image_hz.
//   - A cmd_vel becomes a teleoperation twist valid for bridge.cmd_vel_timeout_ms, which the base
//     obeys only while the loop is IDLE (CanWorker::teleop); more than bridge.max_rate_hz of them is
//     a flood: the excess is dropped and counted.
//   - ref capture / start / stop are posted to the loop as the console posts them.
// The bridge dying (hang-up), hanging (its twist times out) or sending garbage (counted, then hung
// up on) never leaves the base moving.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>

#include "can_worker.hpp"
#include "msvs/drivers/bridge_link.hpp"
#include "servo_loop.hpp"

namespace msvs {

struct BridgeOptions {
  std::string socket;  // path
  int state_hz = 50;
  int cmd_vel_timeout_ms = 500;
  int max_rate_hz = 200;
  int image_hz = 5;  // the loop's fused tap, mono8; 0: none
};

struct BridgeCounters {
  std::uint64_t connections = 0, refused = 0, disconnects = 0;
  std::uint64_t received = 0, malformed = 0, flooded = 0;
  std::uint64_t cmd_vel = 0, cmd_vel_ignored = 0, commands = 0, states_sent = 0, images_sent = 0, send_errors = 0;
  bool connected = false;
  std::string last_error;
};

class BridgeServer {
 public:
  BridgeServer(const BridgeOptions& o, CanWorker& can, ServoLoop& loop, const Clock& clock)
      : opt_(o), can_(can), loop_(loop), clock_(clock) {}
  ~BridgeServer() { stop(); }
  BridgeServer(const BridgeServer&) = delete;
  BridgeServer& operator=(const BridgeServer&) = delete;

  // Binds the socket (a stale one left by a crash is replaced) and starts the thread.
  Status start();
  // Hangs up, ends any teleoperation twist, joins the thread, removes the socket.
  void stop();
  [[nodiscard]] BridgeCounters counters() const;
  [[nodiscard]] std::string report() const;

 private:
  void run();
  void serve(int fd);
  // False: the peer is hung up on (protocol error or a refused hello).
  bool on_message(int fd, const std::uint8_t* p, std::size_t n, bool& greeted, std::int64_t& window_start,
                  int& window_count);
  bool send(int fd, const link::Message& m);
  link::State state_message() const;
  // The newest fused image not sent yet, mono8, halved until it fits a link message.
  bool image_message(link::ImageMono8& out);

  BridgeOptions opt_;
  CanWorker& can_;
  ServoLoop& loop_;
  const Clock& clock_;
  int listen_fd_ = -1;
  std::atomic<bool> stop_{false};
  mutable std::mutex m_;
  BridgeCounters c_;
  std::thread th_;
  std::uint64_t image_seen_ = 0;  // the bridge thread's fused-tap cursor
  std::vector<float> image_px_;
};

}  // namespace msvs
