#include "msvs/drivers/scene.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace msvs {
namespace {

constexpr double kPi = std::numbers::pi;

double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }
double gauss(double x, double mu, double s) { return std::exp(-0.5 * ((x - mu) / s) * ((x - mu) / s)); }
double ramp(double nm) { return std::clamp((nm - 400.0) / 500.0, 0.0, 1.0); }

// ---- deterministic hashing noise (platform independent: integer hashing only) --------------------
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31U);
}
double hash01(std::int64_t x, std::int64_t y, std::uint64_t seed) {
  const std::uint64_t h = mix64(seed ^ mix64(static_cast<std::uint64_t>(x) * 0x632BE59BD9B4E019ULL ^
                                             static_cast<std::uint64_t>(y) * 0x85157AF5ULL));
  return static_cast<double>(h >> 11U) * (1.0 / 9007199254740992.0);
}

struct Rng {
  std::uint64_t s;
  double uniform() {
    s = mix64(s);
    return static_cast<double>(s >> 11U) * (1.0 / 9007199254740992.0);
  }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  int integer(int a, int b) { return a + static_cast<int>(uniform() * (b - a + 1)) % (b - a + 1); }
};

double fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }

double value_noise(double x, double y, std::uint64_t seed) {
  const double fx = std::floor(x);
  const double fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx);
  const auto iy = static_cast<std::int64_t>(fy);
  const double tx = fade(x - fx);
  const double ty = fade(y - fy);
  const double a = hash01(ix, iy, seed);
  const double b = hash01(ix + 1, iy, seed);
  const double c = hash01(ix, iy + 1, seed);
  const double d = hash01(ix + 1, iy + 1, seed);
  return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
}

// Fractional Brownian motion in [0,1].
double fbm(double x, double y, std::uint64_t seed, int octaves = 5, double gain = 0.5) {
  double sum = 0;
  double amp = 1;
  double norm = 0;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * value_noise(x, y, seed + static_cast<std::uint64_t>(o) * 7919U);
    norm += amp;
    amp *= gain;
    x *= 2.03;
    y *= 2.03;
  }
  return sum / norm;
}

// Worley cellular noise: distances to the nearest and second-nearest jittered feature points, and
// the id of the nearest cell.
struct Worley {
  double f1, f2;
  std::uint64_t id;
};
Worley worley(double x, double y, std::uint64_t seed) {
  const auto ix = static_cast<std::int64_t>(std::floor(x));
  const auto iy = static_cast<std::int64_t>(std::floor(y));
  Worley w{1e9, 1e9, 0};
  for (std::int64_t dy = -1; dy <= 1; ++dy)
    for (std::int64_t dx = -1; dx <= 1; ++dx) {
      const std::int64_t cx = ix + dx;
      const std::int64_t cy = iy + dy;
      const double px = static_cast<double>(cx) + 0.15 + 0.7 * hash01(cx, cy, seed);
      const double py = static_cast<double>(cy) + 0.15 + 0.7 * hash01(cx, cy, seed + 1);
      const double d = std::hypot(px - x, py - y);
      if (d < w.f1) {
        w.f2 = w.f1;
        w.f1 = d;
        w.id = static_cast<std::uint64_t>(cx * 73856093) ^ static_cast<std::uint64_t>(cy * 19349663);
      } else if (d < w.f2) {
        w.f2 = d;
      }
    }
  return w;
}

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Per-scene random layout, drawn once before rendering.
struct Trunk {
  double x, w, lean, depth, t;
};
struct Layout {
  // vehicle
  double x0 = 0, y_roof = 0, y_top = 0, y_bot = 0, paint = 0, zoom = 1;
  // forest
  std::array<Trunk, 16> trunks{};
  int n_trunks = 0;
  // field
  double horizon = 0.3, rows_freq = 50, dry_share = 0.5;
};

