// One fusion interface: cube -> one image. Pixel Selection, mean and PCA here; the learned encoder
// implements the same interface. Pure: no I/O, no clocks.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/parallel.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

class Fusion {
 public:
  virtual ~Fusion() = default;
  [[nodiscard]] virtual std::string_view name() const = 0;
  // Fit what the method fits on the reference view (PCA basis, Pixel Selection band map). `valid`
  // may be null (every pixel valid). Methods without a fit ignore it.
  virtual Status fit_reference(const Cube& /*reference*/, const Mask* /*valid*/) { return ok_status(); }
  // Fuse a cube into `out` (resized on first use, reused afterwards).
  virtual Status fuse(const Cube& cube, Image& out) = 0;
  // Workers for row-parallel kernels (methods that have none ignore it).
  virtual void set_parallel(ParallelFor* /*pool*/) {}
};

// Chromatic adaptation before fusion. A change of the light's colour scales each band by its own
// factor (von Kries' coefficient rule), and a sensor's offset (the paper's noise has a mean) is
// added to every band alike, so each band of the current cube is mapped by its own gain and offset
// onto the reference band's mean and standard deviation over the view: a_b = s*_b / s_b,
// c_b = m*_b - a_b m_b. A fusion that is not linear in the bands (the encoder, Pixel Selection)
// then sees the bands in the reference's proportions.
class ChromaticAdaptation {
 public:
  void set_reference(const Cube& reference);
  [[nodiscard]] bool ready() const { return !ref_mean_.empty(); }
  // Maps `cube`'s bands in place; false (unchanged) when its bands differ from the reference's or
  // a band is flat.
  bool apply(Cube& cube);
  [[nodiscard]] const std::vector<float>& gains() const { return gains_; }

 private:
  std::vector<double> ref_mean_, ref_sd_;
  std::vector<float> gains_, offsets_;
};

// Equal-weight grey: the mean of the bands.
class MeanFusion final : public Fusion {
 public:
  [[nodiscard]] std::string_view name() const override { return "mean"; }
  Status fuse(const Cube& cube, Image& out) override;
};

// Inverse-variance weighted band mean: w_b = (1 / sigma_b^2) / sum_c (1 / sigma_c^2), sigma_b the
// band's noise measured once on the reference cube. It is the band mean when the bands are equally
// noisy (the paper's noise) and the minimum-variance mean of equal signals when they are not (a
// sensor whose bands collect different numbers of photons). The noise is Immerkaer's estimate ("Fast
// noise variance estimation", CVIU 1996: the response of a 3x3 kernel that cancels locally linear
// signal has 6 sigma of standard deviation under white noise), made robust to the scene's edges with
// the median absolute response (1.4826 MAD) instead of its mean.
class SnrMeanFusion final : public Fusion {
 public:
  [[nodiscard]] std::string_view name() const override { return "snr"; }
  Status fit_reference(const Cube& reference, const Mask* valid) override;
  Status fuse(const Cube& cube, Image& out) override;
  // Per band, after fit_reference (the mean's 1/bands before it).
  [[nodiscard]] const std::vector<float>& weights() const { return w_; }
  [[nodiscard]] const std::vector<float>& noise() const { return sigma_; }

 private:
  std::vector<float> w_, sigma_;
  std::vector<float> scratch_;
};

// First principal component of the band vectors of the reference cube. The image is
// sum_c w_c (x_c - mu_c) / sum_c |w_c| + mean(mu): it has the mean's range and the PCA's contrast.
class PcaFusion final : public Fusion {
 public:
  [[nodiscard]] std::string_view name() const override { return "pca"; }
  Status fit_reference(const Cube& reference, const Mask* valid) override;
  Status fuse(const Cube& cube, Image& out) override;
  [[nodiscard]] const std::vector<float>& weights() const { return w_; }

 private:
  std::vector<float> w_;
  std::vector<float> mu_;
  float offset_ = 0;
};

// Pixel Selection (our design; the prior method's exact rule is not published):
//  1. On the reference cube, each band's mean mu_c and standard deviation sigma_c (valid pixels) are
//     measured once and held fixed; a frame's band is standardised as z_c = (x_c - mu_c) / sigma_c.
//  2. In every frame, per band, the gradient magnitude |grad z_c| (7-tap derivative) averaged over
//     a (2r+1)^2 window, so the choice follows texture regions rather than single pixels.
//  3. Each pixel takes the band with the largest averaged normalised gradient magnitude: the band
//     where that part of the scene has the most structure for the photometric error.
//  4. F(p) = mu_bar + sigma_bar * z_{s(p)}(p), mu_bar and sigma_bar the band averages, so bands of
//     different brightness join without seams.
// The choice is a local function of the frame's own cube, so it moves with the scene: a band map
// chosen once on the reference and held fixed was tried first and fails as soon as the view moves
// (the map stays on the sensor while the scene slides under it, creating edges that do not move).
// Its weakness is by design the prior method's: a pixel uses one band, so that band's noise passes
// through unattenuated, and under noise the choice itself flickers between bands.
class PixelSelectionFusion final : public Fusion {
 public:
  explicit PixelSelectionFusion(int window_radius = 2) : radius_(window_radius) {}
  [[nodiscard]] std::string_view name() const override { return "ps"; }
  Status fit_reference(const Cube& reference, const Mask* valid) override;
  Status fuse(const Cube& cube, Image& out) override;
  // The band chosen per pixel by the last fuse().
  [[nodiscard]] const std::vector<std::uint8_t>& band_map() const { return map_; }

 private:
  int radius_;
  std::vector<std::uint8_t> map_;
  std::vector<float> best_;
  std::vector<double> integral_;
  Image z_, gx_, gy_;
  std::vector<float> mu_, inv_sigma_;
  float mu_bar_ = 0, sigma_bar_ = 1;
};

// ps | mean | snr | pca (the learned encoder joins with its weights).
Result<std::unique_ptr<Fusion>> make_fusion(std::string_view method);

}  // namespace msvs
