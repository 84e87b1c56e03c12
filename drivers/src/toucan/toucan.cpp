// TOUCAN pipeline (see the header). The calibration file is TOML read with Debian's toml++ (built
// without exceptions: every error becomes a message naming the file, the key and the line).
#define TOML_EXCEPTIONS 0
#include "msvs/drivers/toucan.hpp"

#include <toml++/toml.h>

#include "msvs/drivers/ascii_text.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

#include "msvs/drivers/cube_io.hpp"

namespace msvs {
namespace {

Error cal_error(const std::string& origin, const std::string& what) { return bad_input(origin + ": " + what); }

template <typename T>
bool get_num(const toml::table& t, const char* key, T& out) {
  if (auto v = t[key].value<T>()) {
    out = *v;
    return true;
  }
  return false;
}

Result<std::vector<double>> get_array(const toml::table& t, const char* key, const std::string& origin,
                                      const std::string& section) {
  const toml::array* a = t[key].as_array();
  if (a == nullptr) return cal_error(origin, "[" + section + "] " + key + " missing or not an array");
  std::vector<double> v;
  for (const auto& e : *a) {
    if (auto d = e.value<double>()) {
      v.push_back(*d);
    } else {
      return cal_error(origin, "[" + section + "] " + key + " holds a non-number");
    }
  }
  return v;
}

Eigen::MatrixXd crosstalk_matrix(const ToucanCalibration& cal) {
  const int C = cal.channels;
  Eigen::MatrixXd m = Eigen::MatrixXd::Identity(C, C);
  if (static_cast<int>(cal.crosstalk.size()) == C * C)
    for (int r = 0; r < C; ++r)
      for (int c = 0; c < C; ++c) m(r, c) = cal.crosstalk[static_cast<std::size_t>(r * C + c)];
  return m;
}

void finish(ToucanCalibration& cal) {
  cal.wavelength_order.resize(static_cast<std::size_t>(cal.channels));
  std::iota(cal.wavelength_order.begin(), cal.wavelength_order.end(), 0);
  std::stable_sort(cal.wavelength_order.begin(), cal.wavelength_order.end(), [&](int a, int b) {
    return cal.bands[static_cast<std::size_t>(a)].wavelength_nm < cal.bands[static_cast<std::size_t>(b)].wavelength_nm;
  });
}

}  // namespace

Result<ToucanCalibration> parse_toucan_calibration(const std::string& text, const std::string& origin,
                                                   const std::string& base_dir) {
  if (auto st = check_ascii(text, origin); !st) return st.error();
  toml::parse_result pr = toml::parse(text, origin);
  if (!pr) {
    std::ostringstream m;
    m << origin << ":" << pr.error().source().begin.line << ": " << pr.error().description();
    return bad_input(m.str());
  }
  const toml::table& t = pr.table();
  // Unknown keys are errors: a typo must not silently fall back to a default.
  static const std::vector<std::string> top = {"format", "unit", "sensor", "mosaic", "bands", "correction"};
  for (const auto& [k, v] : t) {
    if (std::find(top.begin(), top.end(), std::string(k.str())) == top.end())
      return cal_error(origin, "unknown key '" + std::string(k.str()) + "'");
  }
  ToucanCalibration cal;
  std::int64_t format = 0;
  if (!get_num(t, "format", format) || format != 1) return cal_error(origin, "'format' must be 1");
  cal.unit = t["unit"].value_or(std::string{});
  if (cal.unit.empty()) return cal_error(origin, "'unit' (the unit's serial number) is missing");
  const toml::table* s = t["sensor"].as_table();
  const toml::table* m = t["mosaic"].as_table();
  const toml::table* b = t["bands"].as_table();
  if (s == nullptr || m == nullptr || b == nullptr)
    return cal_error(origin, "[sensor], [mosaic] and [bands] are required");
  auto check_keys = [&](const toml::table& tab, const std::string& name,
                        const std::vector<std::string>& keys) -> Status {
    for (const auto& [k, v] : tab)
      if (std::find(keys.begin(), keys.end(), std::string(k.str())) == keys.end())
        return cal_error(origin, "unknown key '" + std::string(k.str()) + "' in [" + name + "]");
    return ok_status();
  };
  if (auto st = check_keys(*s, "sensor", {"width", "height", "bit_depth", "black_level", "saturation"}); !st)
    return st.error();
  if (auto st = check_keys(*m, "mosaic", {"macro_width", "macro_height", "offset_x", "offset_y", "cells"}); !st)
    return st.error();
  if (auto st = check_keys(*b, "bands", {"centre_nm", "fwhm_nm"}); !st) return st.error();
  std::int64_t w = 0, h = 0, bits = 0, mw = 0, mh = 0, ox = 0, oy = 0;
  if (!get_num(*s, "width", w) || !get_num(*s, "height", h) || !get_num(*s, "bit_depth", bits))
    return cal_error(origin, "[sensor] needs integer width, height and bit_depth");
  if (w < 1 || h < 1 || w > 16384 || h > 16384) return cal_error(origin, "[sensor] width/height out of range");
  if (bits < 8 || bits > 16) return cal_error(origin, "[sensor] bit_depth must be 8..16");
  cal.width = static_cast<int>(w);
  cal.height = static_cast<int>(h);
  cal.bit_depth = static_cast<int>(bits);
  cal.black_level = (*s)["black_level"].value_or(0.0);
  cal.saturation = (*s)["saturation"].value_or(std::ldexp(1.0, cal.bit_depth) - 1);
  if (cal.black_level < 0 || cal.black_level >= cal.saturation)
    return cal_error(origin, "[sensor] black_level must be below saturation");
  if (!get_num(*m, "macro_width", mw) || !get_num(*m, "macro_height", mh))
    return cal_error(origin, "[mosaic] needs macro_width and macro_height");
  if (mw < 1 || mh < 1 || mw > 16 || mh > 16) return cal_error(origin, "[mosaic] macro-pixel size must be 1..16");
  get_num(*m, "offset_x", ox);
  get_num(*m, "offset_y", oy);
  if (ox < 0 || oy < 0 || ox >= mw || oy >= mh)
    return cal_error(origin, "[mosaic] offsets must lie inside one macro-pixel");
  cal.layout.macro_width = static_cast<int>(mw);
  cal.layout.macro_height = static_cast<int>(mh);
  cal.layout.offset_x = static_cast<int>(ox);
  cal.layout.offset_y = static_cast<int>(oy);
  auto cells = get_array(*m, "cells", origin, "mosaic");
  if (!cells) return cells.error();
  if (static_cast<std::int64_t>(cells->size()) != mw * mh)
    return cal_error(origin, "[mosaic] cells has " + std::to_string(cells->size()) + " entries, the macro-pixel has " +
                                 std::to_string(mw * mh));
  auto centre = get_array(*b, "centre_nm", origin, "bands");
  if (!centre) return centre.error();
  auto fwhm = get_array(*b, "fwhm_nm", origin, "bands");
  if (!fwhm) return fwhm.error();
  if (centre->size() != fwhm->size() || centre->empty() || centre->size() > 64)
    return cal_error(origin, "[bands] centre_nm and fwhm_nm must have the same, non-zero length");
  cal.channels = static_cast<int>(centre->size());
  std::vector<int> seen(static_cast<std::size_t>(cal.channels), 0);
  for (double c : *cells) {
    const int ci = static_cast<int>(c);
    if (ci != c || ci < -1 || ci >= cal.channels)
      return cal_error(origin,
                       "[mosaic] cells must hold channel numbers 0.." + std::to_string(cal.channels - 1) + " or -1");
    if (ci >= 0) ++seen[static_cast<std::size_t>(ci)];
    cal.layout.cells.push_back(ci);
  }
  for (int c = 0; c < cal.channels; ++c)
    if (seen[static_cast<std::size_t>(c)] != 1)
      return cal_error(origin, "[mosaic] channel " + std::to_string(c) + " appears " +
                                   std::to_string(seen[static_cast<std::size_t>(c)]) +
                                   " times in cells (exactly once expected)");
  for (std::size_t i = 0; i < centre->size(); ++i) {
    if (!((*centre)[i] > 300 && (*centre)[i] < 1100) || !((*fwhm)[i] > 0 && (*fwhm)[i] < 300))
      return cal_error(origin, "[bands] channel " + std::to_string(i) + " has an implausible centre or FWHM");
    cal.bands.push_back(BandInfo{(*centre)[i], (*fwhm)[i]});
  }
  if (const toml::table* c = t["correction"].as_table()) {
    if (auto st = check_keys(*c, "correction", {"crosstalk", "dark", "flat"}); !st) return st.error();
    if ((*c)["crosstalk"]) {
      auto x = get_array(*c, "crosstalk", origin, "correction");
      if (!x) return x.error();
      if (static_cast<int>(x->size()) != cal.channels * cal.channels)
        return cal_error(origin, "[correction] crosstalk has " + std::to_string(x->size()) + " values, need " +
                                     std::to_string(cal.channels * cal.channels));
      cal.crosstalk = *x;
      const Eigen::MatrixXd mm = crosstalk_matrix(cal);
      if (std::abs(mm.determinant()) < 1e-9) return cal_error(origin, "[correction] crosstalk matrix is singular");
    }
    const int bw = cal.layout.band_width(cal.width), bh = cal.layout.band_height(cal.height);
    for (const char* key : {"dark", "flat"}) {
      if (auto f = (*c)[key].value<std::string>()) {
        const std::string path = (std::filesystem::path(base_dir) / *f).string();
        auto cube = read_cube(path);
        if (!cube) return cube.error();
        if (cube->bands() != cal.channels || cube->width() != bw || cube->height() != bh)
          return cal_error(origin, std::string("[correction] ") + key + " '" + path + "' must be " +
                                       std::to_string(cal.channels) + " bands of " + std::to_string(bw) + "x" +
                                       std::to_string(bh));
        (std::string(key) == "dark" ? cal.dark : cal.flat) = std::move(*cube);
      }
    }
  }
  finish(cal);
  return cal;
}

Result<ToucanCalibration> load_toucan_calibration(const std::string& path) {
  std::ifstream f(path);
  if (!f) return bad_input("cannot read calibration file '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_toucan_calibration(ss.str(), path, std::filesystem::path(path).parent_path().string());
}

std::string format_toucan_calibration(const ToucanCalibration& cal) {
  std::ostringstream o;
  o.precision(10);
  auto list = [&o](const auto& v, int per_line) {
    o << "[";
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (i > 0) o << (per_line > 0 && i % static_cast<std::size_t>(per_line) == 0 ? ",\n  " : ", ");
      o << v[i];
    }
    o << "]\n";
  };
  std::string unit;
  for (const char c : cal.unit) unit += (c == '"' || c == '\\') ? '_' : c;
  o << "format = 1\nunit = \"" << unit << "\"\n\n[sensor]\nwidth = " << cal.width << "\nheight = " << cal.height
    << "\nbit_depth = " << cal.bit_depth << "\nblack_level = " << cal.black_level << "\nsaturation = " << cal.saturation
    << "\n\n[mosaic]\nmacro_width = " << cal.layout.macro_width << "\nmacro_height = " << cal.layout.macro_height
    << "\noffset_x = " << cal.layout.offset_x << "\noffset_y = " << cal.layout.offset_y << "\ncells = ";
  list(cal.layout.cells, cal.layout.macro_width);
  std::vector<double> centre, fwhm;
  for (const BandInfo& b : cal.bands) {
    centre.push_back(b.wavelength_nm);
    fwhm.push_back(b.fwhm_nm);
  }
  o << "\n[bands]\ncentre_nm = ";
  list(centre, 0);
  o << "fwhm_nm = ";
  list(fwhm, 0);
  if (!cal.crosstalk.empty()) {
    o << "\n[correction]\ncrosstalk = ";
    list(cal.crosstalk, cal.channels);
  }
  return o.str();
}

ToucanCalibration simulated_toucan_calibration(int band_size, int bit_depth) {
  ToucanCalibration cal;
  cal.unit = "SIMULATED (nominal T4 bands; layout and crosstalk made up)";
  cal.layout.macro_width = 4;
  cal.layout.macro_height = 4;
  // Sensor channels in a non-monotonic order, as the SDK's getWavelengthOrder() implies is possible.
  cal.layout.cells = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, -1, -1, -1, -1, -1, -1};
  cal.width = cal.height = 4 * band_size;
  cal.bit_depth = bit_depth;
  cal.black_level = std::ldexp(1.0, bit_depth - 8);  // 16 counts at 12 bits
  cal.saturation = std::ldexp(1.0, bit_depth) - 1;
  const double centre[10] = {470, 430, 520, 570, 620, 670, 720, 770, 870, 820};
  const double fwhm[10] = {50, 55, 45, 40, 35, 35, 35, 35, 30, 30};
  cal.channels = 10;
  for (int i = 0; i < 10; ++i) cal.bands.push_back(BandInfo{centre[i], fwhm[i]});
  cal.crosstalk.assign(100, 0.0);
  for (int r = 0; r < 10; ++r)
    for (int c = 0; c < 10; ++c)
      cal.crosstalk[static_cast<std::size_t>(r * 10 + c)] =
          r == c ? 1.0 + 0.05 * r : (std::abs(r - c) == 1 ? -0.02 : 0.0);
  finish(cal);
  return cal;
}

