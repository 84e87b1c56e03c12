// `msvs run --config FILE`: the robot service. The one composition point: it reads the config,
// builds the object graph (CAN bus: SocketCAN or the in-process emulated base; camera transport:
// simulated TOUCAN, shared-memory ring from the Aravis bridge, or replay; fusion), creates the
// threads and runs until SIGTERM/SIGINT, loop.max_cycles or (loop.exit_on_converged) CONVERGED.
//
// Threads: loop (SCHED_FIFO when allowed, absolute deadlines), CAN (the SCOUT MINI driver: 50 Hz
// commands, feedback, freshness), camera (grab -> frame health -> demosaic -> triple buffer),
// operator (console, log and telemetry drain, sd_notify). The loop only try-locks what the others
// hold, except the base command hand-over (a mutex held for a copy).
#pragma once

#include <string>

namespace msvs {

struct RunCli {
  std::string config;
  bool check_config = false;  // validate, print the resolved config, exit
  std::string json;           // summary of the run (sim: with ground truth)
  std::string record;         // MCAP file (overrides telemetry.record)
};

// Exit code per the contract: 0 ok (stopped or converged), 1 ended without converging when asked to
// (exit_on_converged), 2 bad config, 3 hardware/runtime fault at start-up.
int cmd_run(const RunCli& cli);

// The sd_notify protocol (no libsystemd: the firmware is static): one datagram to $NOTIFY_SOCKET.
bool sd_notify_send(const std::string& state);

}  // namespace msvs
