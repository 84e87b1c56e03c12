#include "msvs/drivers/mcap_recorder.hpp"

#include <algorithm>
#include <chrono>

namespace msvs {

McapRecorder::~McapRecorder() { (void)close(); }

Status McapRecorder::open(const std::string& path, const std::vector<TelemetryChannel>& channels,
                          const RecorderOptions& opt,
                          const std::map<std::string, std::map<std::string, std::string>>& metadata,
                          const std::vector<RecorderAttachment>& attachments, std::int64_t start_ns) {
  opt_ = opt;
  path_ = path;
  if (Status st = w_.open(path, opt.writer); !st) return st;
  for (const TelemetryChannel& c : channels) {
    if (Status st = w_.add_schema({c.id, c.schema_name, c.schema_encoding, c.schema}); !st) return st;
    if (Status st = w_.add_channel({c.id, c.id, c.topic, c.encoding, {}}); !st) return st;
  }
  for (const auto& [name, kv] : metadata)
    if (Status st = w_.add_metadata(name, kv); !st) return st;
  const auto t0 = static_cast<std::uint64_t>(std::max<std::int64_t>(0, start_ns));
  for (const RecorderAttachment& a : attachments)
    if (Status st = w_.add_attachment(a.name, a.media_type, t0, a.data); !st) return st;
  th_ = std::thread([this] { run(); });
  return ok_status();
}

void McapRecorder::publish(std::uint16_t channel, std::int64_t time_ns, const std::uint8_t* data, std::size_t n) {
  {
    std::lock_guard<std::mutex> l(m_);
    if (stop_ || q_bytes_ + n > opt_.queue_bytes) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    q_.push_back({channel, time_ns, std::vector<std::uint8_t>(data, data + n)});
    q_bytes_ += n;
  }
  cv_.notify_one();
}

// The writer thread: batches of queued messages, a chunk closed on its period. Log times are the
// messages' times made non-decreasing (MCAP's log time is the time of recording; the message's own
// time is its publish time).
void McapRecorder::run() {
  using Clock = std::chrono::steady_clock;
  auto last_chunk = Clock::now();
  std::deque<Item> batch;
  for (;;) {
    bool stopping = false;
    {
      std::unique_lock<std::mutex> l(m_);
      cv_.wait_for(l, std::chrono::milliseconds(100), [&] { return stop_ || !q_.empty(); });
      batch.swap(q_);
      q_bytes_ = 0;
      stopping = stop_;
    }
    Status st;
    for (const Item& it : batch) {
      const auto t = static_cast<std::uint64_t>(std::max<std::int64_t>(0, it.time_ns));
      last_log_ = std::max(last_log_, t);
      st = w_.write_message(it.channel, seq_[it.channel]++, last_log_, t, it.data.data(), it.data.size());
      if (!st) break;
      written_.fetch_add(1, std::memory_order_relaxed);
    }
    batch.clear();
    if (st && Clock::now() - last_chunk >= std::chrono::milliseconds(opt_.chunk_period_ms)) {
      st = w_.flush_chunk();
      last_chunk = Clock::now();
    }
    if (!st) {
      std::lock_guard<std::mutex> l(m_);
      if (error_) error_ = st;
      stop_ = true;  // a failed disk stops recording; the producer's messages are dropped and counted
      return;
    }
    if (stopping) return;
  }
}

Status McapRecorder::close() {
  if (!th_.joinable()) return w_.is_open() ? w_.close() : error_;
  {
    std::lock_guard<std::mutex> l(m_);
    stop_ = true;
  }
  cv_.notify_one();
  th_.join();
  Status st = w_.close();
  std::lock_guard<std::mutex> l(m_);
  return error_ ? st : error_;
}

}  // namespace msvs
