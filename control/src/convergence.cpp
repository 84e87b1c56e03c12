#include "msvs/control/convergence.hpp"

#include <algorithm>
#include <cmath>

namespace msvs {

void GoalWindow::push(const Eigen::Vector3d& goal) {
  ring_[pos_] = goal;
  pos_ = (pos_ + 1) % ring_.size();
  n_ = std::min(n_ + 1, ring_.size());
}

Eigen::Vector3d GoalWindow::mean(std::size_t count) const {
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < count; ++k) m += newest(k);
  return m / static_cast<double>(count);
}

bool GoalWindow::settled(std::size_t count, double t_m, double r_rad) const {
  if (count == 0 || n_ < count) return false;
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  double mt = 0, mr = 0;
  for (std::size_t k = 0; k < count; ++k) {
    const Eigen::Vector3d& g = newest(k);
    m += g;
    mt += std::hypot(g(0), g(1));
    mr += std::abs(g(2));
  }
  const double n = static_cast<double>(count);
  m /= n;
  return std::hypot(m(0), m(1)) < t_m && std::abs(m(2)) < r_rad && mt / n < 3 * t_m && mr / n < 3 * r_rad;
}

void StallDetector::push(const BaseCommand& c) {
  ring_[pos_] = c;
  pos_ = (pos_ + 1) % ring_.size();
}

bool StallDetector::still(std::size_t window, double v_mps, double w_radps) const {
  if (window == 0) return false;
  double mv = 0, mw = 0, av = 0, aw = 0;
  for (std::size_t k = 0; k < window; ++k) {
    const BaseCommand& c = ring_[(pos_ + ring_.size() - 1 - k) % ring_.size()];
    mv += c.v;
    mw += c.w;
    av += std::abs(c.v);
    aw += std::abs(c.w);
  }
  const double n = static_cast<double>(window);
  mv /= n;
  mw /= n;
  av /= n;
  aw /= n;
  return std::abs(mv) < v_mps && std::abs(mw) < w_radps && av < 10 * v_mps && aw < 10 * w_radps;
}

}  // namespace msvs
