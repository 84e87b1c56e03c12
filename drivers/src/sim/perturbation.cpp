#include "msvs/drivers/perturbation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "msvs/drivers/scene.hpp"

namespace msvs {

namespace {
struct MaterialPick {
  Material m;
  int endmember;
  const char* name;
};
// Materials that none of the scene families is made of: a painted panel, a sheet of glass, a bag.
constexpr MaterialPick kOccluders[] = {{Material::kCarPaint, 0, "red paint"},
                                       {Material::kCarPaint, 1, "blue paint"},
                                       {Material::kGlass, 1, "reflecting glass"},
                                       {Material::kAsphalt, 0, "fresh asphalt"}};
}  // namespace

Perturbation draw_perturbation(std::uint64_t seed, const std::vector<BandInfo>& bands) {
  Perturbation p;
  p.seed = seed;
  GaussianRng g(seed * 0x9E3779B97F4A7C15ULL + 0x5DEECE66DULL);
  p.light.exposure = std::exp2(2 * g.uniform() - 1);
  p.light.cct_k = 4000 + 6000 * g.uniform();
  const int n = 1 + std::min(2, static_cast<int>(3 * g.uniform()));
  for (int k = 0; k < n; ++k) {
    Occluder o;
    const double area = 0.05 + 0.15 * g.uniform();
    const double aspect = std::exp((2 * g.uniform() - 1) * std::log(2.0));
    const double w = std::min(1.0, std::sqrt(area * aspect)), h = std::min(1.0, area / w);
    o.x0 = (1 - w) * g.uniform();
    o.y0 = (1 - h) * g.uniform();
    o.x1 = o.x0 + w;
    o.y1 = o.y0 + h;
    const MaterialPick& mp = kOccluders[std::min<std::size_t>(
        std::size(kOccluders) - 1, static_cast<std::size_t>(std::size(kOccluders) * g.uniform()))];
    o.material = mp.name;
    double mean = 0;
    for (int nm = 430; nm <= 870; nm += 10) mean += reflectance(mp.m, mp.endmember, nm) / 45.0;
    for (const BandInfo& b : bands)
      o.reflectance.push_back(static_cast<float>(
          b.has_wavelength() && b.has_fwhm() ? band_integrate(mp.m, mp.endmember, b.wavelength_nm, b.fwhm_nm) : mean));
    p.occluders.push_back(std::move(o));
  }
  p.blur_sigma_px = 2 * g.uniform();
  p.noise = NoiseSpec{0.05, 0.02, seed};
  return p;
}

std::string describe(const Perturbation& p) {
  double cover = 0;
  for (const Occluder& o : p.occluders) cover += (o.x1 - o.x0) * (o.y1 - o.y0);
  char b[200];
  std::snprintf(b, sizeof b,
                "exposure %.2f, %.0f K, %zu occluder%s (%.0f %% of the view), blur %.2f px, noise %.2f/%.3f",
                p.light.exposure, p.light.cct_k, p.occluders.size(), p.occluders.size() == 1 ? "" : "s", 100 * cover,
                p.blur_sigma_px, p.noise.mean, p.noise.variance);
  return b;
}

void paint_occluders(Cube& cube, const std::vector<Occluder>& occ, const std::vector<float>& gains) {
  const int W = cube.width(), H = cube.height();
  for (const Occluder& o : occ) {
    const int x0 = std::clamp(static_cast<int>(std::lround(o.x0 * W)), 0, W);
    const int x1 = std::clamp(static_cast<int>(std::lround(o.x1 * W)), 0, W);
    const int y0 = std::clamp(static_cast<int>(std::lround(o.y0 * H)), 0, H);
    const int y1 = std::clamp(static_cast<int>(std::lround(o.y1 * H)), 0, H);
    for (int c = 0; c < cube.bands(); ++c) {
      const auto cc = static_cast<std::size_t>(c);
      const float v = (cc < o.reflectance.size() ? o.reflectance[cc] : 0.3F) * (cc < gains.size() ? gains[cc] : 1.0F);
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) cube.at(c, y, x) = v;
    }
  }
}

void defocus(Cube& cube, double sigma_px, std::vector<float>& tmp) {
  if (!(sigma_px > 0)) return;
  const int r = std::max(1, static_cast<int>(std::ceil(3 * sigma_px)));
  std::vector<float> k(static_cast<std::size_t>(2 * r + 1));
  float sum = 0;
  for (int i = -r; i <= r; ++i)
    sum += k[static_cast<std::size_t>(i + r)] = static_cast<float>(std::exp(-0.5 * i * i / (sigma_px * sigma_px)));
  for (float& v : k) v /= sum;
  const int W = cube.width(), H = cube.height();
  tmp.resize(static_cast<std::size_t>(W) * static_cast<std::size_t>(H));
  for (int c = 0; c < cube.bands(); ++c) {
    float* p = cube.band(c).data();
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        float s = 0;
        for (int i = -r; i <= r; ++i) s += k[static_cast<std::size_t>(i + r)] * p[y * W + std::clamp(x + i, 0, W - 1)];
        tmp[static_cast<std::size_t>(y * W + x)] = s;
      }
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        float s = 0;
        for (int i = -r; i <= r; ++i)
          s += k[static_cast<std::size_t>(i + r)] * tmp[static_cast<std::size_t>(std::clamp(y + i, 0, H - 1) * W + x)];
        p[y * W + x] = s;
      }
  }
}

}  // namespace msvs
