// ENVI: a text header (.hdr) next to raw samples. Written by hand: no Debian library reads ENVI
// without pulling GDAL (a large shared library the static firmware cannot carry).
// Supported: interleave bsq/bil/bip, data type 1 (u8), 2 (i16), 4 (f32), 12 (u16), byte order 0/1,
// header offset, `wavelength`, `fwhm` and `wavelength units` (nm or micrometers).
#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/pnm_io.hpp"

namespace msvs {
namespace {

namespace fs = std::filesystem;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

struct Header {
  std::map<std::string, std::string> fields;
};

Result<Header> parse_header(const std::string& path) {
  std::ifstream in(path);
  if (!in) return bad_input(path + ": cannot open ENVI header");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (trim(text).rfind("ENVI", 0) != 0) return bad_input(path + ": not an ENVI header (first word is not 'ENVI')");
  Header h;
  std::size_t pos = text.find('\n');
  while (pos != std::string::npos && pos < text.size()) {
    const std::size_t start = pos + 1;
    std::size_t eq = text.find('=', start);
    std::size_t nl = text.find('\n', start);
    if (eq == std::string::npos) break;
    if (nl != std::string::npos && nl < eq) {  // a line without '=': must be blank
      if (!trim(text.substr(start, nl - start)).empty())
        return bad_input(path + ": malformed header line '" + trim(text.substr(start, nl - start)) + "'");
      pos = nl;
      continue;
    }
    const std::string key = lower(trim(text.substr(start, eq - start)));
    std::size_t vstart = eq + 1;
    while (vstart < text.size() && (text[vstart] == ' ' || text[vstart] == '\t')) ++vstart;
    std::string value;
    if (vstart < text.size() && text[vstart] == '{') {
      const std::size_t close = text.find('}', vstart);
      if (close == std::string::npos) return bad_input(path + ": unterminated '{' in field '" + key + "'");
      value = text.substr(vstart + 1, close - vstart - 1);
      pos = text.find('\n', close);
    } else {
      value = trim(text.substr(vstart, nl == std::string::npos ? std::string::npos : nl - vstart));
      pos = nl;
    }
    h.fields[key] = value;
  }
  return h;
}

Result<long long> get_int(const Header& h, const std::string& hdr, const std::string& key, bool required,
                          long long dflt = 0) {
  const auto it = h.fields.find(key);
  if (it == h.fields.end()) {
    if (required) return bad_input(hdr + ": missing required field '" + key + "'");
    return dflt;
  }
  const std::string v = trim(it->second);
  char* end = nullptr;
  const long long n = std::strtoll(v.c_str(), &end, 10);
  if (v.empty() || end == nullptr || *end != '\0')
    return bad_input(hdr + ": field '" + key + "' is not an integer: '" + v + "'");
  return n;
}

Result<std::vector<double>> get_list(const Header& h, const std::string& hdr, const std::string& key) {
  std::vector<double> out;
  const auto it = h.fields.find(key);
  if (it == h.fields.end()) return out;
  std::stringstream ss(it->second);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item = trim(item);
    if (item.empty()) continue;
    char* end = nullptr;
    const double d = std::strtod(item.c_str(), &end);
    if (end == nullptr || *end != '\0') return bad_input(hdr + ": field '" + key + "' has a non-number '" + item + "'");
    out.push_back(d);
  }
  return out;
}

// Reverse the bytes of one 2- or 4-byte sample in place.
void swap_sample(unsigned char (&s)[4], std::size_t bytes) {
  if (bytes == 2) {
    std::swap(s[0], s[1]);
  } else if (bytes == 4) {
    std::swap(s[0], s[3]);
    std::swap(s[1], s[2]);
  }
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && lower(s.substr(s.size() - suffix.size())) == suffix;
}

// Resolve (header, data) paths from either name.
Result<std::pair<std::string, std::string>> resolve(const std::string& path) {
  const fs::path p(path);
  if (ends_with(path, ".hdr")) {
    const fs::path stem = p.parent_path() / p.stem();
    for (const char* ext : {".img", ".raw", ".dat", ".bsq", ".bil", ".bip", ".IMG", ""}) {
      const fs::path data = fs::path(stem.string() + ext);
      if (fs::exists(data) && fs::is_regular_file(data)) return std::pair{path, data.string()};
    }
    return bad_input(path + ": ENVI data file not found next to the header (tried .img .raw .dat .bsq .bil .bip)");
  }
  for (const fs::path& hdr : {fs::path(path + ".hdr"), p.parent_path() / (p.stem().string() + ".hdr")}) {
    if (fs::exists(hdr)) return std::pair{hdr.string(), path};
  }
  return bad_input(path + ": ENVI header not found (tried " + path + ".hdr and " +
                   (p.parent_path() / p.stem()).string() + ".hdr)");
}

// The header's layout fields, checked.
struct Layout {
  long long w = 0, ht = 0, nb = 0, offset = 0, order = 0;
  SampleType type{};
  std::size_t bytes = 0;
  EnviInterleave il = EnviInterleave::kBsq;
};

Result<Layout> read_layout(const Header& h, const std::string& hdr) {
  auto samples = get_int(h, hdr, "samples", true);
  auto lines = get_int(h, hdr, "lines", true);
  auto bands = get_int(h, hdr, "bands", true);
  auto dtype = get_int(h, hdr, "data type", true);
  auto offset = get_int(h, hdr, "header offset", false, 0);
  auto order = get_int(h, hdr, "byte order", false, 0);
  for (const auto* r : {&samples, &lines, &bands, &dtype, &offset, &order})
    if (!*r) return r->error();
  Layout L;
  L.w = *samples;
  L.ht = *lines;
  L.nb = *bands;
  L.offset = *offset;
  L.order = *order;
  if (L.w <= 0 || L.ht <= 0 || L.nb <= 0 || L.w > 65536 || L.ht > 65536 || L.nb > 1024)
    return bad_input(hdr + ": implausible dimensions samples=" + std::to_string(L.w) +
                     " lines=" + std::to_string(L.ht) + " bands=" + std::to_string(L.nb));
  if (L.offset < 0) return bad_input(hdr + ": negative header offset");
  if (L.order != 0 && L.order != 1)
    return bad_input(hdr + ": byte order must be 0 or 1, got " + std::to_string(L.order));
  switch (*dtype) {
    case 1:
      L.type = SampleType::kU8;
      L.bytes = 1;
      break;
    case 2:
      L.type = SampleType::kI16;
      L.bytes = 2;
      break;
    case 4:
      L.type = SampleType::kF32;
      L.bytes = 4;
      break;
    case 12:
      L.type = SampleType::kU16;
      L.bytes = 2;
      break;
    default:
      return bad_input(hdr + ": unsupported data type " + std::to_string(*dtype) + " (supported: 1, 2, 4, 12)");
  }
  const auto it = h.fields.find("interleave");
  const std::string v = it == h.fields.end() ? "bsq" : lower(trim(it->second));
  if (v == "bsq")
    L.il = EnviInterleave::kBsq;
  else if (v == "bil")
    L.il = EnviInterleave::kBil;
  else if (v == "bip")
    L.il = EnviInterleave::kBip;
  else
    return bad_input(hdr + ": unknown interleave '" + v + "' (bsq, bil or bip)");
  return L;
}

// Wavelengths and FWHMs in nm (empty lists when the header has none), one per band when present.
Status read_bands(const Header& h, const std::string& hdr, long long nb, std::vector<double>& wl,
                  std::vector<double>& fw) {
  auto w = get_list(h, hdr, "wavelength");
  auto f = get_list(h, hdr, "fwhm");
  if (!w) return w.error();
  if (!f) return f.error();
  if (!w->empty() && static_cast<long long>(w->size()) != nb)
    return bad_input(hdr + ": 'wavelength' lists " + std::to_string(w->size()) + " values for " + std::to_string(nb) +
                     " bands");
  if (!f->empty() && static_cast<long long>(f->size()) != nb)
    return bad_input(hdr + ": 'fwhm' lists " + std::to_string(f->size()) + " values for " + std::to_string(nb) +
                     " bands");
  double unit = 1.0;
  if (const auto it = h.fields.find("wavelength units"); it != h.fields.end()) {
    const std::string u = lower(trim(it->second));
    if (u == "micrometers" || u == "um" || u == "microns")
      unit = 1000.0;
    else if (u != "nanometers" && u != "nm" && u != "unknown")
      return bad_input(hdr + ": unknown wavelength units '" + u + "'");
  }
  wl = std::move(w.value());
  fw = std::move(f.value());
  for (double& x : wl) x *= unit;
  for (double& x : fw) x *= unit;
  return ok_status();
}

// The data file's bytes after the header offset; its size must be exactly what the header implies.
Result<std::vector<unsigned char>> read_data(const std::string& data, const std::string& hdr, const Layout& L) {
  std::ifstream in(data, std::ios::binary);
  if (!in) return bad_input(data + ": cannot open ENVI data file");
  const std::size_t need =
      static_cast<std::size_t>(L.w) * static_cast<std::size_t>(L.ht) * static_cast<std::size_t>(L.nb) * L.bytes;
  const auto off = static_cast<std::size_t>(L.offset);
  std::error_code ec;
  const auto have = fs::file_size(data, ec);
  if (ec) return bad_input(data + ": cannot stat ENVI data file");
  if (have < need + off)
    return bad_input(data + ": truncated: header " + hdr + " needs " + std::to_string(need + off) +
                     " bytes, file has " + std::to_string(have));
  if (have > need + off)
    return bad_input(data + ": inconsistent with header " + hdr + ": file has " + std::to_string(have) +
                     " bytes, header implies " + std::to_string(need + off));
  std::vector<unsigned char> raw(need);
  in.seekg(L.offset);
  in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(need));  // NOLINT
  if (!in) return bad_input(data + ": read failed");
  return raw;
}

