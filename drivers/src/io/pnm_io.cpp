#include "msvs/drivers/pnm_io.hpp"

#include <cctype>
#include <fstream>
#include <vector>

namespace msvs {

namespace {
// Next header token, skipping whitespace and '#' comments.
bool token(std::istream& in, std::string& out) {
  out.clear();
  int c = in.get();
  while (c != EOF) {
    if (c == '#') {
      while (c != EOF && c != '\n') c = in.get();
    } else if (std::isspace(c) != 0) {
      c = in.get();
    } else {
      break;
    }
  }
  while (c != EOF && std::isspace(c) == 0 && c != '#') {
    out.push_back(static_cast<char>(c));
    c = in.get();
  }
  return !out.empty();
}
}  // namespace

Result<Cube> read_pnm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return bad_input(path + ": cannot open");
  std::string magic;
  std::string ws;
  std::string hs;
  std::string ms;
  if (!token(in, magic) || (magic != "P5" && magic != "P6")) return bad_input(path + ": not a binary PGM/PPM (P5/P6)");
  if (!token(in, ws) || !token(in, hs) || !token(in, ms)) return bad_input(path + ": truncated PNM header");
  const int w = std::atoi(ws.c_str());
  const int h = std::atoi(hs.c_str());
  const int maxval = std::atoi(ms.c_str());
  if (w <= 0 || h <= 0 || w > 65536 || h > 65536 || maxval <= 0 || maxval > 65535)
    return bad_input(path + ": bad PNM header (" + ws + " x " + hs + ", maxval " + ms + ")");
  const int bands = magic == "P5" ? 1 : 3;
  const std::size_t bytes = maxval > 255 ? 2 : 1;
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  std::vector<unsigned char> raw(n * static_cast<std::size_t>(bands) * bytes);
  in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(raw.size()));  // NOLINT
  if (static_cast<std::size_t>(in.gcount()) != raw.size())
    return bad_input(path + ": truncated: " + std::to_string(in.gcount()) + " of " + std::to_string(raw.size()) +
                     " data bytes");
  Cube c(bands, w, h);
  c.sample_type = bytes == 1 ? SampleType::kU8 : SampleType::kU16;
  c.name = path;
  const auto scale = static_cast<float>(maxval);
  for (std::size_t i = 0; i < n; ++i)
    for (int b = 0; b < bands; ++b) {
      const std::size_t k = (i * static_cast<std::size_t>(bands) + static_cast<std::size_t>(b)) * bytes;
      const unsigned v = bytes == 1 ? raw[k] : (static_cast<unsigned>(raw[k]) << 8U) | raw[k + 1];
      c.band(b)[i] = static_cast<float>(v) / scale;
    }
  if (bands == 3) {
    // Nominal dominant wavelengths of sRGB primaries; no FWHM is known.
    c.band_info()[0].wavelength_nm = 612;
    c.band_info()[1].wavelength_nm = 549;
    c.band_info()[2].wavelength_nm = 465;
  }
  return c;
}

}  // namespace msvs
