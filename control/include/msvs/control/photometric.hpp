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