// One sample (bytes in file order) as a float in the cube's normalised scale.
float decode_sample(const unsigned char* p, const Layout& L, bool swap, float scale) {
  unsigned char s[4];
  std::memcpy(s, p, L.bytes);
  if (swap) swap_sample(s, L.bytes);
  float v = 0.0F;
  switch (L.type) {
    case SampleType::kU8:
      v = static_cast<float>(s[0]) / scale;
      break;
    case SampleType::kU16: {
      std::uint16_t u;
      std::memcpy(&u, s, 2);
      v = static_cast<float>(u) / scale;
      break;
    }
    case SampleType::kI16: {
      std::int16_t i;
      std::memcpy(&i, s, 2);
      v = static_cast<float>(i) / scale;
      break;
    }
    case SampleType::kF32:
      std::memcpy(&v, s, 4);
      break;
  }
  return v;
}

}  // namespace

Result<Cube> read_envi(const std::string& path) {
  auto names = resolve(path);
  if (!names) return names.error();
  const auto& [hdr, data] = names.value();
  auto parsed = parse_header(hdr);
  if (!parsed) return parsed.error();
  auto layout = read_layout(parsed.value(), hdr);
  if (!layout) return layout.error();
  const Layout& L = layout.value();
  std::vector<double> wl, fw;
  if (auto st = read_bands(parsed.value(), hdr, L.nb, wl, fw); !st) return st.error();
  auto raw = read_data(data, hdr, L);
  if (!raw) return raw.error();

  Cube cube(static_cast<int>(L.nb), static_cast<int>(L.w), static_cast<int>(L.ht));
  cube.sample_type = L.type;
  const bool swap = (L.order == 1) != (std::endian::native == std::endian::big);
  const float scale = full_scale(L.type);
  const auto W = static_cast<std::size_t>(L.w);
  const auto B = static_cast<std::size_t>(L.nb);
  const std::size_t plane = W * static_cast<std::size_t>(L.ht);
  for (std::size_t c = 0; c < B; ++c) {
    float* dst = cube.band(static_cast<int>(c)).data();
    for (std::size_t y = 0; y < static_cast<std::size_t>(L.ht); ++y)
      for (std::size_t x = 0; x < W; ++x) {
        const std::size_t idx = L.il == EnviInterleave::kBsq   ? c * plane + y * W + x
                                : L.il == EnviInterleave::kBil ? (y * B + c) * W + x
                                                               : (y * W + x) * B + c;
        dst[y * W + x] = decode_sample(raw->data() + idx * L.bytes, L, swap, scale);
      }
  }
  for (std::size_t c = 0; c < wl.size(); ++c) cube.band_info()[c].wavelength_nm = wl[c];
  for (std::size_t c = 0; c < fw.size(); ++c) cube.band_info()[c].fwhm_nm = fw[c];
  return cube;
}