Layout draw_layout(std::uint64_t seed) {
  Rng r{seed};
  Layout l;
  l.x0 = r.uniform(0.42, 0.58);
  l.y_top = r.uniform(0.42, 0.48);
  l.y_bot = l.y_top + r.uniform(0.28, 0.32);
  l.y_roof = l.y_top - r.uniform(0.12, 0.15);
  l.paint = r.uniform() < 0.5 ? 0.0 : 1.0;
  l.zoom = r.uniform(0.9, 1.1);
  l.n_trunks = r.integer(7, 13);
  for (int i = 0; i < l.n_trunks; ++i)
    l.trunks[static_cast<std::size_t>(i)] = {r.uniform(-0.05, 1.05), r.uniform(0.015, 0.07), r.uniform(-0.06, 0.06),
                                             r.uniform(), r.uniform()};
  std::sort(l.trunks.begin(), l.trunks.begin() + l.n_trunks,
            [](const Trunk& a, const Trunk& b) { return a.depth > b.depth; });
  l.horizon = r.uniform(0.22, 0.34);
  l.rows_freq = r.uniform(40, 70);
  l.dry_share = r.uniform(0.3, 0.6);
  return l;
}

// ---- pixel compositing ------------------------------------------------------------------------
constexpr int kMaxBands = 64;
struct Palette {
  int bands = 0;
  // value[material][endmember][band]
  std::array<std::array<std::array<float, kMaxBands>, 2>, static_cast<int>(Material::kCount)> v{};
};

struct Px {
  std::array<float, kMaxBands> s{};
};

// Alpha-blend a material layer over the pixel.
void layer(Px& p, const Palette& pal, Material m, double t, double shade, double alpha) {
  if (alpha <= 0) return;
  const auto& a = pal.v[static_cast<std::size_t>(m)][0];
  const auto& b = pal.v[static_cast<std::size_t>(m)][1];
  const auto tt = static_cast<float>(std::clamp(t, 0.0, 1.0));
  const auto sh = static_cast<float>(shade);
  const auto al = static_cast<float>(std::clamp(alpha, 0.0, 1.0));
  for (int c = 0; c < pal.bands; ++c) {
    const auto k = static_cast<std::size_t>(c);
    const float spec = (a[k] + (b[k] - a[k]) * tt) * sh;
    p.s[k] = p.s[k] * (1 - al) + spec * al;
  }
}

// Foliage: leaves with shadowed gaps, health varying in patches (moves the red edge and the NIR
// plateau independently of the visible bands).
void foliage(Px& p, const Palette& pal, double u, double v, std::uint64_t seed, double scale, double alpha) {
  if (alpha <= 0) return;
  const double leaf = fbm(u * scale, v * scale, seed + 11, 5);
  const double health = fbm(u * 3, v * 3, seed + 12, 3);
  // Individual leaves: cellular noise, dark in the gaps between leaves, lit on one side.
  const Worley w = worley(u * scale * 3.0, v * scale * 3.0, seed + 13);
  const double leaf_body = smoothstep(0.02, 0.18, w.f2 - w.f1);
  const double tilt = static_cast<double>(mix64(w.id ^ seed) >> 11U) * (1.0 / 9007199254740992.0);
  const double shade = (0.25 + 0.95 * std::pow(leaf, 1.4)) * (0.45 + 0.35 * leaf_body + 0.3 * tilt);
  layer(p, pal, Material::kVegetation, smoothstep(0.55, 0.8, health) * 0.7, shade, alpha);
}

void sky(Px& p, const Palette& pal, double u, double v, std::uint64_t seed, double alpha) {
  const double cloud = smoothstep(0.5, 0.8, fbm(u * 4 + 3, v * 6, seed + 21, 5));
  layer(p, pal, Material::kSky, cloud, 1.0 - 0.1 * v, alpha);
}

void ground(Px& p, const Palette& pal, double u, double v, std::uint64_t seed) {
  const double n = fbm(u * 8, v * 16, seed + 31, 5);
  const double wet = fbm(u * 3, v * 3, seed + 32, 3);
  layer(p, pal, Material::kSoil, smoothstep(0.4, 0.7, wet), 0.6 + 0.6 * n, 1.0);
  const double grass = fbm(u * 30, v * 60, seed + 33, 4);
  layer(p, pal, Material::kDryGrass, fbm(u * 2, v * 2, seed + 34, 2), 0.5 + 0.8 * grass,
        smoothstep(0.45, 0.6, n + 0.2 * grass));
}

