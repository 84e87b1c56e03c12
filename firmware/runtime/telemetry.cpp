#include "telemetry.hpp"

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace msvs {

namespace {

using nlohmann::json;

// Foxglove's schemas (github.com/foxglove/foxglove-sdk, schemas/jsonschema), the fields msvs fills.
const char* kTimeSchema =
    R"({"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}})";

std::string raw_image_schema() {
  return std::string(
             R"({"title":"foxglove.RawImage","description":"A raw image","type":"object","properties":{"timestamp":)") +
         kTimeSchema +
         R"(,"frame_id":{"type":"string"},"width":{"type":"integer","minimum":0},"height":{"type":"integer","minimum":0},"encoding":{"type":"string"},"step":{"type":"integer","minimum":0},"data":{"type":"string","contentEncoding":"base64"}}})";
}

std::string pose_in_frame_schema() {
  const char* vec =
      R"({"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}})";
  const char* quat =
      R"({"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}})";
  return std::string(
             R"({"title":"foxglove.PoseInFrame","description":"A timestamped pose for an object or reference frame in 3D space","type":"object","properties":{"timestamp":)") +
         kTimeSchema + R"(,"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":)" + vec +
         R"(,"orientation":)" + quat + "}}}}";
}

std::string log_schema() {
  return std::string(
             R"({"title":"foxglove.Log","description":"A log message","type":"object","properties":{"timestamp":)") +
         kTimeSchema +
         R"(,"level":{"title":"foxglove.LogLevel","description":"Log level","oneOf":[{"title":"UNKNOWN","const":0},{"title":"DEBUG","const":1},{"title":"INFO","const":2},{"title":"WARNING","const":3},{"title":"ERROR","const":4},{"title":"FATAL","const":5}]},"message":{"type":"string"},"name":{"type":"string"},"file":{"type":"string"},"line":{"type":"integer","minimum":0}}})";
}

std::string object_schema(const char* title, const char* description, const json& properties) {
  return json{{"title", title}, {"description", description}, {"type", "object"}, {"properties", properties}}.dump();
}

std::string telemetry_schema() {
  const json num = {{"type", "number"}};
  const json integer = {{"type", "integer"}};
  const json twist = {{"type", "object"}, {"properties", {{"v", num}, {"w", num}}}};
  json stages = {{"type", "object"}, {"properties", json::object()}};
  for (int k = 0; k < kStageCount; ++k) stages["properties"][stage_name(k)] = num;
  return object_schema("msvs.Telemetry", "One control cycle of the msvs servo loop",
                       {{"timestamp", json::parse(kTimeSchema)},
                        {"cycle", integer},
                        {"state", {{"type", "string"}}},
                        {"phase", {{"type", "string"}}},
                        {"iteration", integer},
                        {"photometric_error", num},
                        {"goal", {{"type", "object"}, {"properties", {{"x", num}, {"y", num}, {"yaw", num}}}}},
                        {"commanded", twist},
                        {"sent", twist},
                        {"measured", twist},
                        {"gain", num},
                        {"dt", num},
                        {"stages_ms", stages},
                        {"slips", integer},
                        {"frame_sequence", integer},
                        {"safety", integer}});
}

std::string base_schema() {
  const json num = {{"type", "number"}};
  const json integer = {{"type", "integer"}};
  return object_schema("msvs.BaseStatus", "The SCOUT MINI as its CAN feedback reports it",
                       {{"timestamp", json::parse(kTimeSchema)},
                        {"state", {{"type", "string"}}},
                        {"faults", integer},
                        {"fault_names", {{"type", "string"}}},
                        {"battery_v", num},
                        {"control_mode", integer},
                        {"vehicle_state", integer},
                        {"measured", {{"type", "object"}}},
                        {"sent", {{"type", "object"}}},
                        {"bus", {{"type", "object"}}},
                        {"frames", {{"type", "object"}}}});
}