Status write_envi(const std::string& path, const Cube& cube, const CubeWriteOptions& options) {
  if (cube.empty()) return bad_input(path + ": refusing to write an empty cube");
  std::string data = path;
  std::string hdr;
  if (ends_with(path, ".hdr")) {
    hdr = path;
    data = (fs::path(path).parent_path() / fs::path(path).stem()).string() + ".img";
  } else {
    hdr = (fs::path(path).parent_path() / fs::path(path).stem()).string() + ".hdr";
  }
  const SampleType type = options.use_cube_sample_type ? cube.sample_type : options.sample_type;
  int dtype = 4;
  std::size_t bytes = 4;
  switch (type) {
    case SampleType::kU8:
      dtype = 1;
      bytes = 1;
      break;
    case SampleType::kI16:
      dtype = 2;
      bytes = 2;
      break;
    case SampleType::kU16:
      dtype = 12;
      bytes = 2;
      break;
    case SampleType::kF32:
      break;
  }
  const char* il = options.interleave == EnviInterleave::kBsq   ? "bsq"
                   : options.interleave == EnviInterleave::kBil ? "bil"
                                                                : "bip";
  {
    std::ofstream h(hdr);
    if (!h) return bad_input(hdr + ": cannot create ENVI header");
    h << "ENVI\ndescription = {msvs cube" << (cube.name.empty() ? "" : " " + cube.name) << "}\n";
    h << "samples = " << cube.width() << "\nlines = " << cube.height() << "\nbands = " << cube.bands() << "\n";
    h << "header offset = 0\nfile type = ENVI Standard\ndata type = " << dtype << "\ninterleave = " << il
      << "\nbyte order = " << (options.big_endian ? 1 : 0) << "\n";
    bool any_wl = false;
    bool any_fw = false;
    for (const auto& b : cube.band_info()) {
      any_wl = any_wl || b.has_wavelength();
      any_fw = any_fw || b.has_fwhm();
    }
    h.precision(10);
    if (any_wl) {
      h << "wavelength units = nanometers\nwavelength = {";
      for (int c = 0; c < cube.bands(); ++c)
        h << (c != 0 ? ", " : "") << cube.band_info()[static_cast<std::size_t>(c)].wavelength_nm;
      h << "}\n";
    }
    if (any_fw) {
      h << "fwhm = {";
      for (int c = 0; c < cube.bands(); ++c)
        h << (c != 0 ? ", " : "") << cube.band_info()[static_cast<std::size_t>(c)].fwhm_nm;
      h << "}\n";
    }
    if (!h) return bad_input(hdr + ": write failed");
  }
  const std::size_t plane = cube.plane_size();
  const auto B = static_cast<std::size_t>(cube.bands());
  const auto W = static_cast<std::size_t>(cube.width());
  std::vector<unsigned char> raw(plane * B * bytes);
  const bool swap = options.big_endian != (std::endian::native == std::endian::big);
  for (std::size_t c = 0; c < B; ++c) {
    const float* src = cube.band(static_cast<int>(c)).data();
    for (std::size_t i = 0; i < plane; ++i) {
      const std::size_t y = i / W;
      const std::size_t x = i % W;
      std::size_t idx = 0;
      switch (options.interleave) {
        case EnviInterleave::kBsq:
          idx = c * plane + i;
          break;
        case EnviInterleave::kBil:
          idx = (y * B + c) * W + x;
          break;
        case EnviInterleave::kBip:
          idx = i * B + c;
          break;
      }
      unsigned char s[4];
      const float q = quantise(src[i], type);
      switch (type) {
        case SampleType::kU8:
          s[0] = static_cast<unsigned char>(q);
          break;
        case SampleType::kU16: {
          const auto u = static_cast<std::uint16_t>(q);
          std::memcpy(s, &u, 2);
          break;
        }
        case SampleType::kI16: {
          const auto v = static_cast<std::int16_t>(q);
          std::memcpy(s, &v, 2);
          break;
        }
        case SampleType::kF32:
          std::memcpy(s, &src[i], 4);
          break;
      }
      if (swap) swap_sample(s, bytes);
      std::memcpy(raw.data() + idx * bytes, s, bytes);
    }
  }
  std::ofstream out(data, std::ios::binary);
  if (!out) return bad_input(data + ": cannot create ENVI data file");
  out.write(reinterpret_cast<const char*>(raw.data()), static_cast<std::streamsize>(raw.size()));  // NOLINT
  if (!out) return bad_input(data + ": write failed");
  return ok_status();
}

