// Photometric Direct Visual Servoing (ViSP's vpFeatureLuminance and LM law; "Photometric visual servoing",
// C. Collewet, E. Marchand, IEEE T-RO 2011), with planar depth. Pure: images in, twist out; no I/O, no clock.
//
// Feature: the fused image I (values in [0,1]); error e = I - I* over pixels inside the border that
// are valid in both images. Interaction row per pixel (columns vx vy vz wx wy wz), with
// Ix = px dI/du, Iy = py dI/dv and the plane n^T X = d of the desired camera frame:
//   1/Z = (n . (x, y, 1)) / d        (constant Z for a fronto-parallel plane)
//   L = [Ix/Z, Iy/Z, -(x Ix + y Iy)/Z, -x y Ix - (1 + y^2) Iy, (1 + x^2) Ix + x y Iy, x Iy - y Ix]
// Law (Levenberg-Marquardt): delta = (H + mu diag(H))^-1 L^T e, H = L^T L; the twist is
// v = -(k (.) delta) * s / dt with per-DoF gains k (fraction of the damped Gauss-Newton step taken
// per iteration, ViSP's lambda * dt) and s = 1, or the adaptive boost s = lambda(|delta|_inf)/linf.
// L is taken at the desired image (fixed, as ViSP's LM example), the current one, or their mean
// (ESM-style: gradients (grad I + grad I*) / 2).
#pragma once

#include <cstddef>
#include <optional>
#include <vector>

#include "msvs/control/adaptive_gain.hpp"
#include "msvs/control/photometric.hpp"
#include "msvs/hal/camera_model.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/pose.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

enum class InteractionAt { kDesired, kCurrent, kMean };

// Photometric compensation of the current image before the error is formed:
//   kNone        e = I - I* (brightness constancy, the paper's and ViSP's law);
//   kNormalised  e = a I + b - I* with a = s* / s and b = m* - a m, the mean m and standard deviation
//                s of each image over the pixels valid in both: a global gain and bias per frame, so
//                the error is the zero-mean normalised one (ZNCC's residual) scaled to I*'s contrast.
//                Matching the moments rather than regressing I* on I keeps the gain from collapsing
//                when the images are still far apart.
//   kLocal       the same with the moments of a (2 r + 1)^2 window around each pixel (r =
//                photometric_window): a gain and bias field, for light that varies over the view
//                (a cast shadow, vignetting). a = sqrt((s*^2 + eps^2) / (s^2 + eps^2)) keeps flat
//                windows from amplifying noise.
// (enum Photometric and the compensator: photometric.hpp)

struct PlaneDepth {
  Eigen::Vector3d normal{0, 0, 1};  // unit normal in the desired camera frame
  double distance = 1.0;            // d > 0 in n^T X = d
};

struct DvsConfig {
  Intrinsics cam;
  int border = 10;  // pixels ignored at each side (ViSP: 10); at least the derivative radius
  InteractionAt interaction = InteractionAt::kDesired;
  PlaneDepth plane;
  double mu_initial = 0.01;  // ViSP: 0.01, then 1e-4 after iteration 90
  double mu_final = 1e-4;
  int mu_switch_iteration = 90;
  Vec6 gain = Vec6::Constant(1.2);  // ViSP: lambda 30 x dt 0.04
  std::optional<AdaptiveGain> adaptive;
  Photometric photometric = Photometric::kNone;
  int photometric_window = 16;  // kLocal: the window's half size r in pixels
  // Robust weights (iteratively reweighted least squares, Tukey's biweight): each pixel's error e
  // weighs w = (1 - (e / c)^2)^2 for |e| < c, else 0, with c = 4.685 x 1.4826 x the median |e| of the
  // frame (95 % efficiency on Gaussian errors). What the reference does not contain (an occluder, a
  // specular patch) leaves the law instead of biasing it; far from the goal every error is large,
  // the scale with them, and the weights stay near 1. As in robust photometric tracking (Comport,
  // Marchand and Chaumette, "Statistically robust 2-D visual servoing", IEEE T-RO 2006). Needs the
  // interaction at the current image or the mean (kDesired's H* is precomputed unweighted).
  bool robust = false;

  // The paper's simulation gains: 0.1 for translation, 0.05 for rotation.
  static Vec6 paper_gains() { return (Vec6() << 0.1, 0.1, 0.1, 0.05, 0.05, 0.05).finished(); }
};

