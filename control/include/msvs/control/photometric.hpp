// Photometric compensation: the current image mapped onto the reference's light before an error is
// formed (Photometric in dvs.hpp: a gain and bias per frame, or a field of them from window moments).
// Used by the DVS law and, on the robot, by the loop for every photometric stage (tracker, law).
// Pure: images in, image out.
#pragma once

#include <cstdint>
#include <vector>

#include "msvs/hal/image.hpp"

namespace msvs {

enum class Photometric { kNone, kNormalised, kLocal };

// Scratch of the window moments (summed-area tables, the mean and standard deviation per pixel).
struct WindowScratch {
  std::vector<double> sums;
  std::vector<float> mean, sd;
};

// Local contrast normalisation: out = (I - m) / sqrt(s^2 + eps^2), m and s the mean and standard
// deviation of the valid pixels in the (2 r + 1)^2 window around each pixel (out = 0 where invalid).
// It removes what varies slowly over the view (a shadow's level, vignetting, a gain) and keeps the
// structure, so that the global registration and tracking compare the same edges under two lights;
// unlike the compensator it needs no correspondence between the two images.
void local_contrast(ConstImageView img, const std::uint8_t* valid, int radius, float eps, WindowScratch& scratch,
                    Image& out);

class PhotometricCompensator {
 public:
  void configure(Photometric mode, int window, int width, int height);
  [[nodiscard]] Photometric mode() const { return mode_; }
  // The reference and its valid pixels (0/1 per pixel, width x height; null: all).
  void set_reference(ConstImageView ref, const std::uint8_t* valid);
  // The current image matched to the reference over the pixels valid in both (`valid` null: all),
  // inside `border`, into `out` (width x height). kNormalised: a and b of the frame; kLocal: the gain
  // field is kept (gain()). False when an image is flat over the common pixels (kNormalised).
  bool apply(ConstImageView cur, const std::uint8_t* valid, int border, std::vector<float>& out, double& a, double& b);
  // kLocal: the gain of the last apply() per pixel (the compensated image's gradients are about
  // gain x the current's).
  [[nodiscard]] const std::vector<float>& gain() const { return gains_; }

 private:
  void window_moments(ConstImageView img, const std::uint8_t* valid, std::vector<float>& mean, std::vector<float>& sd);

  Photometric mode_ = Photometric::kNone;
  int window_ = 16, W_ = 0, H_ = 0;
  std::vector<float> ref_;
  std::vector<std::uint8_t> rvalid_, both_;
  std::vector<float> ref_mean_, ref_sd_, cur_mean_, cur_sd_, gains_;
  std::vector<double> sat_;
};

}  // namespace msvs
