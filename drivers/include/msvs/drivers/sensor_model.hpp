// A photon-counting sensor beside the paper's additive noise: each band collects electrons in
// proportion to its sensitivity, with shot noise (Poisson) and read noise (Gaussian), and the camera
// delivers the band calibrated back to reflectance units (its flat field). A band that collects fewer
// photons is noisier after calibration, so the bands' signal-to-noise ratios differ, which the
// paper's equal, independent noise per band never has.
//
// Per-band sensitivity = the silicon's quantum efficiency at the band centre x the band's width x
// the filter's peak transmission, normalised to 1 in the most sensitive band. The QE curve is the
// shape of a front-illuminated CMOS sensor (peak near 550 nm, a third of it at 850 nm: CMOSIS
// CMV4000 datasheet, Fig. "Quantum efficiency"); the filter transmission falls to half in the blue,
// where interference filters are least efficient. These are a model of the TOUCAN, not its
// calibration: for the TOUCAN's bands (430 ... 870 nm) it gives 0.45 0.71 0.97 1.00 0.82 0.73 0.63
// 0.52 0.35 0.25, i.e. the blue and near-infrared bands collect fewer photons.
#pragma once

#include <string>
#include <vector>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

class GaussianRng;  // msvs/drivers/sim_camera.hpp

struct SensorModel {
  // Electrons collected at reflectance 1, unit irradiance and exposure in the most sensitive band
  // (0: the sensor model is off). The default is a short outdoor exposure of small pixels, where read
  // noise matters in the weak bands.
  double electrons = 0;
  double read_noise_e = 10;  // RMS electrons per sample
  [[nodiscard]] bool enabled() const { return electrons > 0; }
};

// "none", "toucan" (electrons 400, read noise 10 e-), "toucan,electrons=1000,read=5": unknown keys
// and bad values are refused naming them.
Result<SensorModel> parse_sensor(const std::string& spec);
std::string to_string(const SensorModel& s);

// Relative sensitivity of each band (1 in the most sensitive; bands without a known centre: 1).
std::vector<double> band_sensitivity(const std::vector<BandInfo>& bands);

// Replaces every sample v (irradiance-weighted reflectance) by its calibrated sensor reading:
// n ~ Poisson(v e s_b) + N(0, read^2), clipped to [0, e s_b] (the well), then n / (e s_b), clipped to
// [0, 1]. Poisson is drawn exactly below 30 expected electrons (Knuth's product of uniforms) and as a
// Gaussian of equal variance above (the error of that approximation is below 1 % of the variance).
void add_sensor_noise(Cube& cube, const SensorModel& s, const std::vector<double>& sensitivity, GaussianRng& rng);

}  // namespace msvs
