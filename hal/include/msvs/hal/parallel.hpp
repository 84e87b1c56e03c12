// A fixed pool of workers for row-parallel kernels (interface only; the pool lives in drivers/,
// the firmware creates it at start). Pure code receives it as an argument and never spawns threads.
#pragma once

namespace msvs {

class ParallelFor {
 public:
  virtual ~ParallelFor() = default;
  [[nodiscard]] virtual int workers() const = 0;
  // Calls fn(ctx, begin, end) on disjoint chunks covering [0, n), in parallel, and returns when all
  // chunks are done. No allocation.
  virtual void run(int n, void (*fn)(void* ctx, int begin, int end), void* ctx) = 0;
  // Whether n items may run inline on the calling thread instead (one worker, or too few items).
  // A pool that keeps the work off its callers (a real-time caller) answers false.
  [[nodiscard]] virtual bool inline_ok(int n) const { return workers() <= 1 || n < 2; }
};

// Run a callable over [0, n) in chunks, on `pool` when given, else inline.
template <typename F>
void parallel_for(ParallelFor* pool, int n, F&& f) {
  if (pool == nullptr || pool->inline_ok(n)) {
    f(0, n);
    return;
  }
  pool->run(
      n, [](void* ctx, int b, int e) { (*static_cast<F*>(ctx))(b, e); }, &f);
}

}  // namespace msvs