void vehicle(Px& p, const Palette& pal, double u, double v, std::uint64_t seed, const Layout& l) {
  const double x0 = l.x0;
  const double y_roof = l.y_roof;
  const double y_top = l.y_top;
  const double y_bot = l.y_bot;
  const double paint = l.paint;
  const double zoom = l.zoom;
  const double horizon = 0.30;
  // Background: canopy over sky, hedges, then ground.
  sky(p, pal, u, v, seed, 1.0);
  const double canopy = fbm(u * 5, v * 5, seed + 41, 5) + 0.9 * (horizon + 0.25 - v);
  foliage(p, pal, u, v, seed, 24, smoothstep(0.55, 0.62, canopy));
  if (v > 0.62) {
    Px g = p;
    ground(g, pal, u, v, seed);
    const double a = smoothstep(0.62, 0.66, v);
    for (int c = 0; c < pal.bands; ++c)
      p.s[static_cast<std::size_t>(c)] = p.s[static_cast<std::size_t>(c)] * static_cast<float>(1 - a) +
                                         g.s[static_cast<std::size_t>(c)] * static_cast<float>(a);
  }
  // A gravel road under the vehicle.
  layer(p, pal, Material::kAsphalt, fbm(u * 40, v * 40, seed + 42, 3), 0.8 + 0.4 * fbm(u * 60, v * 90, seed + 43, 3),
        smoothstep(0.72, 0.75, v) * (1 - smoothstep(0.93, 0.97, v)));
  // The vehicle (runs off the right edge): body, cabin with windows, wheels.
  const double uu = (u - x0) / zoom;
  const double body = smoothstep(0.0, 0.01, uu) * smoothstep(y_top - 0.01, y_top + 0.01, v) *
                      (1 - smoothstep(y_bot - 0.06, y_bot - 0.04, v));
  const double cabin_l = 0.10 + (v - y_roof) * 0.6;
  const double cabin = smoothstep(cabin_l, cabin_l + 0.01, uu) * smoothstep(y_roof - 0.005, y_roof + 0.005, v) *
                       (1 - smoothstep(y_top, y_top + 0.01, v));
  const double panel = 0.75 + 0.25 * std::cos((v - y_top) * 9.0) + 0.05 * fbm(u * 80, v * 80, seed + 44, 2);
  layer(p, pal, Material::kCarPaint, paint, panel, std::max(body, cabin));
  const double win = cabin * smoothstep(cabin_l + 0.02, cabin_l + 0.03, uu) *
                     smoothstep(y_roof + 0.015, y_roof + 0.025, v) * (1 - smoothstep(y_top - 0.02, y_top - 0.01, v));
  const double pillar = smoothstep(0.006, 0.01, std::abs(uu - 0.33));  // 0 on the door pillar
  layer(p, pal, Material::kGlass, fbm(u * 6, v * 6, seed + 45, 3), 1.0, win * pillar);
  for (double wx : {0.16, 0.62}) {
    const double d = std::hypot((uu - wx) * 1.0, (v - (y_bot - 0.04)) * 1.0) / zoom;
    layer(p, pal, Material::kAsphalt, 0.0, 0.35, 1 - smoothstep(0.055, 0.06, d));
    layer(p, pal, Material::kRock, 0.2, 0.9, 1 - smoothstep(0.025, 0.03, d));  // rim
  }
  // Foreground bushes hide part of the vehicle.
  const double bush = fbm(u * 7 + 9, v * 7, seed + 46, 5) + 0.8 * (v - 0.55) - 1.6 * std::max(0.0, u - 0.55);
  foliage(p, pal, u, v, seed + 100, 30, smoothstep(0.62, 0.68, bush));
}

