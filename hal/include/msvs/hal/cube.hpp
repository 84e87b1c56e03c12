// The one multispectral cube type of the project: C bands x H x W, float32 in [0,1], band-major
// (BSQ) so that one band is a contiguous plane and a view of it costs nothing.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "msvs/hal/image.hpp"

namespace msvs {

// How the samples were stored in the file the cube came from (and how a writer stores them by
// default, so a read-write round trip is bit-exact).
enum class SampleType : std::uint8_t { kU8, kU16, kI16, kF32 };

inline const char* to_string(SampleType t) {
  switch (t) {
    case SampleType::kU8:
      return "uint8";
    case SampleType::kU16:
      return "uint16";
    case SampleType::kI16:
      return "int16";
    case SampleType::kF32:
      return "float32";
  }
  return "?";
}

// Full scale used to normalise an integer sample type to [0,1].
inline float full_scale(SampleType t) {
  switch (t) {
    case SampleType::kU8:
      return 255.0F;
    case SampleType::kU16:
      return 65535.0F;
    case SampleType::kI16:
      return 32767.0F;
    case SampleType::kF32:
      return 1.0F;
  }
  return 1.0F;
}

struct BandInfo {
  double wavelength_nm = std::numeric_limits<double>::quiet_NaN();  // centre, NaN when unknown
  double fwhm_nm = std::numeric_limits<double>::quiet_NaN();
  [[nodiscard]] bool has_wavelength() const { return std::isfinite(wavelength_nm); }
  [[nodiscard]] bool has_fwhm() const { return std::isfinite(fwhm_nm); }
};

class Cube {
 public:
  Cube() = default;
  Cube(int bands, int width, int height)
      : bands_(bands),
        width_(width),
        height_(height),
        data_(static_cast<std::size_t>(bands) * static_cast<std::size_t>(width) * static_cast<std::size_t>(height),
              0.0F),
        info_(static_cast<std::size_t>(bands)) {}

  [[nodiscard]] int bands() const { return bands_; }
  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] bool empty() const { return data_.empty(); }
  [[nodiscard]] std::size_t plane_size() const {
    return static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  }
  [[nodiscard]] std::size_t size() const { return data_.size(); }

  float* data() { return data_.data(); }
  [[nodiscard]] const float* data() const { return data_.data(); }
  std::span<float> band(int c) { return {data_.data() + static_cast<std::size_t>(c) * plane_size(), plane_size()}; }
  [[nodiscard]] std::span<const float> band(int c) const {
    return {data_.data() + static_cast<std::size_t>(c) * plane_size(), plane_size()};
  }
  ImageView band_view(int c) { return {band(c).data(), width_, height_, width_}; }
  [[nodiscard]] ConstImageView band_view(int c) const { return {band(c).data(), width_, height_, width_}; }
  float& at(int c, int y, int x) { return band(c)[static_cast<std::size_t>(y * width_ + x)]; }
  [[nodiscard]] float at(int c, int y, int x) const { return band(c)[static_cast<std::size_t>(y * width_ + x)]; }

  std::vector<BandInfo>& band_info() { return info_; }
  [[nodiscard]] const std::vector<BandInfo>& band_info() const { return info_; }

  SampleType sample_type = SampleType::kF32;  // storage type of origin
  std::string name;                           // free text (scene name, file name)

  friend bool operator==(const Cube& a, const Cube& b) {
    return a.bands_ == b.bands_ && a.width_ == b.width_ && a.height_ == b.height_ && a.data_ == b.data_;
  }

 private:
  int bands_ = 0;
  int width_ = 0;
  int height_ = 0;
  std::vector<float> data_;
  std::vector<BandInfo> info_;
};

}  // namespace msvs
