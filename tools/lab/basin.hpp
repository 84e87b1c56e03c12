// `msvs-lab basin --out DIR`: the photometric law's basin of convergence on a grid of start
// displacements (translation x rotation magnitudes, seeded random directions, DVS alone from the
// first iteration). It is what the hand-over from TRACK to DVS (control/servo_phases.hpp) is set
// from; DIR/basin.json holds every run, DIR/basin.md the success-rate tables.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace msvs::lab {

struct BasinOptions {
  std::string out = "basin";
  std::vector<std::string> scenes = {"vehicle", "forest", "visp"};  // families on the default scenario, or visp
  int size = 128;       // image size of the default scenario (visp keeps its 320 x 240)
  int per_cell = 6;     // random directions per (translation, rotation) cell
  int max_iters = 300;  // per run
  std::uint64_t seed = 1;
  int threads = 2;
  std::vector<double> t_cm = {1, 2, 5, 10, 15, 20};
  std::vector<double> r_deg = {1, 2, 5, 10, 15, 20};
};

int run_basin(const BasinOptions& o);

}  // namespace msvs::lab