struct DvsStep {
  Vec6 velocity = Vec6::Zero();  // camera twist (m/s, rad/s)
  Vec6 delta = Vec6::Zero();     // damped Gauss-Newton step (m, rad)
  double sse_255 = 0;            // sum of squared errors in 8-bit grey levels over used pixels
  double rmse = 0;               // root mean square error on [0,1] intensities
  std::size_t pixels = 0;        // pixels used
  double mu = 0;
  double gain_boost = 1;
  double photometric_gain = 1, photometric_bias = 0;  // a, b applied to the current image (kNormalised)
  // The compensated image's noise variance relative to the current image's: a^2 (kNormalised), the
  // mean of the gain field's squares (kLocal), 1 without compensation.
  double noise_scale = 1;
  // robust: Tukey's c (0 without) and the fraction of the used pixels with a non-zero weight.
  double robust_scale = 0, inlier_fraction = 1;
  // The normal equations of this step (H = L^T L, g = L^T e): a reduced law (control/base_servo)
  // projects them onto the DoF a robot has.
  Mat6 H = Mat6::Zero();
  Vec6 g = Vec6::Zero();
};

// Sum of squared differences in 8-bit grey levels over the pixels inside `border` that are valid in
// both masks (null = all valid): the stopping rule of ViSP's example.
double photometric_sse_255(ConstImageView current, ConstImageView desired, const Mask* current_valid,
                           const Mask* desired_valid, int border);

// The noise of the law's normal equations (noise_floor.hpp uses it): Sigma_g, the covariance of
// g = L^T e that one fresh frame's noise gives, and H = L*^T L* over the same pixels.
struct GradientNoise {  // (Dvs::gradient_noise)
  Mat6 sigma_g = Mat6::Zero();
  Mat6 H = Mat6::Zero();
  int blocks = 0;  // independent blocks the estimate sums
  // The covariance of the full Gauss-Newton step, H^-1 Sigma_g H^-1.
  [[nodiscard]] Mat6 step_covariance() const;
};

class Dvs {
 public:
  Status configure(const DvsConfig& cfg);
  [[nodiscard]] const DvsConfig& config() const { return cfg_; }

  // Reference image and its gradients (du, dv in pixel units); `valid` may be null. Masks must
  // already exclude pixels whose filters (blur, derivative) read invalid samples (erode_mask).
  Status set_reference(ConstImageView desired, ConstImageView gu, ConstImageView gv, const Mask* valid);

  // Measured on two more captures of the reference's view (the camera standing still), a and b,
  // each with its gradients: over a grid of `grid` x `grid` blocks tiling the inside of the border
  // (0: blocks of about 16 pixels, 4 to 16 a side, wider than the fused image's noise correlation), the law's g_j =
  // L_j^T e_j of each capture (e = capture - I*, L the law's own: at the reference's gradients, the capture's, or their
  // mean) differ by the fresh noise alone, as the reference's own noise is common to both; the blocks are independent,
  // so Sigma_g = 1/2 sum_j (g_j(a) - g_j(b)) (g_j(a) - g_j(b))^T. A clean camera gives 0.
  struct Capture {
    ConstImageView image, gu, gv;
  };
  [[nodiscard]] Result<GradientNoise> gradient_noise(const Capture& a, const Capture& b, const Mask* valid,
                                                     int grid = 0) const;

  // The interaction row of pixel (u, v) with image gradients (gu, gv) in pixel units.
  [[nodiscard]] Vec6 interaction_row(int u, int v, float gu, float gv) const;

  // One control iteration. Gradients of the current image are read only for kCurrent and kMean.
  Status step(ConstImageView current, ConstImageView gu, ConstImageView gv, const Mask* valid, int iteration, double dt,
              DvsStep& out);

 private:
  // Rows of L for pixels [u0, u0 + count) of image row y, each multiplied by mask[u] (null: 1).
  void row_interaction(int y, int u0, int count, const float* gu, const float* gv, float* const L[6],
                       const float* mask) const;
  // Tukey's c for this frame (robust): from the median absolute error over the used pixels.
  float robust_scale(ConstImageView current, const Mask* valid);
  static constexpr int kBlock = 1024;  // pixels per Gram block

  DvsConfig cfg_;
  int W_ = 0, H_ = 0;
  std::vector<float> x_, y_;  // normalised coordinates per column / row
  std::vector<float> ref_;    // I*
  std::vector<std::uint8_t> rvalid_;
  std::vector<float> ref_gu_, ref_gv_;
  std::vector<float> Lstar_;    // kDesired: 6 rows of W per image row, precomputed
  std::vector<float> abs_err_;  // robust: |e| of the frame's used pixels (the median's scratch)
  double Hstar_[21] = {};
  std::vector<float> scratch_;                     // 7 x W: interaction rows and error of one image row
  Eigen::Matrix<float, Eigen::Dynamic, 8> block_;  // [L0..L5 e pad] per pixel of a block
  std::vector<float> norm_, norm_gu_, norm_gv_;    // the compensated current image and its gradients
  PhotometricCompensator comp_;
  std::vector<std::uint8_t> cvalid_;
  bool has_ref_ = false;

  // Photometric compensation of the current image (and its gradients when the law reads them):
  // the views are redirected to the compensated copies. False: a flat image.
  bool compensate(ConstImageView& current, ConstImageView& gu, ConstImageView& gv, const Mask* valid, double& a,
                  double& b);
};

}  // namespace msvs