Status demosaic(const RawFrame& raw, const ToucanCalibration& cal, const DemosaicOptions& opt, Cube& out,
                Mask* saturated) {
  if (!raw.complete()) return bad_input("raw frame " + std::to_string(raw.sequence) + " is truncated");
  if (raw.width != cal.width || raw.height != cal.height)
    return bad_input("raw frame is " + std::to_string(raw.width) + "x" + std::to_string(raw.height) +
                     ", the calibration of " + cal.unit + " is for " + std::to_string(cal.width) + "x" +
                     std::to_string(cal.height));
  const MosaicLayout& L = cal.layout;
  const int C = cal.channels, bw = L.band_width(raw.width), bh = L.band_height(raw.height);
  Cube native(C, bw, bh);
  if (saturated != nullptr) {
    saturated->resize(bw, bh);
    std::fill(saturated->data(), saturated->data() + saturated->size(), std::uint8_t{1});  // 1 = usable
  }
  const float black = static_cast<float>(cal.black_level);
  const float range = static_cast<float>(cal.saturation - cal.black_level);
  for (int cy = 0; cy < L.macro_height; ++cy)
    for (int cx = 0; cx < L.macro_width; ++cx) {
      const int ch = L.cells[static_cast<std::size_t>(cy * L.macro_width + cx)];
      if (ch < 0) continue;
      for (int y = 0; y < bh; ++y) {
        const std::uint16_t* row = raw.pixels.data() + static_cast<std::size_t>(L.offset_y + y * L.macro_height + cy) *
                                                           static_cast<std::size_t>(raw.width);
        for (int x = 0; x < bw; ++x) {
          const std::uint16_t v = row[L.offset_x + x * L.macro_width + cx];
          float f = (static_cast<float>(v) - black) / range;
          if (!cal.dark.empty()) f -= cal.dark.at(ch, y, x);
          if (!cal.flat.empty()) f /= std::max(cal.flat.at(ch, y, x), 1e-3F);
          native.at(ch, y, x) = f;
          if (saturated != nullptr && static_cast<double>(v) >= cal.saturation) (*saturated)(y, x) = 0;
        }
      }
    }
  if (opt.crosstalk && static_cast<int>(cal.crosstalk.size()) == C * C) {
    std::vector<float> px(static_cast<std::size_t>(C));
    for (std::size_t p = 0; p < native.plane_size(); ++p) {
      for (int c = 0; c < C; ++c) px[static_cast<std::size_t>(c)] = native.band(c)[p];
      for (int r = 0; r < C; ++r) {
        double s = 0;
        for (int c = 0; c < C; ++c)
          s +=
              cal.crosstalk[static_cast<std::size_t>(r * C + c)] * static_cast<double>(px[static_cast<std::size_t>(c)]);
        native.band(r)[p] = static_cast<float>(s);
      }
    }
  }
  const int ow = opt.full_resolution ? raw.width : bw, oh = opt.full_resolution ? raw.height : bh;
  if (out.bands() != C || out.width() != ow || out.height() != oh) out = Cube(C, ow, oh);
  for (int k = 0; k < C; ++k) {
    const int ch = cal.wavelength_order[static_cast<std::size_t>(k)];
    out.band_info()[static_cast<std::size_t>(k)] = cal.bands[static_cast<std::size_t>(ch)];
    if (!opt.full_resolution) {
      std::copy(native.band(ch).begin(), native.band(ch).end(), out.band(k).begin());
    } else {
      // Bilinear from the band's sample positions (cell centres) to every sensor pixel.
      int cx = 0, cy = 0;
      for (int i = 0; i < L.macro_width * L.macro_height; ++i)
        if (L.cells[static_cast<std::size_t>(i)] == ch) {
          cx = i % L.macro_width;
          cy = i / L.macro_width;
        }
      for (int y = 0; y < oh; ++y) {
        const double sy = std::clamp((y - L.offset_y - cy) / static_cast<double>(L.macro_height), 0.0, bh - 1.0);
        const int y0 = std::min(static_cast<int>(sy), bh - 2 < 0 ? 0 : bh - 2);
        const double fy = bh > 1 ? sy - y0 : 0;
        for (int x = 0; x < ow; ++x) {
          const double sx = std::clamp((x - L.offset_x - cx) / static_cast<double>(L.macro_width), 0.0, bw - 1.0);
          const int x0 = std::min(static_cast<int>(sx), bw - 2 < 0 ? 0 : bw - 2);
          const double fx = bw > 1 ? sx - x0 : 0;
          const int x1 = std::min(x0 + 1, bw - 1), y1 = std::min(y0 + 1, bh - 1);
          const double a = static_cast<double>(native.at(ch, y0, x0)), b = static_cast<double>(native.at(ch, y0, x1));
          const double c2 = static_cast<double>(native.at(ch, y1, x0)), d = static_cast<double>(native.at(ch, y1, x1));
          const double v = (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c2 + fx * d);
          out.at(k, y, x) = static_cast<float>(v);
        }
      }
    }
  }
  return ok_status();
}

