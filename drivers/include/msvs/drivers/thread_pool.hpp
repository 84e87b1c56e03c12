// The fixed worker pool (std::thread, created once). By default the calling thread takes the first
// chunk; a pool built with `caller_works = false` leaves all the work to its workers, so a caller on
// a real-time thread (the servo loop) never runs the kernels at its own priority. `on_start` runs
// first thing on each worker (the firmware sets the fusion class's nice level and CPU affinity there);
// the constructor returns once every worker has run it.
#pragma once

#include <atomic>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "msvs/hal/parallel.hpp"

namespace msvs {

struct ThreadPoolOptions {
  bool caller_works = true;
  std::function<void(int worker)> on_start;
};

class ThreadPool final : public ParallelFor {
 public:
  explicit ThreadPool(int threads, ThreadPoolOptions options = {});
  ~ThreadPool() override;
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  // Threads that run chunks (the workers, plus the caller when it works).
  [[nodiscard]] int workers() const override { return static_cast<int>(threads_.size()) + (caller_works_ ? 1 : 0); }
  void run(int n, void (*fn)(void*, int, int), void* ctx) override;
  [[nodiscard]] bool inline_ok(int n) const override { return caller_works_ && ParallelFor::inline_ok(n); }
  // Native handles of the worker threads (for tests and diagnostics).
  [[nodiscard]] std::vector<std::thread::native_handle_type> native_handles();

 private:
  void worker(int index, const std::function<void(int)>& on_start);
  bool caller_works_;
  std::vector<std::thread> threads_;
  std::mutex m_;
  std::condition_variable start_, done_;
  std::uint64_t generation_ = 0;
  int pending_ = 0;
  int started_ = 0;
  bool stop_ = false;
  int n_ = 0;
  void (*fn_)(void*, int, int) = nullptr;
  void* ctx_ = nullptr;
};

}  // namespace msvs
