// When a wheeled base's servo run is over, from what the loop saw in its last cycles. Pure: fixed
// rings sized once (no allocation per cycle), values in, decisions out.
//   GoalWindow    the estimated goal (x, y, yaw in the base frame) of each control iteration: the run
//                 has converged when the windowed mean is inside the thresholds and the mean
//                 magnitude is too (no oscillation through them).
//   StallDetector the commands of the photometric law: it is at its fixed point when the signed mean
//                 over the window is below the stall thresholds (noise jitter averages out, a
//                 systematic approach does not) and the mean magnitude is small (no oscillation
//                 through zero).
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <vector>

#include "msvs/control/base_servo.hpp"

namespace msvs {

class GoalWindow {
 public:
  explicit GoalWindow(std::size_t capacity = 10000) : ring_(capacity, Eigen::Vector3d::Zero()) {}
  void push(const Eigen::Vector3d& goal);
  void clear() { n_ = 0; }
  [[nodiscard]] std::size_t size() const { return n_; }
  [[nodiscard]] std::size_t capacity() const { return ring_.size(); }
  // Mean of the newest `count` goals (count <= size()).
  [[nodiscard]] Eigen::Vector3d mean(std::size_t count) const;
  // The newest `count` goals (false when fewer were pushed): |mean (x, y)| < t_m, |mean yaw| < r_rad,
  // and the mean of |(x, y)| and of |yaw| below 3 t_m and 3 r_rad.
  [[nodiscard]] bool settled(std::size_t count, double t_m, double r_rad) const;

 private:
  [[nodiscard]] const Eigen::Vector3d& newest(std::size_t k) const {
    return ring_[(pos_ + ring_.size() - 1 - k) % ring_.size()];
  }
  std::vector<Eigen::Vector3d> ring_;
  std::size_t n_ = 0, pos_ = 0;
};

class StallDetector {
 public:
  explicit StallDetector(std::size_t capacity = 10000) : ring_(capacity, BaseCommand{}) {}
  void push(const BaseCommand& c);
  [[nodiscard]] std::size_t capacity() const { return ring_.size(); }
  // Over the newest `window` commands (window <= capacity()): |mean v| < v_mps, |mean w| < w_radps,
  // mean |v| < 10 v_mps and mean |w| < 10 w_radps.
  [[nodiscard]] bool still(std::size_t window, double v_mps, double w_radps) const;

 private:
  std::vector<BaseCommand> ring_;
  std::size_t pos_ = 0;
};

}  // namespace msvs
