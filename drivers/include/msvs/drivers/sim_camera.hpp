// Simulated camera over a textured plane: a pinhole camera with a full SE(3) pose looking at a
// planar target that carries a cube (every band). Rendering goes through the plane-to-image
// homography with bilinear interpolation. Beyond the target's edge the camera sees what a real
// camera would: the wall the target hangs on (a grey plaster texture in the same plane) or a dark
// background, never a mask: the controller gets no hint of where the target ends. Every pixel is
// valid unless saturated in every band (a blown-out pixel carries nothing). Per-band Gaussian noise
// is added to every frame (seeded). The camera integrates a commanded 6-DoF twist over the sample
// time with the exponential map.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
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

// What surrounds the target: the wall it hangs on (the plane Z = 0 beyond the target, a grey
// plaster texture of 1 and 3 cm grain, the same reflectance in every band), or darkness (a black
// surround, reflectance 0.02); rays that meet no plane in front of the camera see darkness.
enum class Background : std::uint8_t { kWall, kDark };
// "wall" | "dark"; false for any other name.
bool parse_background(const std::string& name, Background& out);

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
  void set_background(Background b) { background_ = b; }
  // What happens to the light between the scene and the sensor, applied to every render before the
  // sensor's noise (an occluder in the view, a defocus: drivers/perturbation.hpp); empty: nothing.
  void set_optics(std::function<void(Cube&)> f) { optics_ = std::move(f); }
  [[nodiscard]] Background background() const { return background_; }

  // Render every band at the current pose into `out` (sized once, reused) and the validity mask
  // (from the image alone: 0 where every band is saturated).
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
  Background background_ = Background::kWall;
  std::function<void(Cube&)> optics_;
};

// The wall's reflectance at (X, Y) on the plane Z = 0 (object metres): deterministic value noise.
float wall_reflectance(double X, double Y);

}  // namespace msvs
