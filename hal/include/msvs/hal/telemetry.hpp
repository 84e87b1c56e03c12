// Telemetry channels and the sinks that carry them (an MCAP recorder, a live WebSocket server). A
// channel is a topic with a schema, as MCAP and the Foxglove WebSocket protocol both define it; the
// channel model itself (which topics, which schemas) belongs to the firmware.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace msvs {

struct TelemetryChannel {
  std::uint16_t id = 0;         // 1.., unique in a session
  std::string topic;            // "/msvs/telemetry"
  std::string encoding;         // message encoding: "json"
  std::string schema_name;      // "foxglove.RawImage"
  std::string schema_encoding;  // "jsonschema"
  std::string schema;           // the schema text
};

// Takes encoded messages from one producer thread. Never blocks: a message that does not fit the
// sink's bounded queue is dropped and counted.
class TelemetrySink {
 public:
  virtual ~TelemetrySink() = default;
  // `time_ns`: the message's time (Unix epoch ns on a robot, simulated time in msvs sim).
  virtual void publish(std::uint16_t channel, std::int64_t time_ns, const std::uint8_t* data, std::size_t n) = 0;
  [[nodiscard]] virtual std::uint64_t dropped() const = 0;
};

}  // namespace msvs
