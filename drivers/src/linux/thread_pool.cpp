#include "msvs/drivers/thread_pool.hpp"

#include <algorithm>

namespace msvs {

ThreadPool::ThreadPool(int threads, ThreadPoolOptions options) : caller_works_(options.caller_works || threads <= 0) {
  // Chunk indices: the caller (when it works) is 0, the workers follow.
  const int first = caller_works_ ? 1 : 0;
  const int total = std::max(threads, 1);
  for (int i = first; i < total; ++i) threads_.emplace_back([this, i, hook = options.on_start] { worker(i, hook); });
  // Ready when constructed: every worker has run its start hook.
  std::unique_lock<std::mutex> l(m_);
  done_.wait(l, [this] { return started_ == static_cast<int>(threads_.size()); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> l(m_);
    stop_ = true;
  }
  start_.notify_all();
  for (auto& t : threads_) t.join();
}

std::vector<std::thread::native_handle_type> ThreadPool::native_handles() {
  std::vector<std::thread::native_handle_type> h;
  for (auto& t : threads_) h.push_back(t.native_handle());
  return h;
}

void ThreadPool::run(int n, void (*fn)(void*, int, int), void* ctx) {
  const int w = workers();
  {
    std::lock_guard<std::mutex> l(m_);
    n_ = n;
    fn_ = fn;
    ctx_ = ctx;
    pending_ = static_cast<int>(threads_.size());
    ++generation_;
  }
  start_.notify_all();
  if (caller_works_) fn(ctx, 0, n / w);  // chunk 0 on the caller
  std::unique_lock<std::mutex> l(m_);
  done_.wait(l, [this] { return pending_ == 0; });
}

void ThreadPool::worker(int index, const std::function<void(int)>& on_start) {
  if (on_start) on_start(index);
  {
    std::lock_guard<std::mutex> l(m_);
    ++started_;
  }
  done_.notify_all();
  std::uint64_t seen = 0;
  for (;;) {
    int n = 0;
    void (*fn)(void*, int, int) = nullptr;
    void* ctx = nullptr;
    {
      std::unique_lock<std::mutex> l(m_);
      start_.wait(l, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      n = n_;
      fn = fn_;
      ctx = ctx_;
    }
    const int w = workers();
    const int b = static_cast<int>(static_cast<long long>(n) * index / w);
    const int e = static_cast<int>(static_cast<long long>(n) * (index + 1) / w);
    fn(ctx, b, e);
    {
      std::lock_guard<std::mutex> l(m_);
      --pending_;
    }
    done_.notify_one();
  }
}

}  // namespace msvs
