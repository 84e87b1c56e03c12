// SILIOS TOUCAN pipeline: raw mosaic -> calibrated 10-band cube, its inverse (synthetic mosaic, for
// tests and the simulated camera), the unit calibration file, and frame health.
//
// Facts (SILIOS' TOUCAN documentation; docs/camera.md): 10 bands 430-870 nm whose centres differ per unit by up to 12
// nm, a per-unit 10x10 crosstalk matrix stored row by row, sensor channel order not necessarily the wavelength order,
// 16-bit (or 8-bit) raw words, the vendor driver resets rate and gain on connect. NOT known publicly: the sensor size,
// the macro-pixel layout, the bit depth. So every one of those comes from the calibration file, never from a constant
// here.
//
// Calibration file (TOML, format 1; see docs in README "Camera"):
//   format = 1
//   unit = "CMS22050258"
//   [sensor]      width, height, bit_depth, black_level, saturation
//   [mosaic]      macro_width, macro_height, offset_x, offset_y,
//                 cells = [...]   band (sensor channel) of each macro-pixel cell, row-major, -1 unused
//   [bands]       centre_nm = [...], fwhm_nm = [...]     (per sensor channel)
//   [correction]  crosstalk = [C*C values, row-major] (optional, identity when absent),
//                 dark = "file", flat = "file" (optional cube files of C bands at native band size)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "msvs/hal/camera.hpp"
#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct MosaicLayout {
  int macro_width = 4, macro_height = 4;
  int offset_x = 0, offset_y = 0;
  std::vector<int> cells;  // macro_width * macro_height entries: sensor channel or -1
  // Per-band image size for a sensor of w x h.
  [[nodiscard]] int band_width(int w) const { return (w - offset_x) / macro_width; }
  [[nodiscard]] int band_height(int h) const { return (h - offset_y) / macro_height; }
};

struct ToucanCalibration {
  std::string unit;
  int width = 2048, height = 2048, bit_depth = 12;
  double black_level = 0, saturation = 4095;
  MosaicLayout layout;
  int channels = 10;
  std::vector<BandInfo> bands;        // per sensor channel
  std::vector<double> crosstalk;      // channels^2, row-major; empty = identity
  Cube dark, flat;                    // optional, native band size, sensor channel order
  std::vector<int> wavelength_order;  // output band k = sensor channel wavelength_order[k]
};

// Parses and validates the calibration text; `origin` (the file name) names errors; `base_dir`
// resolves dark/flat file names.
Result<ToucanCalibration> parse_toucan_calibration(const std::string& text, const std::string& origin,
                                                   const std::string& base_dir = ".");
Result<ToucanCalibration> load_toucan_calibration(const std::string& path);
// The calibration as text of the same format (parse_toucan_calibration reads it back); dark and flat
// are files and are not written (their names are not kept).
std::string format_toucan_calibration(const ToucanCalibration& cal);
// A plausible calibration for simulation: the nominal T4 band table, a 4x4 macro-pixel with 10 used
// cells, a mild crosstalk matrix (clearly marked as made up in the unit name).
ToucanCalibration simulated_toucan_calibration(int band_size = 512, int bit_depth = 12);

struct DemosaicOptions {
  bool full_resolution = false;  // bilinear interpolation of each band to the sensor's size
  bool crosstalk = true;
};

// Raw mosaic -> cube in wavelength order, normalised to [0,1] (dark, flat, crosstalk applied);
// `saturated` marks pixels where any band's raw sample reached the saturation level.
Status demosaic(const RawFrame& raw, const ToucanCalibration& cal, const DemosaicOptions& opt, Cube& out,
                Mask* saturated = nullptr);
// The inverse for a cube in wavelength order at native band size: undoes flat, dark, crosstalk and
// normalisation and quantises to the sensor's bit depth.
Status mosaic(const Cube& cube, const ToucanCalibration& cal, RawFrame& out);

// Frame health: every frame is checked before it may reach the control law.
enum class FrameVerdict { kGood, kTruncated, kDuplicate, kStale, kSaturated };
const char* to_string(FrameVerdict v);
struct FrameHealthCounters {
  std::uint64_t frames = 0, good = 0, dropped = 0, duplicated = 0, truncated = 0, late = 0, saturated = 0,
                reconnects = 0;
  std::uint64_t exposure = 0;  // held back while a new exposure settles (auto-exposure)
};
class FrameHealth {
 public:
  // late_after_ns: a frame older than this at check time is late (not fresh); max_saturated: the
  // fraction of saturated pixels above which a frame is refused.
  FrameHealth(std::int64_t late_after_ns, double max_saturated) : late_after_(late_after_ns), max_sat_(max_saturated) {}
  FrameVerdict check(const RawFrame& f, std::int64_t now_ns, int expected_width, int expected_height);
  FrameVerdict check_saturation(std::size_t saturated_pixels, std::size_t pixels);
  void count_reconnect() { ++c_.reconnects; }
  // A good frame held back because the exposure changes (the auto-exposure's).
  void count_exposure_hold() {
    ++c_.exposure;
    if (c_.good > 0) --c_.good;
  }
  [[nodiscard]] const FrameHealthCounters& counters() const { return c_; }

 private:
  std::int64_t late_after_;
  double max_sat_;
  bool have_last_ = false;
  std::uint64_t last_seq_ = 0;
  FrameHealthCounters c_{};
};

}  // namespace msvs
