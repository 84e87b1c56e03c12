// The look-at benchmark's starts (docs/bench-lookat.md), from the protocol of Felton and Marchand's
// latent-space servoing (github SamFlt/dlvs, latentvs/inference/pose_generators.py,
// PoseLookingAtSamePointWithNoiseAndRotationZGenerator), implemented from its description: the
// desired camera 0.6 m in front of the plane, looking at its centre; each start at the desired
// position plus a uniform draw in +-0.6, +-0.6, +-0.15 m, looking at a point on one of 4 circles
// around the plane's centre (radius 0.08, 0.16, 0.24, 0.32 m, 125 starts each, angle uniform), then
// rolled about its optical axis by an angle spaced linearly over [-roll_max, roll_max] within each
// circle. The world frame is the desired camera's (x right, y down, z towards the plane), so a
// start's pose is directly msvs sim's --init (cdMc).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace msvs::lab {

struct LookatStart {
  int index = 0;
  std::string family;            // index mod 4: vehicle, forest, rocks, field
  std::array<double, 6> init{};  // tx ty tz (m), theta-u (deg): cdMc
  double circle_m = 0;           // the looked-at point's circle
  double roll_deg = 0;           // the roll about the optical axis
  double rotation_deg = 0;       // |theta-u|
  double translation_m = 0;
};

inline constexpr double kLookatDistance = 0.6, kLookatFocal = 570;
inline constexpr int kLookatSize = 234, kLookatStarts = 500;
inline constexpr std::uint64_t kLookatSeed = 36;

std::vector<LookatStart> lookat_starts(double roll_max_deg, std::uint64_t seed = kLookatSeed,
                                       int count = kLookatStarts);
// The starts as CSV (index,family,circle_m,roll_deg,tx,ty,tz,rx,ry,rz: the --init six last).
std::string lookat_csv(const std::vector<LookatStart>& starts);
// The half-size (m) of the plane around its centre that every start's view lands inside.
double lookat_plane_half_size(const std::vector<LookatStart>& starts);

}  // namespace msvs::lab