void forest(Px& p, const Palette& pal, double u, double v, std::uint64_t seed, const Layout& l) {
  const auto& trunks = l.trunks;
  const int n = l.n_trunks;
  sky(p, pal, u, v, seed, 1.0);
  const double canopy = fbm(u * 6, v * 6, seed + 51, 5) + 1.2 * (0.35 - v) * -1 + 0.3;
  foliage(p, pal, u, v, seed, 28, smoothstep(0.5, 0.56, canopy));
  const double floor_line = 0.78 + 0.04 * fbm(u * 3, 0.5, seed + 52, 3);
  if (v > floor_line - 0.03) {
    Px g = p;
    ground(g, pal, u, v, seed);
    foliage(g, pal, u, v, seed + 200, 40,
            smoothstep(0.55, 0.7, fbm(u * 9, v * 9, seed + 53, 4)));  // moss and undergrowth
    const double a = smoothstep(floor_line - 0.03, floor_line, v);
    for (int c = 0; c < pal.bands; ++c)
      p.s[static_cast<std::size_t>(c)] = p.s[static_cast<std::size_t>(c)] * static_cast<float>(1 - a) +
                                         g.s[static_cast<std::size_t>(c)] * static_cast<float>(a);
  }
  for (int i = 0; i < n; ++i) {
    const Trunk& t = trunks[static_cast<std::size_t>(i)];
    const double w = t.w * (1.0 + 0.3 * (1 - v));
    const double cx = t.x + t.lean * (v - 0.5);
    const double d = (u - cx) / w;  // -1..1 across the trunk
    if (std::abs(d) > 1.05) continue;
    const double alpha = 1 - smoothstep(0.95, 1.05, std::abs(d));
    const double bark = fbm(u * 90 / (w * 20), v * 12, seed + 60 + static_cast<std::uint64_t>(i), 5);
    const double cyl = 0.35 + 0.75 * std::sqrt(std::max(0.0, 1 - d * d)) * (0.7 + 0.3 * std::cos(d + 0.6));
    const double haze = 0.25 * t.depth;
    layer(p, pal, Material::kBark, t.t * 0.7 + 0.3 * bark, cyl * (0.55 + 0.7 * bark) * (1 - haze),
          alpha * (v < floor_line + 0.05 ? 1.0 : 0.0));
  }
  // Hanging branches with leaves in front of the trunks.
  foliage(p, pal, u, v, seed + 300, 35, smoothstep(0.7, 0.75, fbm(u * 5 + 17, v * 5, seed + 54, 5) + 0.35 * (0.3 - v)));
}

void rocks(Px& p, const Palette& pal, double u, double v, std::uint64_t seed, const Layout& /*l*/) {
  ground(p, pal, u, v, seed);
  // Boulders of mixed sizes: two cellular layers, large and small, with warped outlines.
  const double wx = 0.35 * fbm(u * 6, v * 6, seed + 71, 4);
  const double wy = 0.35 * fbm(u * 6 + 5, v * 6, seed + 72, 4);
  const double grain = fbm(u * 140, v * 140, seed + 74, 3);
  for (int k = 0; k < 2; ++k) {
    const double scale = k == 0 ? 3.5 : 9.0;
    const Worley w =
        worley(u * scale + wx * (k + 1), v * scale + wy * (k + 1), seed + 70 + static_cast<std::uint64_t>(k));
    const double cell =
        static_cast<double>(mix64(w.id ^ seed ^ static_cast<std::uint64_t>(k)) >> 11U) * (1.0 / 9007199254740992.0);
    if (k == 1 && cell < 0.55) continue;  // small stones only here and there
    const double edge = w.f2 - w.f1;
    const double gap = 0.04 + 0.10 * fbm(u * 5, v * 5, seed + 77, 3);
    const double alpha = smoothstep(gap, gap + 0.05, edge) * (cell < 0.1 ? 0.0 : 1.0);
    // Rounded top lit from the upper left: brightness falls with distance to the cell's centre and
    // with the side facing away from the light.
    const double dome = std::clamp(1.0 - w.f1 * 1.1, 0.0, 1.0);
    const double facets = fbm(u * 25, v * 25, seed + 73 + static_cast<std::uint64_t>(k), 4);
    const double light = (0.35 + 0.65 * dome) * (0.75 + 0.5 * facets) * (0.7 + 0.6 * std::fmod(cell * 7.3, 1.0));
    layer(p, pal, Material::kRock, std::fmod(cell * 3.7, 1.0), light * (0.85 + 0.3 * grain), alpha);
    // Lichen and moss on some rocks.
    foliage(p, pal, u, v, seed + 400 + static_cast<std::uint64_t>(k), 50,
            alpha * smoothstep(0.68, 0.74, fbm(u * 10, v * 10, seed + 75 + static_cast<std::uint64_t>(k), 4)));
  }
  layer(p, pal, Material::kDryGrass, 0.5, 0.6 + 0.5 * grain,
        0.6 * smoothstep(0.55, 0.7, fbm(u * 40, v * 40, seed + 76, 3)) *
            (1 - smoothstep(0.2, 0.4, static_cast<double>(p.s[0]))));
}

