#include "msvs/drivers/sensor_model.hpp"

#include "msvs/drivers/sim_camera.hpp"
#include "spec_number.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <utility>

namespace msvs {

namespace {

using detail::spec_number;

// Piecewise-linear curves over wavelength (nm).
double interpolate(const std::array<std::pair<double, double>, 11>& curve, double nm) {
  if (nm <= curve.front().first) return curve.front().second;
  for (std::size_t k = 1; k < curve.size(); ++k)
    if (nm <= curve[k].first) {
      const auto [x0, y0] = curve[k - 1];
      const auto [x1, y1] = curve[k];
      return y0 + (y1 - y0) * (nm - x0) / (x1 - x0);
    }
  return curve.back().second;
}

// Quantum efficiency of a front-illuminated CMOS sensor (the shape of the CMOSIS CMV4000's curve).
constexpr std::array<std::pair<double, double>, 11> kQe = {{{400, 0.30},
                                                            {450, 0.42},
                                                            {500, 0.53},
                                                            {550, 0.58},
                                                            {600, 0.56},
                                                            {650, 0.50},
                                                            {700, 0.44},
                                                            {750, 0.37},
                                                            {800, 0.30},
                                                            {850, 0.22},
                                                            {900, 0.15}}};
// Peak transmission of the band filters, relative: half in the blue, full from 550 nm.
constexpr std::array<std::pair<double, double>, 11> kFilter = {{{400, 0.40},
                                                                {430, 0.50},
                                                                {470, 0.70},
                                                                {520, 0.90},
                                                                {550, 1.00},
                                                                {600, 1.00},
                                                                {700, 1.00},
                                                                {750, 1.00},
                                                                {800, 1.00},
                                                                {850, 1.00},
                                                                {900, 1.00}}};

}  // namespace

Result<SensorModel> parse_sensor(const std::string& spec) {
  auto bad = [&](const std::string& what) { return Error{ErrorKind::kBadInput, "sensor '" + spec + "': " + what}; };
  SensorModel s;
  if (spec.empty() || spec == "none") return s;
  std::stringstream ss(spec);
  std::string item;
  bool named = false;
  while (std::getline(ss, item, ',')) {
    const auto eq = item.find('=');
    if (eq == std::string::npos) {
      if (item != "toucan") return bad("unknown item '" + item + "' (none, toucan, or key=value)");
      named = true;
      continue;
    }
    const std::string key = item.substr(0, eq), val = item.substr(eq + 1);
    double x = 0;
    if (!spec_number(val, x)) return bad(key + ": '" + val + "' is not a number");
    if (key == "electrons") {
      s.electrons = x;
    } else if (key == "read") {
      s.read_noise_e = x;
    } else {
      return bad("unknown key '" + key + "' (electrons, read)");
    }
  }
  if (named && s.electrons == 0) s.electrons = 400;
  if (!(s.electrons >= 1 && s.electrons <= 1e6)) return bad("electrons must be in [1, 1e6]");
  if (!(s.read_noise_e >= 0 && s.read_noise_e <= 1000)) return bad("read must be in [0, 1000]");
  return s;
}

std::string to_string(const SensorModel& s) {
  if (!s.enabled()) return "none";
  char b[80];
  std::snprintf(b, sizeof b, "toucan,electrons=%.0f,read=%.3g", s.electrons, s.read_noise_e);
  return b;
}

std::vector<double> band_sensitivity(const std::vector<BandInfo>& bands) {
  std::vector<double> s(bands.size(), 1.0);
  double mx = 0;
  for (std::size_t b = 0; b < bands.size(); ++b)
    if (bands[b].has_wavelength()) {
      const double width = bands[b].has_fwhm() ? bands[b].fwhm_nm : 1.0;
      s[b] = interpolate(kQe, bands[b].wavelength_nm) * interpolate(kFilter, bands[b].wavelength_nm) * width;
      mx = std::max(mx, s[b]);
    }
  if (mx > 0)
    for (std::size_t b = 0; b < bands.size(); ++b)
      if (bands[b].has_wavelength()) s[b] /= mx;
  return s;
}

void add_sensor_noise(Cube& cube, const SensorModel& s, const std::vector<double>& sensitivity, GaussianRng& rng) {
  if (!s.enabled()) return;
  for (int c = 0; c < cube.bands(); ++c) {
    const double sb = static_cast<std::size_t>(c) < sensitivity.size() ? sensitivity[static_cast<std::size_t>(c)] : 1.0;
    const double full = s.electrons * sb;  // electrons at reflectance 1: the calibration's scale
    for (float& v : cube.band(c)) {
      const double mean = std::max(0.0, static_cast<double>(v)) * full;
      double n = 0;
      if (mean < 30) {  // Knuth: the number of uniforms whose product stays above exp(-mean)
        const double limit = std::exp(-mean);
        double p = rng.uniform();
        while (p > limit) {
          n += 1;
          p *= rng.uniform();
        }
      } else {
        n = mean + std::sqrt(mean) * rng.normal();
      }
      n += s.read_noise_e * rng.normal();
      n = std::clamp(n, 0.0, full);
      v = std::clamp(static_cast<float>(n / full), 0.0F, 1.0F);
    }
  }
}

}  // namespace msvs
