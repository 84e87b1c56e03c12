// The simulator's illumination: what light the scene's reflectance is seen under. The scene cubes
// hold band-integrated reflectance (msvs/drivers/scene.hpp); a camera sees reflectance times
// irradiance per band, so a change of light between the reference and the run changes every band by
// its own factor, and a cast shadow changes them differently again (only sky light reaches it).
//
//   direct light  Planck's law at `cct_k` (sun: 4000-6500 K from low to high sun), band-integrated
//                 over each band's Gaussian response;
//   sky light     Planck at `sky_cct_k` (a blue sky is 10000-20000 K), the fraction `sky_fraction`
//                 of the irradiance (overcast: all of it);
//   exposure      exposure time x gain, relative;
//   shadow        a soft-edged half-plane on the target (object metres): direct light removed, sky
//                 light kept, so shadows are dimmer and bluer; it moves when its spec changes;
//   vignetting    1 - k r^2 in the image (r = 1 at the corners), the lens' fall-off.
// Each illuminant is normalised so that the mean over the bands of its irradiance is 1 (exposure
// sets the level). The default is the equal-energy light of every earlier result (gains 1).
// Planck's law stands in for the CIE daylight series (no tables needed, within a few per cent per
// band over 400-900 nm for the colour temperatures used here).
#pragma once

#include <string>
#include <vector>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

struct Illumination {
  double cct_k = 0;  // 0: equal energy (no colour)
  double sky_cct_k = 15000;
  double sky_fraction = 0.2;
  double exposure = 1;
  // Shadow: pixels of the target with n . (X, Y) > offset_m are shaded; `softness_m` is the width of
  // the penumbra; `angle_deg` the direction of n in the target plane. coverage 0: no shadow.
  double shadow_coverage = 0;  // fraction of the target's width shaded (sets offset_m)
  double shadow_angle_deg = 0;
  double shadow_softness_m = 0.05;
  double vignetting = 0;

  [[nodiscard]] bool neutral() const { return cct_k == 0 && exposure == 1 && shadow_coverage == 0 && vignetting == 0; }
};

// "d65", "6500K", "cct=4000,exposure=0.5,shadow=0.3@30,vignetting=0.2", "overcast", "equal": the
// fields above by name (shadow=COVERAGE[@ANGLE_DEG], sky=K, sky_fraction=F, softness=M). Unknown
// keys and bad values are refused naming them.
Result<Illumination> parse_illumination(const std::string& spec);
std::string to_string(const Illumination& il);

// Per-band irradiance of the lit and the shaded parts (exposure included): value = reflectance x
// gain, for bands with known centre and FWHM (bands without: gain 1).
struct BandGains {
  std::vector<float> lit, shade;
};
BandGains band_gains(const Illumination& il, const std::vector<BandInfo>& bands);

// How much of the direct light the shadow removes at object point (X, Y) of a target `width_m` wide:
// 0 lit, 1 in the umbra, a smoothstep across the penumbra.
class ShadowField {
 public:
  ShadowField(const Illumination& il, double width_m);
  [[nodiscard]] float at(double X, double Y) const;

 private:
  bool on_;
  double nx_, ny_, edge_, soft_;
};

// The light applied to a cube seen face-on: band gains, the shadow and vignetting over the cube as
// the image (the cube spans `width_m` of object metres). `msvs scene --illum`, the evaluation's
// figure and the trainer's augmentation; the simulated camera applies the same model per ray.
void illuminate(Cube& cube, const Illumination& il, double width_m = 1.0);

// Planck spectral radiance at `nm` for temperature `k` (arbitrary units).
double planck(double nm, double k);

}  // namespace msvs
