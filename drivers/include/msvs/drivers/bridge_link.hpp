// The link between msvs and its ROS 2 bridge (docs/ros2-bridge.md): a Unix SOCK_SEQPACKET socket
// (reliable, connection-oriented, message boundaries kept) carrying a small versioned protocol.
// It is the only way the bridge affects the robot: a teleoperation twist the base obeys only while
// msvs is IDLE and only until its timeout, and the operator's commands (ref capture, start, stop).
//
// Every message: "MSVB", version u16, type u16, payload length u32, then the payload, all
// little-endian. decode() refuses anything else with the reason (counted by the server).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "msvs/hal/status.hpp"

namespace msvs::link {

inline constexpr std::uint16_t kVersion = 1;
inline constexpr std::size_t kHeaderBytes = 12;
inline constexpr std::size_t kMaxMessageBytes = 1u << 18;  // an image of 256 x 256 and its header

enum class Type : std::uint16_t {
  kHello = 1,           // bridge -> msvs: the versions it speaks, its name
  kWelcome = 2,         // msvs -> bridge: the version chosen, the state rate
  kRefused = 3,         // msvs -> bridge: why (then msvs hangs up)
  kCmdVel = 10,         // bridge -> msvs: teleoperation twist (m/s, rad/s)
  kCommand = 11,        // bridge -> msvs: ref capture | start | stop
  kCommandResult = 12,  // msvs -> bridge: the console's answer to it
  kState = 20,          // msvs -> bridge: base odometry and status, loop state (state_hz)
  kImage = 21,          // msvs -> bridge: the fused image, mono8, decimated
};

struct Hello {
  std::uint16_t min_version = kVersion, max_version = kVersion;
  std::string name;  // at most 32 bytes
};
struct Welcome {
  std::uint16_t version = kVersion, state_hz = 50;
  std::uint32_t session = 0;
};
struct Refused {
  std::string reason;  // at most 120 bytes
};
struct CmdVel {
  double v = 0, w = 0;
};
enum class CommandCode : std::uint8_t { kRefCapture = 1, kStart = 2, kStop = 3 };
struct Command {
  CommandCode code = CommandCode::kStop;
  std::uint32_t id = 0;
};
struct CommandResult {
  std::uint32_t id = 0;
  bool ok = false;
  std::string text;  // at most 120 bytes
};
struct State {
  std::int64_t stamp_ns = 0;  // Unix epoch
  bool odom_valid = false;
  double odom_x = 0, odom_y = 0, odom_yaw = 0;
  double v_measured = 0, w_measured = 0, v_sent = 0, w_sent = 0;
  std::uint8_t loop_state = 0;                     // LoopState
  std::string loop_state_name, phase, base_state;  // at most 16 bytes each
  double photometric_error = 0;
  double goal_x = 0, goal_y = 0, goal_yaw = 0;
  std::uint32_t faults = 0;
  double battery_v = 0;
  std::uint8_t control_mode = 0, vehicle_state = 0;
  bool teleop_active = false;
};
struct ImageMono8 {
  std::int64_t stamp_ns = 0;
  std::uint16_t width = 0, height = 0;
  std::vector<std::uint8_t> data;  // width x height
};

using Message = std::variant<Hello, Welcome, Refused, CmdVel, Command, CommandResult, State, ImageMono8>;

std::vector<std::uint8_t> encode(const Message& m);
// One whole received message (a SOCK_SEQPACKET datagram): the message, or why it is refused
// (magic, version, unknown type, length, a non-finite twist, an image size that does not add up).
Result<Message> decode(const std::uint8_t* p, std::size_t n);

}  // namespace msvs::link
