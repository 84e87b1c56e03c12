#include "msvs/drivers/sim_outcome.hpp"

#include <algorithm>
#include <cmath>

namespace msvs {

const char* to_string(StopKind k) {
  switch (k) {
    case StopKind::kPhotometricFloor:
      return "photometric floor";
    case StopKind::kNoDrift:
      return "no drift";
    case StopKind::kNoiseFloor:
      return "noise floor";
    case StopKind::kIterationCap:
      return "iteration cap";
    case StopKind::kLost:
      return "lost";
    case StopKind::kDiverged:
      return "diverged";
    case StopKind::kLawFailed:
      return "law failed";
    case StopKind::kReplayEnded:
      return "replay ended";
  }
  return "?";
}

namespace {
bool within(const TruthSample& s, const Tolerance& tol) {
  return std::isfinite(s.t_m()) && std::isfinite(s.r_deg()) && s.t_m() <= tol.t_m && s.r_deg() <= tol.r_deg;
}
}  // namespace

Outcome judge_run(StopKind stop, const std::vector<TruthSample>& truth, const Tolerance& tol, int jitter_window) {
  Outcome o;
  o.stop = stop;
  if (truth.empty()) return o;
  o.truth_within_tolerance = within(truth.back(), tol);
  o.success = stop_rule_fired(stop) && o.truth_within_tolerance;
  if (o.truth_within_tolerance) {
    auto k = static_cast<int>(truth.size()) - 1;
    while (k > 0 && within(truth[static_cast<std::size_t>(k - 1)], tol)) --k;
    o.settle_iteration = k;
  }
  const auto n = std::min<std::size_t>(truth.size(), static_cast<std::size_t>(std::max(1, jitter_window)));
  Eigen::Vector3d mt = Eigen::Vector3d::Zero(), mr = Eigen::Vector3d::Zero();
  for (std::size_t i = truth.size() - n; i < truth.size(); ++i) {
    mt += truth[i].t;
    mr += truth[i].tu_deg;
  }
  mt /= static_cast<double>(n);
  mr /= static_cast<double>(n);
  double st = 0, sr = 0;
  for (std::size_t i = truth.size() - n; i < truth.size(); ++i) {
    st += (truth[i].t - mt).squaredNorm();
    sr += (truth[i].tu_deg - mr).squaredNorm();
  }
  o.jitter_t_m = std::sqrt(st / static_cast<double>(n));
  o.jitter_r_deg = std::sqrt(sr / static_cast<double>(n));
  o.jitter_samples = static_cast<int>(n);
  return o;
}

std::pair<double, double> wilson_interval(int k, int n, double z) {
  if (n <= 0) return {0.0, 1.0};
  const double nn = n, p = k / nn, z2 = z * z;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn)) / (1 + z2 / nn);
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

}  // namespace msvs
