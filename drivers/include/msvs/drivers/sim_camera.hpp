// Simulated camera over a textured plane: a pinhole camera with a full SE(3) pose looking at a
// planar target that carries a cube (every band). Rendering goes through the plane-to-image
// homography with bilinear interpolation; pixels that see outside the plane are invalid. Per-band
// Gaussian noise is added to every frame (seeded). The camera integrates a commanded 6-DoF twist
// over the sample time with the exponential map.
#pragma once

#include <cstdint>
#include <vector>

#include "msvs/drivers/illumination.hpp"
#include "msvs/drivers/sensor_model.hpp"
#include "msvs/hal/camera_model.hpp"
#include "msvs/hal/cube.hpp"
#include "msvs/hal/image.hpp"
#include "msvs/hal/pose.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

// The plane Z = 0 of the object frame; the texture's pixel (0,0) corner is at (-w/2, -h/2) and its
// x (columns) and y (rows) axes are the object's X and Y (as ViSP's vpImageSimulator quad).
struct PlanarTarget {
  Cube texture;
  double width_m = 1.0;
  double height_m = 1.0;
};

struct NoiseSpec {
  double mean = 0.0;
  double variance = 0.0;
  std::uint64_t seed = 1;
  [[nodiscard]] bool enabled() const { return mean != 0.0 || variance > 0.0; }
};

// Deterministic Gaussian source (xoshiro256** + Box-Muller), identical on every platform.
class GaussianRng {
 public:
  explicit GaussianRng(std::uint64_t seed);
  double uniform();
  double normal();

 private:
  std::uint64_t s_[4]{};
  double spare_ = 0;
  bool has_spare_ = false;
};

// Adds N(mean, variance) independently to every sample, then clips to [0, 1] (the simulator's and
// the tools' one noise model; the RNG's state carries over between calls).
void add_noise(Cube& cube, double mean, double variance, GaussianRng& rng);

class SimCamera {
 public:
  SimCamera(const Intrinsics& cam, const PlanarTarget* target);

  void set_pose(const Pose& cMo) { cMo_ = cMo; }
  [[nodiscard]] const Pose& pose() const { return cMo_; }
  [[nodiscard]] const Intrinsics& intrinsics() const { return cam_; }
  void set_noise(const NoiseSpec& n);
  // The light the target is seen under (default: equal energy, the scene's reflectance as is).
  void set_illumination(const Illumination& il);
  [[nodiscard]] const Illumination& illumination() const { return illum_; }
  // The photon-counting sensor (msvs/drivers/sensor_model.hpp), applied before the additive noise;
  // it draws from the noise's seeded source.
  void set_sensor(const SensorModel& s) { sensor_ = s; }
  // Quantise every sample to `bits` (0 = keep float), as an N-bit camera delivers it.
  void set_bit_depth(int bits) { bits_ = bits; }
  // n x n bilinear samples per pixel, averaged: the pixel integrates light over its area as a real
  // sensor does (n = 1: point sampling, as ViSP's vpImageSimulator).
  void set_supersampling(int n) { ss_ = n < 1 ? 1 : n; }

  // Render every band at the current pose into `out` (sized once, reused) and the validity mask.
  void render(Cube& out, Mask& valid);
  // Move with the camera-frame twist (v in m/s, w in rad/s) for dt seconds.
  void apply_velocity(const Vec6& twist, double dt);

 private:
  Intrinsics cam_;
  const PlanarTarget* target_;
  Pose cMo_ = Pose::Identity();
  NoiseSpec noise_{};
  Illumination illum_{};
  BandGains gains_;
  SensorModel sensor_{};
  std::vector<double> sensitivity_;
  GaussianRng rng_{1};
  int bits_ = 0;
  int ss_ = 1;
};

}  // namespace msvs
