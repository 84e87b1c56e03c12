// Pinhole intrinsics (no distortion), ViSP's notation: px, py focal lengths in pixels, (u0, v0)
// principal point; normalised coordinates x = (u - u0) / px, y = (v - v0) / py.
#pragma once

namespace msvs {

struct Intrinsics {
  double px = 700;
  double py = 700;
  double u0 = 256;
  double v0 = 256;
  int width = 512;
  int height = 512;
};

}  // namespace msvs
