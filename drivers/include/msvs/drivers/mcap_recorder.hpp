// The MCAP recorder: a telemetry sink whose own thread writes the file. publish() copies the message
// into a bounded queue and returns (a full queue drops the message and counts it): the producer never
// waits on the disk. A chunk is closed at its size or after `chunk_period_ms`, whichever comes first,
// so a killed process loses at most that much.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "msvs/drivers/mcap.hpp"
#include "msvs/hal/telemetry.hpp"

namespace msvs {

struct RecorderOptions {
  mcap::WriterOptions writer;
  std::size_t queue_bytes = 16u << 20;  // queued payload bytes before messages are dropped
  int chunk_period_ms = 1000;
};

struct RecorderAttachment {
  std::string name, media_type, data;
};

class McapRecorder final : public TelemetrySink {
 public:
  McapRecorder() = default;
  McapRecorder(const McapRecorder&) = delete;
  McapRecorder& operator=(const McapRecorder&) = delete;
  ~McapRecorder() override;

  // Creates the file with its channels, metadata and attachments, and starts the writer thread.
  Status open(const std::string& path, const std::vector<TelemetryChannel>& channels, const RecorderOptions& opt,
              const std::map<std::string, std::map<std::string, std::string>>& metadata,
              const std::vector<RecorderAttachment>& attachments, std::int64_t start_ns);
  void publish(std::uint16_t channel, std::int64_t time_ns, const std::uint8_t* data, std::size_t n) override;
  [[nodiscard]] std::uint64_t dropped() const override { return dropped_.load(std::memory_order_relaxed); }
  // Writes what is queued, then the summary. Returns the first write error of the session.
  Status close();
  [[nodiscard]] std::uint64_t written() const { return written_.load(std::memory_order_relaxed); }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  struct Item {
    std::uint16_t channel;
    std::int64_t time_ns;
    std::vector<std::uint8_t> data;
  };
  void run();

  mcap::Writer w_;
  std::string path_;
  RecorderOptions opt_;
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<Item> q_;
  std::size_t q_bytes_ = 0;
  bool stop_ = false;
  Status error_;
  std::map<std::uint16_t, std::uint32_t> seq_;
  std::uint64_t last_log_ = 0;
  std::atomic<std::uint64_t> dropped_{0}, written_{0};
  std::thread th_;
};

}  // namespace msvs
