// Deterministic synthetic TOUCAN-like scenes: material reflectance spectra integrated over the
// TOUCAN's Gaussian band responses, laid out procedurally per scene family. A data source, so it
// lives in drivers/ next to the file formats.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "msvs/hal/cube.hpp"
#include "msvs/hal/status.hpp"

namespace msvs {

// TOUCAN nominal band table (SILIOS' TOUCAN documentation; docs/camera.md, unit "Toucan-T4"): centres and FWHMs in nm.
inline constexpr std::array<double, 10> kToucanCentresNm = {430, 470, 520, 570, 620, 670, 720, 770, 820, 870};
inline constexpr std::array<double, 10> kToucanFwhmNm = {55, 50, 45, 40, 35, 35, 35, 35, 30, 30};
std::vector<BandInfo> toucan_bands();

// Scene families matching the paper's settings.
inline constexpr std::array<std::string_view, 4> kSceneFamilies = {"vehicle", "forest", "rocks", "field"};

// Materials with two end-members each (A, B); a pixel mixes them with a spatial parameter t.
enum class Material : int {
  kVegetation,  // A healthy leaf (red edge, NIR plateau), B senescent
  kBark,        // A dark bark, B pale bark
  kDryGrass,    // A straw, B greener dry grass
  kSoil,        // A dry, B wet
  kRock,        // A granite, B basalt
  kAsphalt,     // A fresh, B worn
  kCarPaint,    // A red, B blue
  kGlass,       // A clear (dark), B reflecting
  kSky,         // A clear blue sky (radiance-like), B haze
  kCount
};

// Reflectance (0..1) of a material end-member at a wavelength in nm.
double reflectance(Material m, int endmember, double nm);
// Band-integrated value: int R(l) g_b(l) dl / int g_b(l) dl with a Gaussian response g_b.
double band_integrate(Material m, int endmember, double centre_nm, double fwhm_nm);

struct SceneSpec {
  std::string family = "vehicle";
  std::uint64_t seed = 1;
  int size = 512;
  // The texture covers `extent` times the scene's unit square, centred on it (the same scene in the
  // middle, its fields continued around): a larger plane at the same texel density needs
  // size x extent pixels.
  double extent = 1;
};

Result<Cube> generate_scene(const SceneSpec& spec);
Result<Cube> generate_scene(const SceneSpec& spec, const std::vector<BandInfo>& bands);

// The fixed default scene used by msvs when no file is given.
SceneSpec default_scene();

// The 30-scene set (20 train / 5 validation / 5 test, no scene shared): families round-robin, seeds
// distinct per scene.
struct DatasetSplit {
  std::vector<SceneSpec> train, validation, test;
};
DatasetSplit dataset_split(int size = 512);

}  // namespace msvs
