// Netpbm images (PGM P5 / PPM P6, 8 or 16 bit) as 1- or 3-band cubes: ViSP's Klimt texture ships
// as Klimt.pgm and Klimt.ppm. A PPM is the RGB special case of a multispectral cube.
#pragma once

#include <string>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

Result<Cube> read_pnm(const std::string& path);

}  // namespace msvs
