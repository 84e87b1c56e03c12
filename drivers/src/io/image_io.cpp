#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

#include "msvs/drivers/image_io.hpp"

namespace msvs {
namespace {

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

std::uint8_t to_u8(float v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v * 255.0F), 0L, 255L)); }

int nearest_band(const Cube& cube, double nm, int fallback) {
  int best = fallback;
  double dist = std::numeric_limits<double>::infinity();
  for (int c = 0; c < cube.bands(); ++c) {
    const auto& b = cube.band_info()[static_cast<std::size_t>(c)];
    if (b.has_wavelength() && std::abs(b.wavelength_nm - nm) < dist) {
      dist = std::abs(b.wavelength_nm - nm);
      best = c;
    }
  }
  return std::clamp(best, 0, cube.bands() - 1);
}

}  // namespace

Status write_png(const std::string& path, const std::vector<std::uint8_t>& pixels, int width, int height,
                 int channels) {
  if (width <= 0 || height <= 0 || (channels != 1 && channels != 3) ||
      pixels.size() != static_cast<std::size_t>(width * height * channels))
    return bad_input(path + ": bad PNG geometry");
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "wb"));
  if (!f) return bad_input(path + ": cannot create PNG file");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png != nullptr ? png_create_info_struct(png) : nullptr;
  if (png == nullptr || info == nullptr) {
    png_destroy_write_struct(&png, &info);
    return runtime_error(path + ": libpng initialisation failed");
  }
  // libpng reports errors by longjmp; no C++ object with a destructor lives across this point.
  if (setjmp(png_jmpbuf(png)) != 0) {  // NOLINT(cert-err52-cpp)
    png_destroy_write_struct(&png, &info);
    return runtime_error(path + ": libpng write error");
  }
  png_init_io(png, f.get());
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
               channels == 1 ? PNG_COLOR_TYPE_GRAY : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < height; ++y) png_write_row(png, pixels.data() + static_cast<std::size_t>(y * width * channels));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return ok_status();
}

Status write_png(const std::string& path, ConstImageView image, float lo, float hi) {
  if (lo == hi) {
    lo = std::numeric_limits<float>::infinity();
    hi = -lo;
    for (int y = 0; y < image.height; ++y)
      for (int x = 0; x < image.width; ++x) {
        lo = std::min(lo, image(y, x));
        hi = std::max(hi, image(y, x));
      }
    if (!(hi > lo)) hi = lo + 1.0F;
  }
  std::vector<std::uint8_t> px(image.size());
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      px[static_cast<std::size_t>(y * image.width + x)] = to_u8((image(y, x) - lo) / (hi - lo));
  return write_png(path, px, image.width, image.height, 1);
}

Status write_preview_png(const std::string& path, const Cube& cube, PreviewMode mode) {
  if (cube.empty()) return bad_input(path + ": empty cube");
  const int n = cube.bands();
  int r = 0;
  int g = 0;
  int b = 0;
  if (mode == PreviewMode::kNatural) {
    r = nearest_band(cube, 620, std::min(2, n - 1));
    g = nearest_band(cube, 530, std::min(1, n - 1));
    b = nearest_band(cube, 470, 0);
  } else {
    r = nearest_band(cube, 820, n - 1);
    g = nearest_band(cube, 660, std::min(2, n - 1));
    b = nearest_band(cube, 560, std::min(1, n - 1));
  }
  // A fixed gain and display gamma for every cube (no per-scene stretch), so previews of different
  // scenes and methods stay comparable.
  const std::size_t plane = cube.plane_size();
  const float gain = 1.4F;
  std::vector<std::uint8_t> px(plane * 3);
  for (std::size_t i = 0; i < plane; ++i) {
    const int ch[3] = {r, g, b};
    for (int k = 0; k < 3; ++k)
      px[i * 3 + static_cast<std::size_t>(k)] =
          to_u8(std::pow(std::clamp(cube.band(ch[k])[i] * gain, 0.0F, 1.0F), 1.0F / 2.2F));
  }
  return write_png(path, px, cube.width(), cube.height(), 3);
}

}  // namespace msvs
