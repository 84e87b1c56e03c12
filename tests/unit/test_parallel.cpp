// The fixed worker pool: chunks cover [0, n) exactly once, repeatedly, for any n.
#include <gtest/gtest.h>

#include <atomic>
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
