#include "msvs/drivers/illumination.hpp"
#include "spec_number.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace msvs {

namespace {

using detail::spec_number;

// Band irradiance of a Planck source: int P(l) g_b(l) dl / int g_b(l) dl, g_b the band's Gaussian.
double band_planck(double k, double centre, double fwhm) {
  const double s = fwhm / (2 * std::sqrt(2 * std::log(2.0)));
  double num = 0, den = 0;
  for (double l = centre - 4 * s; l <= centre + 4 * s; l += 1.0) {
    const double g = std::exp(-0.5 * (l - centre) * (l - centre) / (s * s));
    num += planck(l, k) * g;
    den += g;
  }
  return num / den;
}

// Per-band irradiance of a source normalised to a band mean of 1 (0 K: equal energy).
std::vector<double> normalised(double k, const std::vector<BandInfo>& bands) {
  std::vector<double> e(bands.size(), 1.0);
  if (k <= 0) return e;
  double mean = 0;
  int n = 0;
  for (std::size_t b = 0; b < bands.size(); ++b)
    if (bands[b].has_wavelength() && bands[b].has_fwhm()) {
      e[b] = band_planck(k, bands[b].wavelength_nm, bands[b].fwhm_nm);
      mean += e[b];
      ++n;
    }
  if (n == 0) return e;
  mean /= n;
  for (std::size_t b = 0; b < bands.size(); ++b)
    if (bands[b].has_wavelength() && bands[b].has_fwhm()) e[b] /= mean;
  return e;
}

}  // namespace

double planck(double nm, double k) {
  const double l = nm * 1e-9;
  constexpr double c2 = 1.438776877e-2;  // second radiation constant h c / k_B (m K), CODATA 2018
  return 1.0 / (l * l * l * l * l * (std::exp(c2 / (l * k)) - 1.0));
}

Result<Illumination> parse_illumination(const std::string& spec) {
  Illumination il;
  std::stringstream ss(spec);
  std::string item;
  auto bad = [&](const std::string& why) { return bad_input("illumination '" + spec + "': " + why); };
  while (std::getline(ss, item, ',')) {
    if (item.empty()) continue;
    const auto eq = item.find('=');
    const std::string key = item.substr(0, eq), val = eq == std::string::npos ? "" : item.substr(eq + 1);
    double x = 0;
    if (eq == std::string::npos) {
      if (key == "equal") {
        il.cct_k = 0;
      } else if (key == "d65") {
        il.cct_k = 6500;
      } else if (key == "overcast") {  // all light from the sky, no direct beam
        il.cct_k = 6500;
        il.sky_cct_k = 6500;
        il.sky_fraction = 1.0;
      } else if (key.size() > 1 && (key.back() == 'K' || key.back() == 'k') &&
                 spec_number(key.substr(0, key.size() - 1), x)) {
        il.cct_k = x;
      } else {
        return bad("unknown item '" + key + "' (equal, d65, overcast, NNNNK, or key=value)");
      }
      continue;
    }
    if (key == "shadow") {
      const auto at = val.find('@');
      double c = 0, a = 0;
      if (!spec_number(val.substr(0, at), c) || (at != std::string::npos && !spec_number(val.substr(at + 1), a)))
        return bad("shadow=COVERAGE[@ANGLE_DEG] expected, got '" + val + "'");
      il.shadow_coverage = c;
      il.shadow_angle_deg = a;
      continue;
    }
    if (!spec_number(val, x)) return bad(key + ": '" + val + "' is not a number");
    if (key == "cct") {
      il.cct_k = x;
    } else if (key == "sky") {
      il.sky_cct_k = x;
    } else if (key == "sky_fraction") {
      il.sky_fraction = x;
    } else if (key == "exposure") {
      il.exposure = x;
    } else if (key == "softness") {
      il.shadow_softness_m = x;
    } else if (key == "vignetting") {
      il.vignetting = x;
    } else {
      return bad("unknown key '" + key + "' (cct, sky, sky_fraction, exposure, shadow, softness, vignetting)");
    }
  }
  if (il.cct_k != 0 && (il.cct_k < 1000 || il.cct_k > 40000)) return bad("cct must be 1000..40000 K");
  if (il.sky_cct_k < 1000 || il.sky_cct_k > 40000) return bad("sky must be 1000..40000 K");
  if (!(il.sky_fraction >= 0 && il.sky_fraction <= 1)) return bad("sky_fraction must be 0..1");
  if (!(il.exposure > 0 && il.exposure <= 16)) return bad("exposure must be in (0, 16]");
  if (!(il.shadow_coverage >= 0 && il.shadow_coverage <= 1)) return bad("shadow coverage must be 0..1");
  if (!(il.shadow_softness_m > 0)) return bad("softness must be > 0");
  if (!(il.vignetting >= 0 && il.vignetting < 1)) return bad("vignetting must be in [0, 1)");
  return il;
}

