// The composition of `msvs run`: one place that reads the config and builds the object graph.
//   CAN bus:   SocketCAN (can0, vcan0) or the emulated base in-process ("sim")
//   camera:    simulated TOUCAN over the wall world, the Aravis bridge's shared-memory ring, V4L2 or
//              replayed files, behind the frame-health pipeline (CameraWorker)
//   fusion:    ps | mean | snr | pca | lb on a fixed worker pool in its thread class
//   the loop:  ServoLoop over the above, with the reference stored across restarts
//   operator:  the serial console, the candump tap, the telemetry CSV, the MCAP recorder and the
//              Foxglove live view
// Nothing starts here: run.cpp starts and stops the threads. `msvs sim` (the 6-DoF simulator, no
// robot, no threads but the fusion pool) takes its fusion from compose_sim_fusion below.
#pragma once

#include <cstdio>
#include <memory>
#include <mutex>
#include <string>

#include "bridge_server.hpp"
#include "camera_worker.hpp"
#include "can_worker.hpp"
#include "config.hpp"
#include "console.hpp"
#include "fusion_factory.hpp"
#include "msvs/drivers/sim_can_bus.hpp"
#include "msvs/drivers/socketcan.hpp"
#include "msvs/drivers/thread_pool.hpp"
#include "msvs/drivers/wall_world.hpp"
#include "msvs/hal/status.hpp"
#include "servo_loop.hpp"
#include "telemetry.hpp"
#include "thread_class.hpp"

namespace msvs {

// Members in construction order (destroyed in reverse: the loop before its sources, the pool after
// every user of the fusion).
struct RunGraph {
  RunConfig cfg;
  std::unique_ptr<SimulatedCanBus> simbus;  // set when can.interface = "sim"
  std::unique_ptr<SocketCan> sock;
  CanBus* bus = nullptr;
  ToucanCalibration cal;
  std::unique_ptr<WallWorld> world;
  std::unique_ptr<RawCamera> camera;
  Mask render_mask;
  std::unique_ptr<Fusion> fusion;
  ThreadClass loop_cls, can_cls, fusion_cls;
  int fusion_threads = 1;
  std::mutex fusion_sched_m;
  std::string fusion_sched;  // the first fusion worker's scheduling, as granted
  std::unique_ptr<ThreadPool> pool;
  std::unique_ptr<CanWorker> can;
  std::unique_ptr<CameraWorker> cam;
  std::unique_ptr<ServoLoop> loop;
  Console console;
  std::unique_ptr<CandumpWriter> candump;
  std::FILE* telemetry = nullptr;
  std::unique_ptr<TelemetryPublisher> pub;           // MCAP recorder and live view (telemetry.*)
  std::unique_ptr<BridgeServer> bridge;              // the ROS 2 bridge's link (bridge.socket)
  std::uint64_t fused_seen = 0, reference_seen = 0;  // the telemetry publisher's image-tap cursors

  RunGraph() = default;
  RunGraph(const RunGraph&) = delete;
  RunGraph& operator=(const RunGraph&) = delete;
  ~RunGraph();
};

// Builds the graph of `cfg` (validated by load_run_config). Errors name the key or file at fault.
Result<std::unique_ptr<RunGraph>> compose_run(const RunConfig& cfg, const Clock& clock);

// The fusion of one simulated run on its own worker pool, and the gradient encoders when asked for
// (gradients "ae": lb only; "computed": the fused image's own gradients).
struct SimFusion {
  std::unique_ptr<Fusion> fusion;
  std::unique_ptr<ThreadPool> pool;
  std::unique_ptr<GradientEncoders> grad_ae;
};
Result<SimFusion> compose_sim_fusion(const std::string& method, const std::string& weights, const std::string& engine,
                                     const std::string& gradients, int threads);

}  // namespace msvs
