// Plain interface to ViSP 3.5 (compiled as C++17 in visp_shim.cpp).
#pragma once

#include <functional>

namespace msvs::bench {

struct VispServoResult {
  int iterations = 0;
  double t_mm = 0, r_deg = 0, sse = 0;
  bool stopped = false;  // its own stop rule (the SSE threshold) fired before the iteration cap
  // The final pose error cdMc: translation (m) and theta-u (degrees).
  double t[3] = {0, 0, 0}, tu_deg[3] = {0, 0, 0};
};

// A start pose in msvs sim's --init convention: the start camera in the desired camera's frame
// (cdMc), metres and theta-u degrees.
struct CdMc {
  double tx = 0, ty = 0, tz = 0, rx = 0, ry = 0, rz = 0;
};

// Median time (ms) of ViSP's feature + LM law on 8-bit images (W x H, row-major).
double visp_time_feature_law(const unsigned char* desired, const unsigned char* current, int W, int H, double px,
                             double py, double u0, double v0, int reps);

// ViSP's own photometric servo example (LM, L at desired, vpImageSimulator's rendering) on a
// texture; iterations and final errors. Without a start, the example's own (cMo t = (0, 0, 1.2),
// theta-u (15, -5, 20) degrees); with one, cMo = cdMc^-1 cdMo (cdMo: t = (0, 0, 1), the example's).
VispServoResult visp_run_servo(const unsigned char* texture, int tw, int th, const CdMc* start = nullptr,
                               int max_iters = 400);

// ViSP's photometric servo (vpFeatureLuminance, its example's LM law: L at the desired image,
// lambda 30, mu 0.01 -> 1e-4 after 90 iterations, dt 0.04) on images another renderer makes: the
// look-at benchmark's peer on the same renders as msvs. `render(cMo, out)` fills a W x H 8-bit image
// for the pose cMo (row-major 4x4, the plane's frame in the camera's); the camera moves by ViSP's
// exponential map of its twist. Stops when the SSE over the image inside a 10-pixel border is at most
// `sse_stop` (its example's 1e4 over 320x240 scales with the pixel count) or after max_iters.
struct VispRenderedServo {
  int width = 0, height = 0;
  double px = 0, py = 0, u0 = 0, v0 = 0;
  double sse_stop = 1e4;
  int max_iters = 1500;
};
VispServoResult visp_servo_rendered(const VispRenderedServo& cfg, const double cdMo[16], const double cMo0[16],
                                    const std::function<void(const double cMo[16], unsigned char* out)>& render);

}  // namespace msvs::bench
