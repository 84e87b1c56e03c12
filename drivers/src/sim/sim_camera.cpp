#include "msvs/drivers/sim_camera.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace msvs {

namespace {
constexpr float kDarkReflectance = 0.02F;
std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
std::uint64_t splitmix(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31U);
}
}  // namespace

GaussianRng::GaussianRng(std::uint64_t seed) {
  for (auto& s : s_) s = splitmix(seed);
}

double GaussianRng::uniform() {
  const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
  const std::uint64_t t = s_[1] << 17U;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return static_cast<double>(result >> 11U) * (1.0 / 9007199254740992.0);
}

double GaussianRng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u1 = uniform();
  while (u1 <= 1e-300) u1 = uniform();
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double a = 2.0 * std::numbers::pi * u2;
  spare_ = r * std::sin(a);
  has_spare_ = true;
  return r * std::cos(a);
}

SimCamera::SimCamera(const Intrinsics& cam, const PlanarTarget* target) : cam_(cam), target_(target) {}

bool parse_background(const std::string& name, Background& out) {
  if (name == "wall") {
    out = Background::kWall;
  } else if (name == "dark") {
    out = Background::kDark;
  } else {
    return false;
  }
  return true;
}

namespace {
// A hash of an integer lattice point to [0, 1) (splitmix64 of the packed coordinates).
double lattice(std::int64_t i, std::int64_t j, std::uint64_t octave) {
  std::uint64_t s = (static_cast<std::uint64_t>(i) * 0x9E3779B97F4A7C15ULL) ^
                    (static_cast<std::uint64_t>(j) * 0xC2B2AE3D27D4EB4FULL) ^ (octave << 56U);
  return static_cast<double>(splitmix(s) >> 11U) * (1.0 / 9007199254740992.0);
}
// Bilinear value noise in [-1, 1] with cells of `cell` metres.
double value_noise(double X, double Y, double cell, std::uint64_t octave) {
  const double x = X / cell, y = Y / cell;
  const double fx = std::floor(x), fy = std::floor(y);
  const auto i = static_cast<std::int64_t>(fx), j = static_cast<std::int64_t>(fy);
  const double a = x - fx, b = y - fy;
  const double v00 = lattice(i, j, octave), v10 = lattice(i + 1, j, octave);
  const double v01 = lattice(i, j + 1, octave), v11 = lattice(i + 1, j + 1, octave);
  const double top = v00 + a * (v10 - v00), bot = v01 + a * (v11 - v01);
  return 2 * (top + b * (bot - top)) - 1;
}
}  // namespace

float wall_reflectance(double X, double Y) {
  return static_cast<float>(0.45 + 0.02 * value_noise(X, Y, 0.03, 1) + 0.01 * value_noise(X, Y, 0.01, 2));
}

void add_noise(Cube& cube, double mean, double variance, GaussianRng& rng) {
  const double sd = std::sqrt(std::max(0.0, variance));
  float* d = cube.data();
  for (std::size_t j = 0; j < cube.size(); ++j)
    d[j] = std::clamp(d[j] + static_cast<float>(mean + sd * rng.normal()), 0.0F, 1.0F);
}

void SimCamera::set_illumination(const Illumination& il) {
  illum_ = il;
  gains_ = {};
}

void SimCamera::set_noise(const NoiseSpec& n) {
  noise_ = n;
  rng_ = GaussianRng(n.seed);
}

