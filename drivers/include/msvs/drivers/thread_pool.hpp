// The fixed worker pool (std::thread, created once); the calling thread takes the first chunk.
#pragma once

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "msvs/hal/parallel.hpp"

namespace msvs {

class ThreadPool final : public ParallelFor {
 public:
  explicit ThreadPool(int threads);
  ~ThreadPool() override;
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  [[nodiscard]] int workers() const override { return static_cast<int>(threads_.size()) + 1; }
  void run(int n, void (*fn)(void*, int, int), void* ctx) override;

 private:
  void worker(int index);
  std::vector<std::thread> threads_;
  std::mutex m_;
  std::condition_variable start_, done_;
  std::uint64_t generation_ = 0;
  int pending_ = 0;
  bool stop_ = false;
  int n_ = 0;
  void (*fn_)(void*, int, int) = nullptr;
  void* ctx_ = nullptr;
};

}  // namespace msvs