Status mosaic(const Cube& cube, const ToucanCalibration& cal, RawFrame& out) {
  const MosaicLayout& L = cal.layout;
  const int C = cal.channels, bw = L.band_width(cal.width), bh = L.band_height(cal.height);
  if (cube.bands() != C || cube.width() != bw || cube.height() != bh)
    return bad_input("mosaic: cube must be " + std::to_string(C) + " bands of " + std::to_string(bw) + "x" +
                     std::to_string(bh));
  // Undo the crosstalk correction: the sensor sees M^-1 * true.
  Eigen::MatrixXd inv = crosstalk_matrix(cal).inverse();
  out.width = cal.width;
  out.height = cal.height;
  out.bits = cal.bit_depth;
  out.pixels.assign(static_cast<std::size_t>(cal.width) * static_cast<std::size_t>(cal.height),
                    static_cast<std::uint16_t>(cal.black_level));
  const double range = cal.saturation - cal.black_level;
  std::vector<double> truth(static_cast<std::size_t>(C)), sensed(static_cast<std::size_t>(C));
  for (int y = 0; y < bh; ++y)
    for (int x = 0; x < bw; ++x) {
      for (int k = 0; k < C; ++k)
        truth[static_cast<std::size_t>(cal.wavelength_order[static_cast<std::size_t>(k)])] =
            static_cast<double>(cube.at(k, y, x));
      for (int r = 0; r < C; ++r) {
        double s = 0;
        for (int c = 0; c < C; ++c) s += inv(r, c) * truth[static_cast<std::size_t>(c)];
        sensed[static_cast<std::size_t>(r)] = s;
      }
      for (int cy = 0; cy < L.macro_height; ++cy)
        for (int cx = 0; cx < L.macro_width; ++cx) {
          const int ch = L.cells[static_cast<std::size_t>(cy * L.macro_width + cx)];
          if (ch < 0) continue;
          double f = sensed[static_cast<std::size_t>(ch)];
          if (!cal.flat.empty()) f *= static_cast<double>(cal.flat.at(ch, y, x));
          if (!cal.dark.empty()) f += static_cast<double>(cal.dark.at(ch, y, x));
          const double v = std::clamp(std::nearbyint(cal.black_level + f * range), 0.0, cal.saturation);
          out.pixels[static_cast<std::size_t>(L.offset_y + y * L.macro_height + cy) *
                         static_cast<std::size_t>(cal.width) +
                     static_cast<std::size_t>(L.offset_x + x * L.macro_width + cx)] = static_cast<std::uint16_t>(v);
        }
    }
  return ok_status();
}

