// Multi-sample TIFF through libtiff: 8/16-bit unsigned, 16-bit signed and 32-bit float samples,
// contiguous (chunky) or separate (planar) configuration, strips or tiles, any codec libtiff has.
// Band wavelengths/FWHMs travel in ImageDescription as "msvs-cube wavelength=a,b,.. fwhm=a,b,..".
#include <tiffio.h>

#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>
#include <vector>

#include "msvs/drivers/cube_io.hpp"

namespace msvs {
namespace {

// libtiff reports through global handlers; collect the last message per thread so the error we
// return names libtiff's reason (e.g. "Read error at scanline 12") next to the file.
thread_local std::string g_tiff_msg;

// libtiff's printf-style format: the attribute lets the compilers check the forwarding.
__attribute__((format(printf, 2, 0))) void tiff_error_handler(const char* module, const char* fmt, va_list ap) {
  char buf[512];
  std::vsnprintf(buf, sizeof buf, fmt, ap);
  g_tiff_msg = std::string(module != nullptr ? module : "libtiff") + ": " + buf;
}
void tiff_warning_handler(const char* /*module*/, const char* /*fmt*/, va_list /*ap*/) {}

struct HandlerInstall {
  HandlerInstall() {
    TIFFSetErrorHandler(tiff_error_handler);
    TIFFSetWarningHandler(tiff_warning_handler);
  }
};
void install_handlers() { static const HandlerInstall once; }

struct TiffCloser {
  void operator()(TIFF* t) const { TIFFClose(t); }
};
using TiffPtr = std::unique_ptr<TIFF, TiffCloser>;

Error tiff_error(const std::string& path, const std::string& what) {
  std::string msg = path + ": " + what;
  if (!g_tiff_msg.empty()) msg += " (" + g_tiff_msg + ")";
  return bad_input(msg);
}

bool parse_list(const std::string& text, const std::string& key, std::vector<double>& out) {
  const auto pos = text.find(key + "=");
  if (pos == std::string::npos) return false;
  std::string list = text.substr(pos + key.size() + 1);
  list = list.substr(0, list.find_first_of(" \n\t"));
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(std::strtod(item.c_str(), nullptr));
  return true;
}

template <typename T>
float sample_to_float(const unsigned char* p, float scale) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return static_cast<float>(v) / scale;
}

// The pixel layout of a TIFF's data.
struct TiffGeometry {
  std::uint32_t width = 0, height = 0;
  std::uint16_t spp = 1;
  bool separate = false;  // one plane per sample (PLANARCONFIG_SEPARATE)
  std::size_t bytes = 1;  // per sample
  [[nodiscard]] std::size_t px_bytes() const { return separate ? bytes : bytes * spp; }
};

// One pixel's samples at p: the plane's own band (separate planes) or every band in turn.
template <class Put>
void put_pixel(const TiffGeometry& g, int plane, std::size_t pixel, const unsigned char* p, Put& put) {
  if (g.separate) {
    put(plane, pixel, p);
  } else {
    for (int c = 0; c < g.spp; ++c) put(c, pixel, p + static_cast<std::size_t>(c) * g.bytes);
  }
}

// Every tile, each sample handed to put(band, pixel, bytes).
template <class Put>
Status read_tiles(TIFF* tif, const std::string& path, const TiffGeometry& g, Put& put) {
  std::uint32_t tw = 0;
  std::uint32_t th = 0;
  TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tw);
  TIFFGetField(tif, TIFFTAG_TILELENGTH, &th);
  if (tw == 0 || th == 0) return tiff_error(path, "tiled TIFF without tile size");
  std::vector<unsigned char> buf(static_cast<std::size_t>(TIFFTileSize(tif)));
  const std::size_t px_bytes = g.px_bytes();
  const int planes = g.separate ? g.spp : 1;
  for (int s = 0; s < planes; ++s)
    for (std::uint32_t y0 = 0; y0 < g.height; y0 += th)
      for (std::uint32_t x0 = 0; x0 < g.width; x0 += tw) {
        if (TIFFReadTile(tif, buf.data(), x0, y0, 0, static_cast<std::uint16_t>(s)) < 0)
          return tiff_error(path, "truncated or corrupt tile at x=" + std::to_string(x0) + " y=" + std::to_string(y0));
        for (std::uint32_t y = y0; y < std::min(g.height, y0 + th); ++y)
          for (std::uint32_t x = x0; x < std::min(g.width, x0 + tw); ++x) {
            put_pixel(g, s, static_cast<std::size_t>(y) * g.width + x,
                      buf.data() + ((y - y0) * tw + (x - x0)) * px_bytes, put);
          }
      }
  return ok_status();
}

