#include "commands.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>

#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/image_io.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs_version.hpp"

namespace msvs {
namespace {

using nlohmann::json;

int fail(const Error& e) {
  std::cerr << "msvs: error: " << e.message << "\n";
  return exit_code(e);
}

std::string build_string() {
  std::string s = std::string("msvs ") + MSVS_VERSION + " (" + MSVS_GIT_REV + ") arch=" + MSVS_ARCH;
#ifdef MSVS_STATIC_BUILD
  s += " static=yes";
#else
  s += " static=no";
#endif
#if defined(__AVX512F__)
  s += " simd=avx512";
#elif defined(__AVX2__)
  s += " simd=avx2";
#elif defined(__aarch64__)
  s += " simd=neon";
#elif defined(__SSE2__)
  s += " simd=sse2";
#else
  s += " simd=scalar";
#endif
  return s;
}

struct BandStats {
  double min, mean, max;
};
BandStats band_stats(const Cube& c, int b) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  double sum = 0;
  for (const float v : c.band(b)) {
    lo = std::min(lo, static_cast<double>(v));
    hi = std::max(hi, static_cast<double>(v));
    sum += static_cast<double>(v);
  }
  return {lo, sum / static_cast<double>(c.plane_size()), hi};
}

json nan_to_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

int cmd_info(const std::string& file, bool as_json) {
  auto cube = read_cube(file);
  if (!cube) return fail(cube.error());
  const Cube& c = cube.value();
  if (as_json) {
    json j;
    j["file"] = file;
    j["bands"] = c.bands();
    j["width"] = c.width();
    j["height"] = c.height();
    j["sample_type"] = to_string(c.sample_type);
    j["band_stats"] = json::array();
    for (int b = 0; b < c.bands(); ++b) {
      const auto s = band_stats(c, b);
      const auto& bi = c.band_info()[static_cast<std::size_t>(b)];
      j["band_stats"].push_back({{"band", b},
                                 {"wavelength_nm", nan_to_null(bi.wavelength_nm)},
                                 {"fwhm_nm", nan_to_null(bi.fwhm_nm)},
                                 {"min", s.min},
                                 {"mean", s.mean},
                                 {"max", s.max}});
    }
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("%s: %d bands, %d x %d (width x height), %s\n", file.c_str(), c.bands(), c.width(), c.height(),
              to_string(c.sample_type));
  std::printf("%5s %10s %8s %10s %10s %10s\n", "band", "centre_nm", "fwhm_nm", "min", "mean", "max");
  for (int b = 0; b < c.bands(); ++b) {
    const auto s = band_stats(c, b);
    const auto& bi = c.band_info()[static_cast<std::size_t>(b)];
    std::printf("%5d %10.1f %8.1f %10.6f %10.6f %10.6f\n", b, bi.wavelength_nm, bi.fwhm_nm, s.min, s.mean, s.max);
  }
  return 0;
}

struct SceneOpts {
  std::string name = "vehicle";
  std::uint64_t seed = 1;
  int size = 512;
  std::string out;
  std::string preview;
  std::string preview_mode = "natural";
};

int cmd_scene(const SceneOpts& o) {
  auto cube = generate_scene({o.name, o.seed, o.size});
  if (!cube) return fail(cube.error());
  if (!o.out.empty()) {
    if (auto st = write_cube(o.out, cube.value()); !st) return fail(st.error());
    std::printf("wrote %s: scene %s seed %llu, %d bands, %dx%d\n", o.out.c_str(), o.name.c_str(),
                static_cast<unsigned long long>(o.seed), cube->bands(), cube->width(), cube->height());
  }
  if (!o.preview.empty()) {
    const PreviewMode mode = o.preview_mode == "cir" ? PreviewMode::kColourInfrared : PreviewMode::kNatural;
    if (auto st = write_preview_png(o.preview, cube.value(), mode); !st) return fail(st.error());
    std::printf("wrote %s (%s preview)\n", o.preview.c_str(), o.preview_mode.c_str());
  }
  return 0;
}

}  // namespace

int run_cli(int argc, char** argv, const CliExtensions& ext) {
  CLI::App app{"msvs: multispectral visual servoing controller", ext.program};
  app.require_subcommand(0, 1);
  app.set_version_flag("--version", build_string());

  std::string info_file;
  bool info_json = false;
  auto* info = app.add_subcommand("info", "Print bands, size, sample type and per-band statistics of a cube file");
  info->add_option("file", info_file, "TIFF (.tif) or ENVI (.hdr/.img) cube")->required();
  info->add_flag("--json", info_json, "Print JSON");

  SceneOpts so;
  auto* scene = app.add_subcommand("scene", "Write a synthetic TOUCAN-like 10-band cube");
  scene->add_option("--name", so.name, "Scene family: vehicle, forest, rocks, field")
      ->check(CLI::IsMember({"vehicle", "forest", "rocks", "field"}));
  scene->add_option("--seed", so.seed, "Seed (any seed gives a new scene)");
  scene->add_option("--size", so.size, "Side in pixels")->check(CLI::Range(16, 4096));
  scene->add_option("--out", so.out, "Output cube (.tif or .hdr/.img)");
  scene->add_option("--preview", so.preview, "False-colour PNG preview");
  scene->add_option("--preview-mode", so.preview_mode, "natural (620/520/470 nm) or cir (820/660/560 nm)")
      ->check(CLI::IsMember({"natural", "cir"}));

  if (ext.add_commands) ext.add_commands(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  if (*info) return cmd_info(info_file, info_json);
  if (*scene) {
    if (so.out.empty() && so.preview.empty()) {
      std::cerr << "msvs scene: give --out FILE and/or --preview FILE.png\n";
      return 2;
    }
    return cmd_scene(so);
  }
  std::cout << app.help();
  return 0;
}

}  // namespace msvs