const char* to_string(FrameVerdict v) {
  switch (v) {
    case FrameVerdict::kGood:
      return "good";
    case FrameVerdict::kTruncated:
      return "truncated";
    case FrameVerdict::kDuplicate:
      return "duplicate";
    case FrameVerdict::kStale:
      return "late";
    case FrameVerdict::kSaturated:
      return "saturated";
  }
  return "?";
}

FrameVerdict FrameHealth::check(const RawFrame& f, std::int64_t now_ns, int expected_width, int expected_height) {
  ++c_.frames;
  // Sequence first: a frame that arrived broken still arrived (it is not a drop).
  if (have_last_ && f.sequence == last_seq_) {
    ++c_.duplicated;
    return FrameVerdict::kDuplicate;
  }
  if (have_last_ && f.sequence > last_seq_ + 1) c_.dropped += f.sequence - last_seq_ - 1;
  have_last_ = true;
  last_seq_ = f.sequence;
  if (!f.complete() || f.width != expected_width || f.height != expected_height) {
    ++c_.truncated;
    return FrameVerdict::kTruncated;
  }
  if (now_ns - f.timestamp_ns > late_after_) {
    ++c_.late;
    return FrameVerdict::kStale;
  }
  ++c_.good;
  return FrameVerdict::kGood;
}

FrameVerdict FrameHealth::check_saturation(std::size_t saturated_pixels, std::size_t pixels) {
  if (pixels > 0 && static_cast<double>(saturated_pixels) > max_sat_ * static_cast<double>(pixels)) {
    ++c_.saturated;
    if (c_.good > 0) --c_.good;
    return FrameVerdict::kSaturated;
  }
  return FrameVerdict::kGood;
}

}  // namespace msvs