std::string camera_schema() {
  const json integer = {{"type", "integer"}};
  return object_schema("msvs.CameraStatus", "Frame health of the multispectral camera",
                       {{"timestamp", json::parse(kTimeSchema)},
                        {"connected", {{"type", "boolean"}}},
                        {"frames", integer},
                        {"good", integer},
                        {"dropped", integer},
                        {"duplicated", integer},
                        {"truncated", integer},
                        {"late", integer},
                        {"saturated", integer},
                        {"reconnects", integer},
                        {"exposure_held", integer},
                        {"transport_errors", integer},
                        {"exposure_ms", {{"type", "number"}}},
                        {"mean_level", {{"type", "number"}}},
                        {"exposure_changes", integer},
                        {"last_error", {{"type", "string"}}},
                        {"frame_age_ms", {{"type", "number"}}}});
}

std::string bridge_schema() {
  const json integer = {{"type", "integer"}};
  return object_schema("msvs.BridgeStatus", "The ROS 2 bridge link (bridge.socket): counters and teleoperation",
                       {{"timestamp", json::parse(kTimeSchema)},
                        {"connected", {{"type", "boolean"}}},
                        {"connections", integer},
                        {"refused", integer},
                        {"disconnects", integer},
                        {"received", integer},
                        {"malformed", integer},
                        {"flooded", integer},
                        {"cmd_vel", integer},
                        {"cmd_vel_ignored", integer},
                        {"commands", integer},
                        {"states_sent", integer},
                        {"images_sent", integer},
                        {"send_errors", integer},
                        {"last_error", {{"type", "string"}}},
                        {"teleop", {{"type", "object"}}}});
}

json stamp(std::int64_t t) {
  const std::int64_t s = t >= 0 ? t / 1'000'000'000 : 0;
  return {{"sec", s}, {"nsec", t >= 0 ? t % 1'000'000'000 : 0}};
}

}  // namespace

std::vector<TelemetryChannel> telemetry_channels() {
  auto ch = [](std::uint16_t id, const char* topic, const char* schema_name, std::string schema) {
    return TelemetryChannel{id, topic, "json", schema_name, "jsonschema", std::move(schema)};
  };
  return {ch(kChFusedImage, "/msvs/fused_image", "foxglove.RawImage", raw_image_schema()),
          ch(kChReference, "/msvs/reference", "foxglove.RawImage", raw_image_schema()),
          ch(kChTelemetry, "/msvs/telemetry", "msvs.Telemetry", telemetry_schema()),
          ch(kChBase, "/msvs/base", "msvs.BaseStatus", base_schema()),
          ch(kChCamera, "/msvs/camera", "msvs.CameraStatus", camera_schema()),
          ch(kChOdom, "/msvs/odom", "foxglove.PoseInFrame", pose_in_frame_schema()),
          ch(kChLog, "/msvs/log", "foxglove.Log", log_schema()),
          ch(kChBridge, "/msvs/bridge", "msvs.BridgeStatus", bridge_schema())};
}

Status TelemetryPublisher::open(const TelemetryOptions& opt, std::int64_t wall_offset_ns) {
  opt_ = opt;
  offset_ = wall_offset_ns;
  const std::vector<TelemetryChannel> channels = telemetry_channels();
  if (!opt.record.empty()) {
    // A restarted service must not overwrite the recording of the run that crashed: the previous
    // file is kept, one generation (FILE.mcap -> FILE.prev.mcap; msvs mcap recover finishes it).
    if (::access(opt.record.c_str(), F_OK) == 0) {
      const std::string stem = opt.record.size() > 5 && opt.record.ends_with(".mcap")
                                   ? opt.record.substr(0, opt.record.size() - 5)
                                   : opt.record;
      previous_ = stem + ".prev.mcap";
      if (std::rename(opt.record.c_str(), previous_.c_str()) != 0)
        return runtime_error("telemetry.record: cannot keep the previous " + opt.record + " as " + previous_ + ": " +
                             std::strerror(errno));
    }
    rec_ = std::make_unique<McapRecorder>();
    if (Status st = rec_->open(opt.record, channels, RecorderOptions{}, opt.metadata, opt.attachments, wall(0)); !st)
      return Error{st.error().kind, "telemetry.record: " + st.error().message};
    sinks_.push_back(rec_.get());
  }
  if (!opt.ws.empty()) {
    ws_ = std::make_unique<FoxgloveServer>();
    WsServerOptions wo;
    wo.address = opt.ws;
    wo.allow_remote = opt.ws_allow_remote;
    wo.client_queue_bytes = opt.ws_client_queue_bytes;
    if (auto it = opt.metadata.find("msvs"); it != opt.metadata.end() && it->second.count("version") != 0u)
      wo.name = "msvs " + it->second.at("version");
    if (Status st = ws_->start(wo, channels, {kChReference, kChBase, kChCamera, kChBridge}); !st) return st;
    sinks_.push_back(ws_.get());
  }
  return ok_status();
}

void TelemetryPublisher::send(std::uint16_t channel, std::int64_t t_ns, const std::string& text) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(text.data());
  for (TelemetrySink* s : sinks_) s->publish(channel, t_ns, p, text.size());
  ++published_;
}

