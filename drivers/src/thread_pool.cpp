#include "msvs/drivers/thread_pool.hpp"

namespace msvs {

ThreadPool::ThreadPool(int threads) {
  for (int i = 1; i < threads; ++i) threads_.emplace_back([this, i] { worker(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> l(m_);
    stop_ = true;
  }
  start_.notify_all();
  for (auto& t : threads_) t.join();
}

void ThreadPool::run(int n, void (*fn)(void*, int, int), void* ctx) {
  const int w = workers();
  {
    std::lock_guard<std::mutex> l(m_);
    n_ = n;
    fn_ = fn;
    ctx_ = ctx;
    pending_ = w - 1;
    ++generation_;
  }
  start_.notify_all();
  fn(ctx, 0, n / w);  // chunk 0 on the caller
  std::unique_lock<std::mutex> l(m_);
  done_.wait(l, [this] { return pending_ == 0; });
}

void ThreadPool::worker(int index) {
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
