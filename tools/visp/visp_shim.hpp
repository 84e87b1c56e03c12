// Plain interface to ViSP 3.5 (compiled as C++17 in visp_shim.cpp).
#pragma once

namespace msvs::bench {

struct VispServoResult {
  int iterations;
  double t_mm, r_deg, sse;
};

// Median time (ms) of ViSP's feature + LM law on 8-bit images (W x H, row-major).
double visp_time_feature_law(const unsigned char* desired, const unsigned char* current, int W, int H, double px,
                             double py, double u0, double v0, int reps);

// ViSP's own photometric servo example (LM, L at desired) on a texture; iterations and final errors.
VispServoResult visp_run_servo(const unsigned char* texture, int tw, int th);

}  // namespace msvs::bench
