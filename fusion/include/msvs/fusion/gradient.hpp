// Image derivatives of a fused image. The filter is ViSP's 7-tap antisymmetric derivative
// (vpImageFilter::derivativeFilterX/Y in ViSP's sources) on the unsmoothed image:
//   dI/du ~ [2047 (I(u+1) - I(u-1)) + 913 (I(u+2) - I(u-2)) + 112 (I(u+3) - I(u-3))] / 8418
// Pixels closer than 3 to the border get 0.
#pragma once

#include <cstdint>
#include <vector>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"

namespace msvs {

inline constexpr int kDerivativeRadius = 3;

void derivative_x(ConstImageView in, ImageView out);
void derivative_y(ConstImageView in, ImageView out);

// Both derivatives, sizing the outputs (no allocation once sized).
void gradients(ConstImageView in, Image& gx, Image& gy);

// The horizontal (or vertical) derivative of every band: the gradient encoders' input. `out` is
// sized on first use.
void band_derivatives(const Cube& in, bool horizontal, Cube& out);

}  // namespace msvs

namespace msvs {

// Separable Gaussian blur (kernel radius ceil(3 sigma), edges clamped). `tmp` is scratch, sized once.
void gaussian_blur(ConstImageView in, float sigma, Image& out, Image& tmp);

}  // namespace msvs

namespace msvs {

// 0 where at least `min_bands` bands of the pixel reach `full_scale`, else 1 (resized to the cube).
// One band in a few clipped is noise at a bright pixel; most of them, a pixel the light saturates.
void saturation_mask(const Cube& cube, float full_scale, int min_bands, Mask& out);

// Shrink the valid region by r pixels (separable min filter): after it, no valid pixel has an
// invalid one within a (2r+1)^2 window, so filters of that support never read invalid samples.
void erode_mask(Mask& mask, int r, std::vector<std::uint8_t>& scratch);

// Support (radius in pixels) of blur(sigma) followed by the derivative filter.
int filter_support(float blur_sigma);

}  // namespace msvs