// Every scanline (strips), each sample handed to put(band, pixel, bytes).
template <class Put>
Status read_scanlines(TIFF* tif, const std::string& path, const TiffGeometry& g, Put& put) {
  const std::size_t px_bytes = g.px_bytes();
  const auto line = static_cast<std::size_t>(TIFFScanlineSize(tif));
  if (line < px_bytes * g.width) return tiff_error(path, "scanline shorter than the image width");
  std::vector<unsigned char> buf(line);
  const int planes = g.separate ? g.spp : 1;
  for (int s = 0; s < planes; ++s)
    for (std::uint32_t y = 0; y < g.height; ++y) {
      if (TIFFReadScanline(tif, buf.data(), y, static_cast<std::uint16_t>(s)) < 0)
        return tiff_error(path, "truncated or corrupt data at row " + std::to_string(y) +
                                    (g.separate ? ", sample " + std::to_string(s) : std::string()));
      for (std::uint32_t x = 0; x < g.width; ++x) {
        put_pixel(g, s, static_cast<std::size_t>(y) * g.width + x, buf.data() + x * px_bytes, put);
      }
    }
  return ok_status();
}

// Wavelengths and FWHMs from an msvs-cube ImageDescription (other descriptions are ignored).
Status read_band_info(TIFF* tif, const std::string& path, std::uint16_t spp, Cube& cube) {
  char* desc = nullptr;
  if (TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &desc) != 1 || desc == nullptr) return ok_status();
  const std::string text(desc);
  if (text.rfind("msvs-cube", 0) != 0) return ok_status();
  std::vector<double> wl;
  std::vector<double> fw;
  parse_list(text, "wavelength", wl);
  parse_list(text, "fwhm", fw);
  if ((!wl.empty() && wl.size() != spp) || (!fw.empty() && fw.size() != spp))
    return tiff_error(path, "ImageDescription lists " + std::to_string(wl.size()) + " wavelengths for " +
                                std::to_string(spp) + " bands");
  for (std::size_t c = 0; c < wl.size(); ++c) cube.band_info()[c].wavelength_nm = wl[c];
  for (std::size_t c = 0; c < fw.size(); ++c) cube.band_info()[c].fwhm_nm = fw[c];
  return ok_status();
}

}  // namespace