std::string to_string(const Illumination& il) {
  char b[200];
  std::snprintf(b, sizeof b, "cct=%.0f,sky=%.0f,sky_fraction=%.2f,exposure=%.3g,shadow=%.2f@%.0f,vignetting=%.2f",
                il.cct_k, il.sky_cct_k, il.sky_fraction, il.exposure, il.shadow_coverage, il.shadow_angle_deg,
                il.vignetting);
  return b;
}

BandGains band_gains(const Illumination& il, const std::vector<BandInfo>& bands) {
  BandGains g;
  if (il.cct_k <= 0) {  // equal energy: direct and sky alike
    g.lit.assign(bands.size(), static_cast<float>(il.exposure));
    g.shade.assign(bands.size(), static_cast<float>(il.exposure * il.sky_fraction));
    return g;
  }
  const std::vector<double> sun = normalised(il.cct_k, bands), sky = normalised(il.sky_cct_k, bands);
  for (std::size_t b = 0; b < bands.size(); ++b) {
    const double shade = il.sky_fraction * sky[b];
    g.lit.push_back(static_cast<float>(il.exposure * ((1 - il.sky_fraction) * sun[b] + shade)));
    g.shade.push_back(static_cast<float>(il.exposure * shade));
  }
  return g;
}

ShadowField::ShadowField(const Illumination& il, double width_m)
    : on_(il.shadow_coverage > 0),
      nx_(std::cos(il.shadow_angle_deg * std::acos(-1.0) / 180.0)),
      ny_(std::sin(il.shadow_angle_deg * std::acos(-1.0) / 180.0)),
      edge_((0.5 - il.shadow_coverage) * width_m),
      soft_(il.shadow_softness_m) {}

float ShadowField::at(double X, double Y) const {
  if (!on_) return 0.0F;
  const double d = (nx_ * X + ny_ * Y - edge_) / soft_;  // signed distance in penumbra widths
  const double t = std::clamp(d + 0.5, 0.0, 1.0);
  return static_cast<float>(t * t * (3 - 2 * t));  // smoothstep across the penumbra
}

void illuminate(Cube& cube, const Illumination& il, double width_m) {
  if (il.neutral()) return;
  const BandGains g = band_gains(il, cube.band_info());
  const int W = cube.width(), H = cube.height();
  const double height_m = width_m * H / W;
  const double cu = 0.5 * W, cv = 0.5 * H, r2max = cu * cu + cv * cv;
  const ShadowField shadow(il, width_m);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double X = (x + 0.5) / W * width_m - width_m / 2, Y = (y + 0.5) / H * height_m - height_m / 2;
      const float s = shadow.at(X, Y);
      const double du = x + 0.5 - cu, dv = y + 0.5 - cv;
      const auto vig = static_cast<float>(1.0 - il.vignetting * (du * du + dv * dv) / r2max);
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x);
      for (int c = 0; c < cube.bands(); ++c) {
        const auto b = static_cast<std::size_t>(c);
        cube.band(c)[i] *= vig * (g.lit[b] - s * (g.lit[b] - g.shade[b]));
      }
    }
}

}  // namespace msvs