void field(Px& p, const Palette& pal, double u, double v, std::uint64_t seed, const Layout& l) {
  const double horizon = l.horizon;
  const double rows_freq = l.rows_freq;
  const double dry_share = l.dry_share;
  sky(p, pal, u, v, seed, 1.0);
  const double tree_top = horizon - 0.05 - 0.06 * fbm(u * 8, 0.5, seed + 81, 4);
  foliage(p, pal, u, v, seed, 60, smoothstep(tree_top, tree_top + 0.005, v) * 0.95);
  if (v > horizon) {
    const double depth = (v - horizon) / (1 - horizon);  // 0 at the horizon, 1 at the bottom
    Px g = p;
    ground(g, pal, u, v, seed);
    // Crop rows converging to the vanishing point; their contrast fades where a period gets shorter
    // than ~8 pixels so distant rows blend instead of aliasing.
    const double k = rows_freq * 0.1 / (depth + 0.05);  // cycles per unit u
    const double row = std::sin((u - 0.5) * k * kPi * 2);
    const double resolve = 1 - smoothstep(512.0 / 12, 512.0 / 6, k);
    const double row_mask = resolve * smoothstep(-0.2, 0.4, row) + (1 - resolve) * 0.6;
    const double crop =
        row_mask * smoothstep(dry_share - 0.15, dry_share + 0.05, fbm(u * 3, v * 3, seed + 82, 3) + 0.2);
    foliage(g, pal, u, v, seed + 500, 80, crop * (0.4 + 0.6 * depth));
    layer(g, pal, Material::kDryGrass, fbm(u * 5, v * 5, seed + 83, 3), 0.7 + 0.5 * fbm(u * 100, v * 200, seed + 84, 3),
          (1 - crop) * smoothstep(0.55, 0.6, fbm(u * 4 + 2, v * 4, seed + 85, 4)));
    const double a = smoothstep(horizon, horizon + 0.005, v);
    for (int c = 0; c < pal.bands; ++c)
      p.s[static_cast<std::size_t>(c)] = p.s[static_cast<std::size_t>(c)] * static_cast<float>(1 - a) +
                                         g.s[static_cast<std::size_t>(c)] * static_cast<float>(a);
  }
}

}  // namespace

std::vector<BandInfo> toucan_bands() {
  std::vector<BandInfo> b(kToucanCentresNm.size());
  for (std::size_t i = 0; i < b.size(); ++i) b[i] = {kToucanCentresNm[i], kToucanFwhmNm[i]};
  return b;
}

double reflectance(Material m, int e, double nm) {
  switch (m) {
    case Material::kVegetation:
      if (e == 0)  // chlorophyll absorption in blue and red, green bump, red edge at ~715 nm
        return 0.03 + 0.08 * gauss(nm, 550, 30) + 0.48 * sigmoid((nm - 718) / 13);
      return 0.05 + 0.12 * gauss(nm, 580, 45) + 0.10 * sigmoid((nm - 620) / 20) + 0.25 * sigmoid((nm - 700) / 15);
    case Material::kBark:
      return e == 0 ? 0.03 + 0.10 * ramp(nm) + 0.10 * sigmoid((nm - 700) / 30)
                    : 0.09 + 0.14 * ramp(nm) + 0.12 * sigmoid((nm - 700) / 30);
    case Material::kDryGrass:
      return e == 0
                 ? 0.07 + 0.33 * sigmoid((nm - 560) / 45) + 0.05 * sigmoid((nm - 720) / 20)
                 : 0.05 + 0.06 * gauss(nm, 550, 35) + 0.12 * sigmoid((nm - 600) / 40) + 0.25 * sigmoid((nm - 715) / 15);
    case Material::kSoil:
      return e == 0 ? 0.10 + 0.17 * std::pow(ramp(nm), 0.8) : 0.05 + 0.09 * std::pow(ramp(nm), 0.9);
    case Material::kRock:
      return e == 0 ? 0.24 + 0.05 * ramp(nm) - 0.03 * gauss(nm, 870, 60) : 0.07 + 0.03 * ramp(nm);
    case Material::kAsphalt:
      return e == 0 ? 0.05 + 0.02 * ramp(nm) : 0.10 + 0.06 * ramp(nm);
    case Material::kCarPaint:
      return e == 0 ? 0.04 + 0.60 * sigmoid((nm - 595) / 12) - 0.12 * sigmoid((nm - 760) / 40)
                    : 0.05 + 0.35 * gauss(nm, 465, 35) + 0.35 * sigmoid((nm - 740) / 25);
    case Material::kGlass:
      return e == 0 ? 0.05 + 0.02 * gauss(nm, 500, 80) : 0.15 + 0.25 * std::pow(450.0 / nm, 3.0);
    case Material::kSky:
      // Rayleigh-like radiance falling with wavelength (clear) or flatter (haze and cloud).
      return e == 0 ? std::min(0.95, 0.85 * std::pow(450.0 / nm, 4.0)) : 0.80 - 0.25 * ramp(nm);
    case Material::kCount:
      break;
  }
  return 0;
}

