// How a simulated run is judged: the one definition of success that msvs sim, msvs-lab and every
// test use. A run succeeds when the controller's own stop rule fired (the photometric floor, the
// no-drift rule or, under noise, the noise floor: never the iteration cap, a refusal or a divergence) AND the ground
// truth, which only the simulator knows, is within the tolerance. Pure: the stop and the truth's history in, the
// verdict out. The controller never sees the truth; this is the referee's side.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <vector>

namespace msvs {

enum class StopKind : std::uint8_t {
  kPhotometricFloor,  // the photometric error at the scenario's floor
  kNoDrift,           // the mean applied step over the drift window below its thresholds
  kNoiseFloor,        // under image noise: the law averaging frames in its steady state (noise_floor.hpp)
  kIterationCap,      // the maximum iterations
  kLost,              // the reference was not found (registration refused too often)
  kDiverged,          // the photometric error rose far above its start and stayed there
  kLawFailed,         // the law refused a frame (degenerate step, flat image)
  kReplayEnded,       // an open-loop replay ran out of frames
};
const char* to_string(StopKind k);
// The controller's own rule said "done".
[[nodiscard]] constexpr bool stop_rule_fired(StopKind k) {
  return k == StopKind::kPhotometricFloor || k == StopKind::kNoDrift || k == StopKind::kNoiseFloor;
}

struct Tolerance {
  double t_m = 0.01;
  double r_deg = 1.0;
};

// The truth at one iteration: the pose error cdMc (translation m, theta-u degrees).
struct TruthSample {
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d tu_deg = Eigen::Vector3d::Zero();
  [[nodiscard]] double t_m() const { return t.norm(); }
  [[nodiscard]] double r_deg() const { return tu_deg.norm(); }
};

struct Outcome {
  bool success = false;                 // stop_rule_fired && truth_within_tolerance
  bool truth_within_tolerance = false;  // at the last iteration
  StopKind stop = StopKind::kIterationCap;
  // The first iteration from which the truth stays within the tolerance to the end (none: it ends
  // outside).
  std::optional<int> settle_iteration;
  // Steady-state jitter: the root mean square distance of the pose error from its mean over the last
  // `jitter_window` iterations (translation m, rotation degrees on theta-u).
  double jitter_t_m = 0, jitter_r_deg = 0;
  int jitter_samples = 0;
};

Outcome judge_run(StopKind stop, const std::vector<TruthSample>& truth, const Tolerance& tol, int jitter_window = 50);

// The 95 % Wilson score interval of k successes in n runs (Wilson, "Probable inference...", JASA
// 1927): {low, high} as fractions; {0, 1} for n = 0.
std::pair<double, double> wilson_interval(int k, int n, double z = 1.959963984540054);

}  // namespace msvs
