// A single-channel float image (the fused image, one band, a gradient) and a cheap non-owning view.
#pragma once

#include <cstddef>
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

}  // namespace msvs
