// The base's dead-reckoned pose over the last seconds, to answer "where was the base when this frame
// was exposed?". A camera frame reaches the loop a fusion stage after its exposure (about 0.6 s in
// the HIL VM, tens of ms on the robot); a pose measured on it is the pose at its exposure stamp, and
// the base has moved since. Fixed-size ring (no allocation), linear interpolation between samples
// (the feedback comes at 50 Hz on the SCOUT MINI: 20 ms of constant twist between two samples).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <optional>

namespace msvs {

struct OdomSample {
  std::int64_t t_ns = 0;
  double x = 0, y = 0, yaw = 0;  // arbitrary start frame
};

class OdomHistory {
 public:
  static constexpr std::size_t kCapacity = 512;  // > 10 s at 50 Hz
  void push(const OdomSample& s) {
    if (n_ > 0 && s.t_ns <= ring_[(head_ + kCapacity - 1) % kCapacity].t_ns) return;  // time must advance
    ring_[head_] = s;
    head_ = (head_ + 1) % kCapacity;
    if (n_ < kCapacity) ++n_;
  }
  void clear() { n_ = head_ = 0; }
  [[nodiscard]] std::size_t size() const { return n_; }
  // The pose at t: interpolated between the samples around it; the newest sample for a t up to
  // `hold_ns` past it (the next feedback has not come yet); nullopt outside the history.
  [[nodiscard]] std::optional<OdomSample> at(std::int64_t t, std::int64_t hold_ns = 100'000'000) const {
    if (n_ == 0) return std::nullopt;
    const OdomSample& newest = get(n_ - 1);
    if (t >= newest.t_ns) return t - newest.t_ns <= hold_ns ? std::optional<OdomSample>(newest) : std::nullopt;
    if (t < get(0).t_ns) return std::nullopt;
    // Binary search for the last sample at or before t.
    std::size_t lo = 0, hi = n_ - 1;  // get(lo).t <= t < get(hi).t
    while (hi - lo > 1) {
      const std::size_t mid = (lo + hi) / 2;
      (get(mid).t_ns <= t ? lo : hi) = mid;
    }
    const OdomSample &a = get(lo), &b = get(hi);
    const double f = static_cast<double>(t - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
    OdomSample o;
    o.t_ns = t;
    o.x = a.x + f * (b.x - a.x);
    o.y = a.y + f * (b.y - a.y);
    o.yaw = a.yaw + f * (b.yaw - a.yaw);
    return o;
  }

 private:
  // k-th oldest sample.
  [[nodiscard]] const OdomSample& get(std::size_t k) const { return ring_[(head_ + kCapacity - n_ + k) % kCapacity]; }
  std::array<OdomSample, kCapacity> ring_{};
  std::size_t head_ = 0, n_ = 0;
};

}  // namespace msvs
