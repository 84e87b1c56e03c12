// The look-at benchmark's perturbed condition (docs/bench-lookat.md), drawn from one seed so that a
// run repeats as one command (`msvs sim ... --perturb SEED`): the run's light differs from the
// reference's (exposure x0.5-x2 log-uniform, a colour temperature 4000-10000 K), one to three
// occluders that appear in the run and not in the reference (rectangles of 5-20 % of the view,
// fixed in the image, of another material's spectrum), a defocus blur of sigma 0-2 pixels, and the
// paper's noise N(0.05, 0.020) per band and frame. Pure: seeds and cubes in, cubes out.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "msvs/drivers/illumination.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/hal/cube.hpp"

namespace msvs {

struct Occluder {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // fractions of the image's width and height
  std::vector<float> reflectance;         // per band
  std::string material;
};

struct Perturbation {
  std::uint64_t seed = 0;
  Illumination light;  // the run's (the reference keeps its own)
  std::vector<Occluder> occluders;
  double blur_sigma_px = 0;
  NoiseSpec noise;
};

// Drawn from `seed` for a cube of these bands (an occluder's reflectance integrated over each band;
// bands without a known centre get the material's mean reflectance).
Perturbation draw_perturbation(std::uint64_t seed, const std::vector<BandInfo>& bands);
// "exposure 1.41, 6120 K, 2 occluders (17 % of the view), blur 0.8 px, noise 0.05/0.020".
std::string describe(const Perturbation& p);

// The occluders painted over a rendered cube (before the sensor's noise): each covers its rectangle
// with its material's reflectance under `gains` (per band; empty: 1).
void paint_occluders(Cube& cube, const std::vector<Occluder>& occ, const std::vector<float>& gains);
// A Gaussian defocus of every band (separable, clamped at the borders); sigma <= 0 leaves it.
void defocus(Cube& cube, double sigma_px, std::vector<float>& tmp);

}  // namespace msvs