void SimCamera::render(Cube& out, Mask& valid) {
  const Cube& tex = target_->texture;
  const int W = cam_.width;
  const int H = cam_.height;
  if (out.bands() != tex.bands() || out.width() != W || out.height() != H) {
    out = Cube(tex.bands(), W, H);
  }
  out.band_info() = tex.band_info();
  out.sample_type = SampleType::kF32;
  valid.resize(W, H);

  // Homography from image pixels to texture pixels. A pixel's ray in the object frame:
  // o + s R d with d = K^-1 (u, v, 1); it meets Z = 0 at s = -o_z / (R d)_z.
  const Pose oMc = cMo_.inverse();
  const Eigen::Matrix3d R = oMc.linear();
  const Eigen::Vector3d o = oMc.translation();
  Eigen::Matrix3d Kinv;
  Kinv << 1 / cam_.px, 0, -cam_.u0 / cam_.px, 0, 1 / cam_.py, -cam_.v0 / cam_.py, 0, 0, 1;
  // Point on plane (homogeneous): P = o * (R d)_z ... written as columns of A = [R d - o (R d)_z / o_z].
  // X = o_x - o_z (R d)_x / (R d)_z, i.e. (X, Y, 1) ~ ((R d)_z o_x - o_z (R d)_x, ..., (R d)_z).
  const Eigen::Matrix3d M = R * Kinv;
  Eigen::Matrix3d A;
  A.row(0) = o.x() * M.row(2) - o.z() * M.row(0);
  A.row(1) = o.y() * M.row(2) - o.z() * M.row(1);
  A.row(2) = M.row(2);
  // Object metres to texture pixel coordinates (pixel centres at integer + 0.5).
  const double sx = tex.width() / target_->width_m;
  const double sy = tex.height() / target_->height_m;
  Eigen::Matrix3d T;
  T << sx, 0, sx * target_->width_m / 2 - 0.5, 0, sy, sy * target_->height_m / 2 - 0.5, 0, 0, 1;
  const Eigen::Matrix3d G = T * A;
  const double oz = o.z();

  const int tw = tex.width();
  const int th = tex.height();
  const int nb = tex.bands();
  const std::size_t tplane = tex.plane_size();
  const float* tdata = tex.data();
  float* odata = out.data();
  const std::size_t oplane = out.plane_size();
  const int ss = ss_;
  const float wss = 1.0F / static_cast<float>(ss * ss);
  // Illumination (msvs/drivers/illumination.hpp): per-band gains of the lit and the shaded target,
  // the shadow a soft half-plane in object metres.
  const bool lit = !illum_.neutral();
  if (lit && gains_.lit.size() != static_cast<std::size_t>(nb)) gains_ = band_gains(illum_, tex.band_info());
  const ShadowField shadow(illum_, target_->width_m);
  auto shade_at = [&](double tx, double ty) {
    return shadow.at((tx + 0.5) / sx - target_->width_m / 2, (ty + 0.5) / sy - target_->height_m / 2);
  };
  const double r2max = cam_.u0 * cam_.u0 + cam_.v0 * cam_.v0;
  const bool wall = background_ == Background::kWall;
  auto band_gain = [&](int c, float shade) {
    const auto cc = static_cast<std::size_t>(c);
    return lit ? gains_.lit[cc] - shade * (gains_.lit[cc] - gains_.shade[cc]) : 1.0F;
  };
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(W) + static_cast<std::size_t>(u);
      for (int c = 0; c < nb; ++c) odata[static_cast<std::size_t>(c) * oplane + i] = 0.0F;
      for (int jy = 0; jy < ss; ++jy)
        for (int jx = 0; jx < ss; ++jx) {
          const double uu = u + (jx + 0.5) / ss - 0.5;
          const double vv = v + (jy + 0.5) / ss - 0.5;
          const double hx = G(0, 0) * uu + G(0, 1) * vv + G(0, 2);
          const double hy = G(1, 0) * uu + G(1, 1) * vv + G(1, 2);
          const double hz = G(2, 0) * uu + G(2, 1) * vv + G(2, 2);
          // In front of the camera: the ray parameter s = -oz / (R d)_z must be positive.
          const bool in_front = hz * oz < 0;
          const double tx = hx / hz;
          const double ty = hy / hz;
          const float shade = lit && in_front ? shade_at(tx, ty) : 0.0F;
          if (!in_front || !(tx >= 0) || !(ty >= 0) || tx > tw - 1 || ty > th - 1) {
            // Beyond the target: the wall around it, or darkness (no plane in front of the camera).
            const float r =
                wall && in_front && std::isfinite(tx) && std::isfinite(ty)
                    ? wall_reflectance((tx + 0.5) / sx - target_->width_m / 2, (ty + 0.5) / sy - target_->height_m / 2)
                    : kDarkReflectance;
            for (int c = 0; c < nb; ++c)
              odata[static_cast<std::size_t>(c) * oplane + i] += wss * band_gain(c, shade) * r;
            continue;
          }
          const int x0 = std::min(static_cast<int>(tx), tw - 2);
          const int y0 = std::min(static_cast<int>(ty), th - 2);
          const auto fx = static_cast<float>(tx - x0);
          const auto fy = static_cast<float>(ty - y0);
          const std::size_t k =
              static_cast<std::size_t>(y0) * static_cast<std::size_t>(tw) + static_cast<std::size_t>(x0);
          for (int c = 0; c < nb; ++c) {
            const float* p = tdata + static_cast<std::size_t>(c) * tplane + k;
            const float top = p[0] + fx * (p[1] - p[0]);
            const float bot = p[tw] + fx * (p[tw + 1] - p[tw]);
            odata[static_cast<std::size_t>(c) * oplane + i] += wss * band_gain(c, shade) * (top + fy * (bot - top));
          }
        }
      if (illum_.vignetting > 0) {  // the lens' fall-off, 1 - k r^2 with r = 1 at the corners
        const double du = u - cam_.u0, dv = v - cam_.v0;
        const auto f = static_cast<float>(1.0 - illum_.vignetting * (du * du + dv * dv) / r2max);
        for (int c = 0; c < nb; ++c) odata[static_cast<std::size_t>(c) * oplane + i] *= f;
      }
    }
  }
  if (optics_) optics_(out);
  if (sensor_.enabled()) {
    if (sensitivity_.size() != static_cast<std::size_t>(nb)) sensitivity_ = band_sensitivity(out.band_info());
    add_sensor_noise(out, sensor_, sensitivity_, rng_);
  }
  if (noise_.enabled()) add_noise(out, noise_.mean, noise_.variance, rng_);
  if (bits_ > 0) {
    const auto levels = static_cast<float>((1U << static_cast<unsigned>(bits_)) - 1U);
    for (std::size_t j = 0; j < out.size(); ++j) odata[j] = std::nearbyint(odata[j] * levels) / levels;
  }
  // Valid unless saturated in every band (from the image alone, as a real camera's frame is judged).
  for (std::size_t i = 0; i < oplane; ++i) {
    bool all = nb > 0;
    for (int c = 0; c < nb && all; ++c) all = odata[static_cast<std::size_t>(c) * oplane + i] >= 1.0F;
    valid.data()[i] = all ? 0 : 1;
  }
}

void SimCamera::apply_velocity(const Vec6& twist, double dt) {
  // ViSP's vpSimulatorCamera: cMo <- exp(v dt)^-1 * cMo (the camera moves, the object is static).
  cMo_ = se3_exp(twist * dt).inverse() * cMo_;
}

}  // namespace msvs