void TelemetryPublisher::row(const TelemetryRow& r) {
  if (sinks_.empty()) return;
  const std::int64_t t = wall(r.t_ns);
  json stages = json::object();
  for (int k = 0; k < kStageCount; ++k) stages[stage_name(k)] = r.ms[k];
  const json j = {{"timestamp", stamp(t)},
                  {"cycle", r.cycle},
                  {"state", to_string(static_cast<LoopState>(r.state))},
                  {"phase", r.phase},
                  {"iteration", r.iteration},
                  {"photometric_error", r.rmse},
                  {"goal", {{"x", r.gx}, {"y", r.gy}, {"yaw", r.gyaw}}},
                  {"commanded", {{"v", r.v}, {"w", r.w}}},
                  {"sent", {{"v", r.v_sent}, {"w", r.w_sent}}},
                  {"measured", {{"v", r.v_measured}, {"w", r.w_measured}}},
                  {"gain", r.boost},
                  {"dt", r.dt},
                  {"stages_ms", stages},
                  {"slips", r.slips},
                  {"frame_sequence", r.frame_sequence},
                  {"safety", r.safety}};
  send(kChTelemetry, t, j.dump());
  if (!r.odom_valid) return;
  const double h = 0.5 * r.odom_yaw;
  pose(r.t_ns, "odom", r.odom_x, r.odom_y, 0.0, 0.0, 0.0, std::sin(h), std::cos(h));
}

void TelemetryPublisher::pose(std::int64_t t_ns, const char* frame, double x, double y, double z, double qx, double qy,
                              double qz, double qw) {
  if (sinks_.empty()) return;
  const std::int64_t t = wall(t_ns);
  const json o = {
      {"timestamp", stamp(t)},
      {"frame_id", frame},
      {"pose",
       {{"position", {{"x", x}, {"y", y}, {"z", z}}}, {"orientation", {{"x", qx}, {"y", qy}, {"z", qz}, {"w", qw}}}}}};
  send(kChOdom, t, o.dump());
}

void TelemetryPublisher::log(const LogLine& l) {
  if (sinks_.empty()) return;
  static const int kLevel[] = {4, 3, 2, 1};  // error, warn, info, debug -> foxglove.LogLevel
  const std::int64_t t = wall(l.t_ns);
  const json j = {{"timestamp", stamp(t)},
                  {"level", l.level >= 0 && l.level < 4 ? kLevel[l.level] : 0},
                  {"message", std::string(l.text, strnlen(l.text, sizeof l.text))},
                  {"name", "msvs.loop"},
                  {"file", ""},
                  {"line", 0}};
  send(kChLog, t, j.dump());
}

void TelemetryPublisher::image(std::uint16_t channel, const std::vector<float>& px, int w, int h, std::int64_t t_ns) {
  if (sinks_.empty()) return;
  const bool mono8 = channel == kChFusedImage;
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  bytes_.resize(mono8 ? n : 4 * n);
  for (std::size_t i = 0; i < n; ++i) {
    if (mono8) {
      const float v = std::isfinite(px[i]) ? std::min(1.0F, std::max(0.0F, px[i])) : 0.0F;
      bytes_[i] = static_cast<std::uint8_t>(std::lround(255.0F * v));
    } else {
      std::uint32_t u = 0;
      std::memcpy(&u, &px[i], 4);
      for (int b = 0; b < 4; ++b) bytes_[4 * i + static_cast<std::size_t>(b)] = static_cast<std::uint8_t>(u >> (8 * b));
    }
  }
  const std::int64_t t = wall(t_ns);
  const json j = {{"timestamp", stamp(t)},
                  {"frame_id", opt_.frame_id},
                  {"width", w},
                  {"height", h},
                  {"encoding", mono8 ? "mono8" : "32FC1"},
                  {"step", mono8 ? w : 4 * w},
                  {"data", ws::base64(bytes_.data(), bytes_.size())}};
  send(channel, t, j.dump());
}

