// PNG output through libpng (static in the firmware): fused images and false-colour previews.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

// 8-bit grey (channels = 1) or RGB (channels = 3), row-major interleaved.
Status write_png(const std::string& path, const std::vector<std::uint8_t>& pixels, int width, int height, int channels);

// A float image in [lo, hi] mapped to 8-bit grey. lo == hi means "use the image's min/max".
Status write_png(const std::string& path, ConstImageView image, float lo = 0.0F, float hi = 1.0F);

// Three bands of a cube as RGB with a common gain and gamma (no per-channel stretch, so colours stay
// comparable between scenes). Bands are chosen by nearest wavelength when the cube has them.
enum class PreviewMode { kNatural, kColourInfrared };
Status write_preview_png(const std::string& path, const Cube& cube, PreviewMode mode = PreviewMode::kNatural);

}  // namespace msvs