Result<Cube> read_cube(const std::string& path) {
  if (!fs::exists(path)) return bad_input(path + ": no such file");
  if (ends_with(path, ".tif") || ends_with(path, ".tiff")) return read_tiff(path);
  if (ends_with(path, ".pgm") || ends_with(path, ".ppm")) return read_pnm(path);
  for (const char* ext : {".hdr", ".img", ".raw", ".dat", ".bsq", ".bil", ".bip"})
    if (ends_with(path, ext)) return read_envi(path);
  // Unknown extension: sniff the TIFF magic, else try ENVI.
  std::ifstream in(path, std::ios::binary);
  char m[4] = {};
  in.read(m, 4);
  if ((m[0] == 'I' && m[1] == 'I') || (m[0] == 'M' && m[1] == 'M')) return read_tiff(path);
  return read_envi(path);
}

Status write_cube(const std::string& path, const Cube& cube, const CubeWriteOptions& options) {
  if (ends_with(path, ".tif") || ends_with(path, ".tiff")) return write_tiff(path, cube, options);
  for (const char* ext : {".hdr", ".img", ".raw", ".dat", ".bsq", ".bil", ".bip"})
    if (ends_with(path, ext)) return write_envi(path, cube, options);
  return bad_input(path + ": unknown cube extension (use .tif, .tiff, .hdr or .img)");
}

}  // namespace msvs