Result<Cube> read_tiff(const std::string& path) {
  install_handlers();
  g_tiff_msg.clear();
  TiffPtr tif(TIFFOpen(path.c_str(), "r"));
  if (!tif) return tiff_error(path, "cannot open as TIFF");

  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint16_t spp = 1;
  std::uint16_t bps = 8;
  std::uint16_t fmt = SAMPLEFORMAT_UINT;
  std::uint16_t planar = PLANARCONFIG_CONTIG;
  if (TIFFGetField(tif.get(), TIFFTAG_IMAGEWIDTH, &width) != 1 ||
      TIFFGetField(tif.get(), TIFFTAG_IMAGELENGTH, &height) != 1)
    return tiff_error(path, "missing image width or length");
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_SAMPLESPERPIXEL, &spp);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_BITSPERSAMPLE, &bps);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_SAMPLEFORMAT, &fmt);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_PLANARCONFIG, &planar);
  if (width == 0 || height == 0 || width > 65536 || height > 65536)
    return tiff_error(path, "implausible size " + std::to_string(width) + "x" + std::to_string(height));
  if (spp == 0 || spp > 1024) return tiff_error(path, "implausible samples per pixel " + std::to_string(spp));

  SampleType type{};
  if (bps == 8 && fmt == SAMPLEFORMAT_UINT) {
    type = SampleType::kU8;
  } else if (bps == 16 && fmt == SAMPLEFORMAT_UINT) {
    type = SampleType::kU16;
  } else if (bps == 16 && fmt == SAMPLEFORMAT_INT) {
    type = SampleType::kI16;
  } else if (bps == 32 && fmt == SAMPLEFORMAT_IEEEFP) {
    type = SampleType::kF32;
  } else {
    return tiff_error(path, "unsupported sample type: " + std::to_string(bps) + " bits, format " + std::to_string(fmt));
  }
  const std::size_t bytes = bps / 8U;
  const float scale = full_scale(type);

  Cube cube(static_cast<int>(spp), static_cast<int>(width), static_cast<int>(height));
  cube.sample_type = type;
  auto put = [&](int band, std::size_t pixel, const unsigned char* p) {
    float v = 0.0F;
    switch (type) {
      case SampleType::kU8:
        v = static_cast<float>(*p) / scale;
        break;
      case SampleType::kU16:
        v = sample_to_float<std::uint16_t>(p, scale);
        break;
      case SampleType::kI16:
        v = sample_to_float<std::int16_t>(p, scale);
        break;
      case SampleType::kF32:
        v = sample_to_float<float>(p, 1.0F);
        break;
    }
    cube.band(band)[pixel] = v;
  };

  const TiffGeometry g{width, height, spp, planar == PLANARCONFIG_SEPARATE, bytes};
  if (auto st =
          TIFFIsTiled(tif.get()) != 0 ? read_tiles(tif.get(), path, g, put) : read_scanlines(tif.get(), path, g, put);
      !st)
    return st.error();
  if (auto st = read_band_info(tif.get(), path, spp, cube); !st) return st.error();
  return cube;
}

