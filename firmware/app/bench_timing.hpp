// Median wall time of repeated runs, for the benchmark commands (firmware and host tools own the
// clocks; fusion/ and control/ never read one).
#pragma once

#include <algorithm>
#include <chrono>
#include <vector>

namespace msvs {

// One warm-up call (first touch of buffers), then the median of `reps` timed calls, in ms.
template <typename F>
double median_ms(int reps, F&& f) {
  f();
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const auto a = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

}  // namespace msvs
