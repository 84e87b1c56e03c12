// The loop's image hand-out to telemetry and the ROS 2 bridge link: the loop offers an image
// (box-decimated by `factor` into a buffer sized once), each consumer thread takes the newest it has
// not seen, through its own cursor. The loop only try-locks: a consumer holding the lock costs the
// loop one image, counted, never a wait.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <vector>

#include "msvs/hal/image.hpp"

namespace msvs {

class ImageTap {
 public:
  // factor 0: off (offer() returns at once); 1: full size; k: k x k box average.
  void configure(int factor) { factor_ = factor; }
  [[nodiscard]] bool enabled() const { return factor_ > 0; }

  void offer(ConstImageView img, std::int64_t t_ns) {
    if (factor_ <= 0 || img.width < factor_ || img.height < factor_) return;
    std::unique_lock<std::mutex> l(m_, std::try_to_lock);
    if (!l.owns_lock()) {
      busy_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    const int k = factor_;
    w_ = img.width / k;
    h_ = img.height / k;
    buf_.resize(static_cast<std::size_t>(w_) * static_cast<std::size_t>(h_));  // allocates on the first image only
    const float inv = 1.0F / static_cast<float>(k * k);
    for (int y = 0; y < h_; ++y)
      for (int x = 0; x < w_; ++x) {
        float s = 0;
        for (int dy = 0; dy < k; ++dy)
          for (int dx = 0; dx < k; ++dx) s += img(y * k + dy, x * k + dx);
        buf_[static_cast<std::size_t>(y * w_ + x)] = s * inv;
      }
    t_ns_ = t_ns;
    ++seq_;
  }

  // The newest image this consumer (`cursor`, 0 at first) has not taken yet: false when there is none.
  bool take(std::uint64_t& cursor, std::vector<float>& out, int& w, int& h, std::int64_t& t_ns) {
    std::lock_guard<std::mutex> l(m_);
    if (seq_ == cursor) return false;
    cursor = seq_;
    out = buf_;
    w = w_;
    h = h_;
    t_ns = t_ns_;
    return true;
  }
  [[nodiscard]] std::uint64_t busy() const { return busy_.load(std::memory_order_relaxed); }

 private:
  int factor_ = 0;
  std::mutex m_;
  std::vector<float> buf_;
  int w_ = 0, h_ = 0;
  std::int64_t t_ns_ = 0;
  std::uint64_t seq_ = 0;
  std::atomic<std::uint64_t> busy_{0};
};

}  // namespace msvs
