// The fixed worker pool: chunks cover [0, n) exactly once, repeatedly, for any n; a pool whose
// caller does not work runs every chunk on its workers.
#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "msvs/drivers/thread_pool.hpp"

namespace msvs {
namespace {

TEST(ThreadPool, ChunksCoverEveryIndexOnce) {
  ThreadPool pool(3);
  EXPECT_EQ(pool.workers(), 3);
  for (int n : {0, 1, 2, 5, 97, 1000}) {
    for (int rep = 0; rep < 20; ++rep) {
      std::vector<std::atomic<int>> hits(static_cast<std::size_t>(n));
      parallel_for(&pool, n, [&](int b, int e) {
        for (int i = b; i < e; ++i) hits[static_cast<std::size_t>(i)]++;
      });
      for (int i = 0; i < n; ++i) ASSERT_EQ(hits[static_cast<std::size_t>(i)].load(), 1) << "n " << n << " i " << i;
    }
  }
}

// A pool that keeps the work off its caller (the servo loop's real-time thread): every chunk, even
// a single item or a single worker, runs on a worker, and each worker ran its start hook first.
TEST(ThreadPool, CallerThatDoesNotWorkRunsNoChunk) {
  for (int threads : {1, 2, 3}) {
    std::mutex m;
    std::set<std::thread::id> started;
    ThreadPoolOptions opt;
    opt.caller_works = false;
    opt.on_start = [&](int) {
      std::lock_guard<std::mutex> l(m);
      started.insert(std::this_thread::get_id());
    };
    ThreadPool pool(threads, opt);
    EXPECT_EQ(pool.workers(), threads);
    for (int n : {1, 2, 7, 100}) {
      std::vector<std::atomic<int>> hits(static_cast<std::size_t>(n));
      std::set<std::thread::id> ran;
      parallel_for(&pool, n, [&](int b, int e) {
        {
          std::lock_guard<std::mutex> l(m);
          ran.insert(std::this_thread::get_id());
        }
        for (int i = b; i < e; ++i) hits[static_cast<std::size_t>(i)]++;
      });
      for (int i = 0; i < n; ++i) ASSERT_EQ(hits[static_cast<std::size_t>(i)].load(), 1) << "n " << n << " i " << i;
      EXPECT_EQ(ran.count(std::this_thread::get_id()), 0u) << "threads " << threads << " n " << n;
      std::lock_guard<std::mutex> l(m);
      for (const auto& id : ran) EXPECT_EQ(started.count(id), 1u) << "a chunk ran on a thread without its start hook";
    }
    std::lock_guard<std::mutex> l(m);
    EXPECT_EQ(started.size(), static_cast<std::size_t>(threads));
  }
}

TEST(ThreadPool, SerialWithoutPool) {
  int calls = 0;
  parallel_for(nullptr, 10, [&](int b, int e) {
    EXPECT_EQ(b, 0);
    EXPECT_EQ(e, 10);
    ++calls;
  });
  EXPECT_EQ(calls, 1);
}

}  // namespace
}  // namespace msvs
