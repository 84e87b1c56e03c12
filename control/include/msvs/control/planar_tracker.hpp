// Direct photometric tracking of the base's planar pose (x, y, yaw) relative to the pose where the
// reference image was taken: Gauss-Newton (Levenberg-Marquardt damped) image alignment of the
// current fused image onto the reference through the plane-induced warp (Lucas-Kanade, forward
// additive, on the 3 DoF a ground robot has). Pure: images in, pose out.
//
// Why, next to DVS: the reduced 2-DoF law stops in a valley where yaw compensates a lateral offset
// (control/base_servo.hpp). One damped Gauss-Newton step underestimates that offset badly (the
// lateral/yaw mode is weakly observable: for a plane seen fronto-parallel they differ only by the
// perspective term x^2 of the rotation), but iterating the alignment to convergence resolves it, and
// warm-started from the previous cycle it follows the robot through the manoeuvre that corrects the
// offset (control/docking.hpp).
//
// Geometry: a reference pixel u* sees the plane n^T X = d (desired camera frame) at X* = ray * d /
// (n . ray); in the world (= desired base) frame Xw = bMc X*. With the base at (x, y, yaw), the point
// is Xb = Rz(yaw)^T (Xw - (x, y, 0)) in the current base frame and Xc = cMb Xb in the camera; the
// warped sample is I(pi(Xc)). Derivatives: dXb/dx = -Rz^T e_x, dXb/dy = -Rz^T e_y,
// dXb/dyaw = -e_z x Xb; then through cRb and the projection.
//
// Light (TrackLight): the current image is modelled as g I* + o (order 1) or g I* + o + q (I* - 1/2)^2
// (order 2: a tone curve, what clipping at black or full scale and a fusion that is not linear make
// of an exposure change), estimated jointly with the pose in one Gauss-Newton system, as ESM
// tracking does (Silveira and Malis, "Real-time visual tracking under arbitrary illumination
// changes", CVPR 2007). The pairs are the warped ones, so a view that differs from the reference's
// does not bias the light as matching the two images' moments does.
#pragma once

#include <vector>

#include "msvs/control/dvs.hpp"  // PlaneDepth
#include "msvs/hal/camera_model.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/pose.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct PlanarPose {
  double x = 0, y = 0, yaw = 0;  // base pose in the reference base frame (m, m, rad)
};

struct PlanarTrackerConfig {
  Intrinsics cam;
  PlaneDepth plane;
  Pose bMc = Pose::Identity();
  int border = 8;
  int max_iterations = 20;
  double mu = 1e-6;                  // LM damping relative to diag(H)
  double step_tolerance = 1e-5;      // stop when the step is below this (m and rad)
  double min_valid_fraction = 0.25;  // of the reference pixels that must land inside the image
};

// The current image's light against the reference's: cur = gain ref + bias + quad (ref - 1/2)^2.
// `order` says which are estimated: 0 none (brightness constancy), 1 gain and bias, 2 all three.
struct TrackLight {
  int order = 0;
  double gain = 1, bias = 0, quad = 0;
};

struct TrackResult {
  PlanarPose pose;
  double rmse = 0;   // photometric, on [0,1] intensities (after the gain and bias)
  TrackLight light;  // the estimate (the initial one's order)
  std::size_t pixels = 0;
  int iterations = 0;
  bool converged = false;  // the step fell below the tolerance
};

class PlanarTracker {
 public:
  Status configure(const PlanarTrackerConfig& cfg);
  // The reference (blurred) fused image; plane points are precomputed per pixel.
  Status set_reference(ConstImageView ref);
  // Aligns `cur` (with its gradients in pixel units) starting from `init` and `light` (the last
  // frame's estimate warm-starts this one's). `cur_valid` (null: all) marks the current image's
  // usable pixels (not saturated). No allocation.
  Status track(ConstImageView cur, ConstImageView cur_gu, ConstImageView cur_gv, const PlanarPose& init,
               TrackResult& out, TrackLight light = {}, const Mask* cur_valid = nullptr) const;
  [[nodiscard]] const PlanarTrackerConfig& config() const { return cfg_; }

 private:
  PlanarTrackerConfig cfg_;
  int W_ = 0, H_ = 0;
  std::vector<float> ref_;
  std::vector<float> xw_;  // 3 per reference pixel (world point), NaN when the ray misses the plane
};

}  // namespace msvs