void TelemetryPublisher::base(const BaseTelemetry& b, std::int64_t t_ns) {
  if (sinks_.empty()) return;
  const std::int64_t t = wall(t_ns);
  const json j = {{"timestamp", stamp(t)},
                  {"state", b.state},
                  {"faults", b.faults},
                  {"fault_names", b.fault_names},
                  {"battery_v", b.have_system ? json(b.battery_v) : json(nullptr)},
                  {"control_mode", b.control_mode},
                  {"vehicle_state", b.vehicle_state},
                  {"measured", {{"v", b.v_measured}, {"w", b.w_measured}}},
                  {"sent", {{"v", b.v_sent}, {"w", b.w_sent}}},
                  {"bus",
                   {{"tx", b.bus.tx},
                    {"rx", b.bus.rx},
                    {"errors", b.bus.errors},
                    {"overflow", b.bus.overflow},
                    {"bus_off", b.bus.bus_off},
                    {"io_errors", b.bus.io_errors},
                    {"bus_off_now", b.bus.bus_off_now}}},
                  {"frames",
                   {{"decoded", b.decoded},
                    {"unknown_id", b.unknown_id},
                    {"bad_dlc", b.bad_dlc},
                    {"bad_format", b.bad_format},
                    {"fault_entries", b.fault_entries}}}};
  send(kChBase, t, j.dump());
}

void TelemetryPublisher::bridge(const BridgeCounters& b, const CanWorker::TeleopCounters& tc, std::int64_t t_ns) {
  if (sinks_.empty()) return;
  const std::int64_t t = wall(t_ns);
  const json j = {{"timestamp", stamp(t)},
                  {"connected", b.connected},
                  {"connections", b.connections},
                  {"refused", b.refused},
                  {"disconnects", b.disconnects},
                  {"received", b.received},
                  {"malformed", b.malformed},
                  {"flooded", b.flooded},
                  {"cmd_vel", b.cmd_vel},
                  {"cmd_vel_ignored", b.cmd_vel_ignored},
                  {"commands", b.commands},
                  {"states_sent", b.states_sent},
                  {"images_sent", b.images_sent},
                  {"send_errors", b.send_errors},
                  {"last_error", b.last_error},
                  {"teleop",
                   {{"allowed", tc.allowed},
                    {"active", tc.active},
                    {"accepted", tc.accepted},
                    {"refused", tc.refused},
                    {"expired", tc.expired}}}};
  send(kChBridge, t, j.dump());
}

void TelemetryPublisher::camera(const CameraTelemetry& c, std::int64_t t_ns) {
  if (sinks_.empty()) return;
  const std::int64_t t = wall(t_ns);
  const FrameHealthCounters& h = c.health;
  const json j = {
      {"timestamp", stamp(t)},
      {"connected", c.status.connected},
      {"frames", h.frames},
      {"good", h.good},
      {"dropped", h.dropped},
      {"duplicated", h.duplicated},
      {"truncated", h.truncated},
      {"late", h.late},
      {"saturated", h.saturated},
      {"reconnects", h.reconnects},
      {"exposure_held", h.exposure},
      {"transport_errors", c.status.transport_errors},
      {"exposure_ms", c.status.exposure_ms},
      {"mean_level", c.status.mean_level},
      {"exposure_changes", c.status.exposure_changes},
      {"last_error", c.status.last_error},
      {"frame_age_ms", c.last_frame_ns < 0 ? json(nullptr) : json(1e-6 * static_cast<double>(t_ns - c.last_frame_ns))}};
  send(kChCamera, t, j.dump());
}

TelemetryCounters TelemetryPublisher::counters() const {
  TelemetryCounters c;
  c.published = published_;
  if (rec_) {
    c.record_dropped = rec_->dropped();
    c.record_written = rec_->written();
  }
  if (ws_) {
    const WsServerStats s = ws_->stats();
    c.live_dropped = s.dropped;
    c.live_clients = s.clients_now;
  }
  return c;
}

Status TelemetryPublisher::close() {
  Status st;
  if (ws_) ws_->stop();
  if (rec_) st = rec_->close();
  sinks_.clear();
  return st;
}

}  // namespace msvs
