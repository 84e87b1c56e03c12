// The camera thread (`msvs run`): grab -> frame health -> demosaic into a triple buffer; the loop
// takes the newest cube without waiting (FrameSource).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "msvs/drivers/camera_sources.hpp"
#include "servo_loop.hpp"

namespace msvs {

// Frame health and the transport's state for telemetry (/msvs/camera).
struct CameraTelemetry {
  FrameHealthCounters health{};
  CameraServiceStatus status{};
  std::int64_t last_frame_ns = -1;
};

class CameraWorker final : public FrameSource {
 public:
  // `pace`: grab at the configured frame rate (a simulated camera that would otherwise free-run).
  CameraWorker(RawCamera& cam, const ToucanCalibration& cal, const CameraSettings& s, std::int64_t late_ns,
               double max_sat, const Clock& clock, bool pace, const AutoExposureConfig& ae = {})
      : svc_(cam, cal, s, late_ns, max_sat, ae),
        clock_(clock),
        period_ns_(static_cast<std::int64_t>(1e9 / s.frame_rate_hz)),
        pace_(pace) {}
  ~CameraWorker() override { stop(); }
  CameraWorker(const CameraWorker&) = delete;
  CameraWorker& operator=(const CameraWorker&) = delete;

  void start() {
    t_ = std::thread([this] { run(); });
  }
  void stop() {
    stop_ = true;
    if (t_.joinable()) t_.join();
  }
  std::optional<FrameRef> take_fresh() override {
    if ((latest_.load(std::memory_order_acquire) & kFresh) == 0) return std::nullopt;
    read_ = latest_.exchange(read_, std::memory_order_acq_rel) & 3;
    return FrameRef{&buf_[static_cast<std::size_t>(read_)], stamp_[static_cast<std::size_t>(read_)],
                    seq_[static_cast<std::size_t>(read_)]};
  }
  [[nodiscard]] std::uint64_t frames() const { return frames_.load(); }
  [[nodiscard]] std::int64_t last_frame_ns() const { return last_ns_.load(); }
  // Frame-health counters and the transport's state (console `camera`).
  [[nodiscard]] std::string report() const;
  [[nodiscard]] CameraTelemetry telemetry() const {
    std::lock_guard<std::mutex> l(m_);
    return {h_, st_, last_ns_.load()};
  }

 private:
  static constexpr int kFresh = 4;
  void run();

  CameraService svc_;
  const Clock& clock_;
  std::int64_t period_ns_;
  bool pace_;
  std::array<Cube, 3> buf_;
  std::array<std::int64_t, 3> stamp_{};
  std::array<std::uint64_t, 3> seq_{};
  int write_ = 0, read_ = 1;
  std::atomic<int> latest_{2};
  std::atomic<std::uint64_t> frames_{0};
  std::atomic<std::int64_t> last_ns_{-1};
  mutable std::mutex m_;
  FrameHealthCounters h_{};
  CameraServiceStatus st_{};
  std::thread t_;
  std::atomic<bool> stop_{false};
};

}  // namespace msvs
