// A single-channel float image (the fused image, one band, a gradient) and a cheap non-owning view.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace msvs {

// Non-owning view of a row-major float plane; `stride` is in elements.
template <typename T>
struct PlaneView {
  T* data = nullptr;
  int width = 0;
  int height = 0;
  std::ptrdiff_t stride = 0;

  // A mutable view converts to a read-only one.
  operator PlaneView<const T>() const { return {data, width, height, stride}; }  // NOLINT(google-explicit-constructor)
  T& operator()(int y, int x) const { return data[y * stride + x]; }
  T* row(int y) const { return data + y * stride; }
  [[nodiscard]] std::size_t size() const { return static_cast<std::size_t>(width) * static_cast<std::size_t>(height); }
  [[nodiscard]] bool contiguous() const { return stride == width; }
  // A plane with contiguous rows seen as one span (only valid when contiguous()).
  [[nodiscard]] std::span<T> span() const { return {data, size()}; }
};

using ImageView = PlaneView<float>;
using ConstImageView = PlaneView<const float>;

class Image {
 public:
  Image() = default;
  Image(int width, int height, float fill = 0.0F)
      : width_(width), height_(height), px_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), fill) {}

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] std::size_t size() const { return px_.size(); }
  [[nodiscard]] bool empty() const { return px_.empty(); }
  float* data() { return px_.data(); }
  [[nodiscard]] const float* data() const { return px_.data(); }
  float& operator()(int y, int x) { return px_[static_cast<std::size_t>(y * width_ + x)]; }
  float operator()(int y, int x) const { return px_[static_cast<std::size_t>(y * width_ + x)]; }
  ImageView view() { return {px_.data(), width_, height_, width_}; }
  [[nodiscard]] ConstImageView view() const { return {px_.data(), width_, height_, width_}; }
  // Resize keeping capacity (no allocation when shrinking or equal: hot paths size once).
  void resize(int width, int height) {
    width_ = width;
    height_ = height;
    px_.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  }

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<float> px_;
};

// Per-pixel validity (1 = the pixel sees the scene and may enter the control law).
class Mask {
 public:
  Mask() = default;
  Mask(int width, int height, std::uint8_t fill = 1)
      : width_(width), height_(height), v_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), fill) {}
  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] std::size_t size() const { return v_.size(); }
  [[nodiscard]] bool empty() const { return v_.empty(); }
  std::uint8_t* data() { return v_.data(); }
  [[nodiscard]] const std::uint8_t* data() const { return v_.data(); }
  std::uint8_t& operator()(int y, int x) { return v_[static_cast<std::size_t>(y * width_ + x)]; }
  std::uint8_t operator()(int y, int x) const { return v_[static_cast<std::size_t>(y * width_ + x)]; }
  void resize(int width, int height) {
    width_ = width;
    height_ = height;
    v_.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  }
  [[nodiscard]] std::size_t count() const {
    std::size_t n = 0;
    for (const auto b : v_) n += b != 0 ? 1U : 0U;
    return n;
  }

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<std::uint8_t> v_;
};

}  // namespace msvs