Status write_tiff(const std::string& path, const Cube& cube, const CubeWriteOptions& options) {
  install_handlers();
  g_tiff_msg.clear();
  if (cube.empty()) return bad_input(path + ": refusing to write an empty cube");
  const SampleType type = options.use_cube_sample_type ? cube.sample_type : options.sample_type;
  TiffPtr tif(TIFFOpen(path.c_str(), "w"));
  if (!tif) return tiff_error(path, "cannot create");
  const auto spp = static_cast<std::uint16_t>(cube.bands());
  const auto width = static_cast<std::uint32_t>(cube.width());
  const auto height = static_cast<std::uint32_t>(cube.height());
  std::uint16_t bps = 8;
  std::uint16_t fmt = SAMPLEFORMAT_UINT;
  switch (type) {
    case SampleType::kU8:
      break;
    case SampleType::kU16:
      bps = 16;
      break;
    case SampleType::kI16:
      bps = 16;
      fmt = SAMPLEFORMAT_INT;
      break;
    case SampleType::kF32:
      bps = 32;
      fmt = SAMPLEFORMAT_IEEEFP;
      break;
  }
  const bool separate = options.planar == TiffPlanar::kSeparate;
  TIFFSetField(tif.get(), TIFFTAG_IMAGEWIDTH, width);
  TIFFSetField(tif.get(), TIFFTAG_IMAGELENGTH, height);
  TIFFSetField(tif.get(), TIFFTAG_SAMPLESPERPIXEL, spp);
  TIFFSetField(tif.get(), TIFFTAG_BITSPERSAMPLE, bps);
  TIFFSetField(tif.get(), TIFFTAG_SAMPLEFORMAT, fmt);
  TIFFSetField(tif.get(), TIFFTAG_PLANARCONFIG, separate ? PLANARCONFIG_SEPARATE : PLANARCONFIG_CONTIG);
  TIFFSetField(tif.get(), TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
  if (spp > 1) {
    // All samples beyond the first are "unspecified" extra samples (not alpha).
    std::vector<std::uint16_t> extra(spp - 1U, EXTRASAMPLE_UNSPECIFIED);
    TIFFSetField(tif.get(), TIFFTAG_EXTRASAMPLES, static_cast<std::uint16_t>(extra.size()), extra.data());
  }
  std::uint16_t comp = COMPRESSION_NONE;
  if (options.compression == TiffCompression::kDeflate) comp = COMPRESSION_ADOBE_DEFLATE;
  if (options.compression == TiffCompression::kLzw) comp = COMPRESSION_LZW;
  TIFFSetField(tif.get(), TIFFTAG_COMPRESSION, comp);
  if (comp != COMPRESSION_NONE)
    TIFFSetField(tif.get(), TIFFTAG_PREDICTOR,
                 type == SampleType::kF32 ? PREDICTOR_FLOATINGPOINT : PREDICTOR_HORIZONTAL);
  TIFFSetField(tif.get(), TIFFTAG_ROWSPERSTRIP, TIFFDefaultStripSize(tif.get(), 0));

  std::ostringstream desc;
  desc << "msvs-cube";
  bool any_wl = false;
  bool any_fw = false;
  for (const auto& b : cube.band_info()) {
    any_wl = any_wl || b.has_wavelength();
    any_fw = any_fw || b.has_fwhm();
  }
  desc.precision(10);
  if (any_wl) {
    desc << " wavelength=";
    for (int c = 0; c < cube.bands(); ++c)
      desc << (c != 0 ? "," : "") << cube.band_info()[static_cast<std::size_t>(c)].wavelength_nm;
  }
  if (any_fw) {
    desc << " fwhm=";
    for (int c = 0; c < cube.bands(); ++c)
      desc << (c != 0 ? "," : "") << cube.band_info()[static_cast<std::size_t>(c)].fwhm_nm;
  }
  TIFFSetField(tif.get(), TIFFTAG_IMAGEDESCRIPTION, desc.str().c_str());

  const std::size_t bytes = bps / 8U;
  const std::size_t per_px = separate ? 1 : spp;
  std::vector<unsigned char> line(bytes * per_px * width);
  auto store = [&](unsigned char* p, float v) {
    const float q = quantise(v, type);
    switch (type) {
      case SampleType::kU8:
        *p = static_cast<unsigned char>(q);
        break;
      case SampleType::kU16: {
        const auto s = static_cast<std::uint16_t>(q);
        std::memcpy(p, &s, 2);
        break;
      }
      case SampleType::kI16: {
        const auto s = static_cast<std::int16_t>(q);
        std::memcpy(p, &s, 2);
        break;
      }
      case SampleType::kF32:
        std::memcpy(p, &v, 4);
        break;
    }
  };
  const int planes = separate ? spp : 1;
  for (int s = 0; s < planes; ++s)
    for (std::uint32_t y = 0; y < height; ++y) {
      for (std::uint32_t x = 0; x < width; ++x) {
        const std::size_t pixel = static_cast<std::size_t>(y) * width + x;
        if (separate) {
          store(line.data() + x * bytes, cube.band(s)[pixel]);
        } else {
          for (int c = 0; c < spp; ++c)
            store(line.data() + (x * per_px + static_cast<std::size_t>(c)) * bytes, cube.band(c)[pixel]);
        }
      }
      if (TIFFWriteScanline(tif.get(), line.data(), y, static_cast<std::uint16_t>(s)) < 0)
        return tiff_error(path, "write failed at row " + std::to_string(y));
    }
  return ok_status();
}

}  // namespace msvs
