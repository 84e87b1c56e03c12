// Telemetry that robotics tools read: one channel model for the MCAP recorder (telemetry.record,
// --record) and the Foxglove WebSocket live view (telemetry.ws). docs/telemetry.md lists the
// channels; the schema names of the images, the odometry and the logs are Foxglove's own
// (foxglove.RawImage, foxglove.PoseInFrame, foxglove.Log), so its panels need no setup.
//
// The publisher runs on the operator thread: it turns what the loop handed out (its rings and image
// taps) into JSON messages and gives them to the sinks, which never block (mcap_recorder.hpp,
// foxglove_ws.hpp).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bridge_server.hpp"
#include "camera_worker.hpp"
#include "can_worker.hpp"
#include "msvs/drivers/foxglove_ws.hpp"
#include "msvs/drivers/mcap_recorder.hpp"
#include "msvs/hal/telemetry.hpp"
#include "servo_loop.hpp"

namespace msvs {

enum TelemetryChannelId : std::uint16_t {
  kChFusedImage = 1,
  kChReference,
  kChTelemetry,
  kChBase,
  kChCamera,
  kChOdom,
  kChLog,
  kChBridge,
};

// Every channel with its schema (JSON messages, JSON schemas).
std::vector<TelemetryChannel> telemetry_channels();

struct TelemetryOptions {
  std::string record;  // MCAP file ("": none)
  std::string ws;      // host:port ("": no live view)
  bool ws_allow_remote = false;
  std::size_t ws_client_queue_bytes = 4u << 20;
  int image_decimate = 2;           // box decimation of the published images
  std::string frame_id = "camera";  // frame of the images
  std::map<std::string, std::map<std::string, std::string>> metadata;
  std::vector<RecorderAttachment> attachments;
};

struct TelemetryCounters {
  std::uint64_t published = 0;
  std::uint64_t record_dropped = 0, record_written = 0;
  std::uint64_t live_dropped = 0, live_clients = 0;
};

class TelemetryPublisher {
 public:
  // `wall_offset_ns`: added to the loop's (monotonic or simulated) times to give Unix epoch times.
  Status open(const TelemetryOptions& opt, std::int64_t wall_offset_ns);
  [[nodiscard]] bool active() const { return !sinks_.empty(); }
  [[nodiscard]] int live_port() const { return ws_ ? ws_->port() : 0; }
  // The recording found at telemetry.record and kept (renamed) at open; "" when there was none.
  [[nodiscard]] const std::string& previous_recording() const { return previous_; }

  void row(const TelemetryRow& r);
  void log(const LogLine& l);
  // mono8 for the fused image (0..1 mapped to 0..255), 32FC1 for the reference.
  void image(std::uint16_t channel, const std::vector<float>& px, int w, int h, std::int64_t t_ns);
  // /msvs/odom: a pose (position, quaternion x y z w) in `frame`.
  void pose(std::int64_t t_ns, const char* frame, double x, double y, double z, double qx, double qy, double qz,
            double qw);
  void base(const BaseTelemetry& b, std::int64_t t_ns);
  void camera(const CameraTelemetry& c, std::int64_t t_ns);
  // /msvs/bridge: the ROS 2 bridge link's counters and the teleoperation they led to.
  void bridge(const BridgeCounters& b, const CanWorker::TeleopCounters& t, std::int64_t t_ns);
  [[nodiscard]] TelemetryCounters counters() const;
  // Writes the recording's summary. Returns the recorder's first error.
  Status close();

 private:
  void send(std::uint16_t channel, std::int64_t t_ns, const std::string& json);
  std::int64_t wall(std::int64_t t) const { return t + offset_; }

  TelemetryOptions opt_;
  std::int64_t offset_ = 0;
  std::unique_ptr<McapRecorder> rec_;
  std::unique_ptr<FoxgloveServer> ws_;
  std::vector<TelemetrySink*> sinks_;
  std::uint64_t published_ = 0;
  std::vector<std::uint8_t> bytes_;
  std::string previous_;
};

}  // namespace msvs