double band_integrate(Material m, int e, double centre, double fwhm) {
  const double s = fwhm / (2 * std::sqrt(2 * std::log(2.0)));
  double num = 0;
  double den = 0;
  for (double l = centre - 4 * s; l <= centre + 4 * s; l += 0.5) {
    const double g = gauss(l, centre, s);
    num += reflectance(m, e, l) * g;
    den += g;
  }
  return num / den;
}

SceneSpec default_scene() { return {"vehicle", 1, 512}; }

DatasetSplit dataset_split(int size) {
  DatasetSplit d;
  for (int i = 0; i < 30; ++i) {
    SceneSpec s{std::string(kSceneFamilies[static_cast<std::size_t>(i) % kSceneFamilies.size()]),
                static_cast<std::uint64_t>(1000 + i), size};
    (i < 20 ? d.train : i < 25 ? d.validation : d.test).push_back(s);
  }
  return d;
}

Result<Cube> generate_scene(const SceneSpec& spec) { return generate_scene(spec, toucan_bands()); }

Result<Cube> generate_scene(const SceneSpec& spec, const std::vector<BandInfo>& bands) {
  using Fn = void (*)(Px&, const Palette&, double, double, std::uint64_t, const Layout&);
  Fn fn = nullptr;
  if (spec.family == "vehicle")
    fn = vehicle;
  else if (spec.family == "forest")
    fn = forest;
  else if (spec.family == "rocks")
    fn = rocks;
  else if (spec.family == "field")
    fn = field;
  else
    return bad_input("scene: unknown family '" + spec.family + "' (vehicle, forest, rocks, field)");
  if (spec.size < 16 || spec.size > 4096)
    return bad_input("scene: size " + std::to_string(spec.size) + " out of range [16, 4096]");
  if (!(spec.extent >= 1 && spec.extent <= 16)) return bad_input("scene: extent must be in [1, 16]");
  if (bands.empty() || bands.size() > static_cast<std::size_t>(kMaxBands)) return bad_input("scene: bad band count");
  for (const auto& b : bands)
    if (!b.has_wavelength() || !b.has_fwhm()) return bad_input("scene: every band needs a wavelength and FWHM");

  Palette pal;
  pal.bands = static_cast<int>(bands.size());
  for (int m = 0; m < static_cast<int>(Material::kCount); ++m)
    for (int e = 0; e < 2; ++e)
      for (std::size_t c = 0; c < bands.size(); ++c)
        pal.v[static_cast<std::size_t>(m)][static_cast<std::size_t>(e)][c] =
            static_cast<float>(band_integrate(static_cast<Material>(m), e, bands[c].wavelength_nm, bands[c].fwhm_nm));

  const int n = spec.size;
  Cube cube(pal.bands, n, n);
  cube.band_info() = bands;
  cube.sample_type = SampleType::kF32;
  cube.name = spec.family + "-" + std::to_string(spec.seed);
  std::uint64_t family_hash = 1469598103934665603ULL;  // FNV-1a: the same on every platform
  for (const char ch : spec.family) family_hash = (family_hash ^ static_cast<unsigned char>(ch)) * 1099511628211ULL;
  const std::uint64_t seed = mix64(spec.seed ^ mix64(family_hash));
  const Layout layout = draw_layout(seed);
  // Global illumination level and a soft vignette-free exposure per scene.
  const double exposure = 0.9 + 0.2 * Rng{seed + 9}.uniform();
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      // The unit square of the layout, continued around it when extent > 1 (centred).
      const double u = (x + 0.5) / n * spec.extent - 0.5 * (spec.extent - 1);
      const double v = (y + 0.5) / n * spec.extent - 0.5 * (spec.extent - 1);
      Px p;
      fn(p, pal, u, v, seed, layout);
      for (int c = 0; c < pal.bands; ++c)
        cube.at(c, y, x) = std::clamp(static_cast<float>(exposure) * p.s[static_cast<std::size_t>(c)], 0.0F, 1.0F);
    }
  return cube;
}

}  // namespace msvs
