#include "msvs/control/registration.hpp"

#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <numbers>

namespace msvs {

namespace {

constexpr double kPi = std::numbers::pi;

// Bilinear sample at (u, v); false when the 2x2 support leaves the image or touches an invalid
// pixel (mask may be empty: all valid).
inline bool sample(const Image& im, const Mask& m, double u, double v, float& out) {
  // Bounds checked in double before the conversion: a far-off homography maps a pixel to 1e12 or
  // infinity, whose conversion to int is undefined (INT_MIN on x86, a read far before the image).
  if (!(u >= 0) || !(v >= 0) || !(u < im.width() - 1) || !(v < im.height() - 1)) return false;
  const int x0 = static_cast<int>(u), y0 = static_cast<int>(v);
  if (!m.empty()) {
    const std::uint8_t* m0 = m.data() + static_cast<std::ptrdiff_t>(y0) * m.width() + x0;
    const std::uint8_t* m1 = m0 + m.width();
    if ((m0[0] & m0[1] & m1[0] & m1[1]) == 0) return false;
  }
  const auto fx = static_cast<float>(u - x0), fy = static_cast<float>(v - y0);
  const float* r0 = im.data() + static_cast<std::ptrdiff_t>(y0) * im.width() + x0;
  const float* r1 = r0 + im.width();
  out = (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
  return true;
}

// Level-0 pixel -> level-l pixel of a 2x2-mean pyramid (pixel centres: p_l = (p + 0.5) / 2^l - 0.5).
Eigen::Matrix3d level_transform(int l) {
  const double k = std::ldexp(1.0, -l);
  Eigen::Matrix3d S;
  S << k, 0, 0.5 * k - 0.5, 0, k, 0.5 * k - 0.5, 0, 0, 1;
  return S;
}

// Level pixel -> centred coordinates scaled by half the longer side (conditioning of the update).
Eigen::Matrix3d normalising_transform(int w, int h) {
  const double r = 0.5 * std::max(w, h);
  Eigen::Matrix3d N;
  N << 1 / r, 0, -0.5 * (w - 1) / r, 0, 1 / r, -0.5 * (h - 1) / r, 0, 0, 1;
  return N;
}

// exp of a 3x3 matrix (scaling and squaring with a Taylor series; the updates are small).
Eigen::Matrix3d expm3(const Eigen::Matrix3d& A) {
  const double n = A.cwiseAbs().rowwise().sum().maxCoeff();
  int s = 0;
  if (n > 0.5) s = std::min(30, static_cast<int>(std::ceil(std::log2(n / 0.5))));
  const Eigen::Matrix3d B = A / std::ldexp(1.0, s);
  Eigen::Matrix3d E = Eigen::Matrix3d::Identity(), term = Eigen::Matrix3d::Identity();
  for (int k = 1; k <= 10; ++k) {
    term = term * B / k;
    E += term;
  }
  for (int i = 0; i < s; ++i) E = E * E;
  return E;
}

// Scale a homography to determinant 1 (SL(3)); false when it is degenerate.
bool to_sl3(Eigen::Matrix3d& H) {
  const double d = H.determinant();
  if (!std::isfinite(d) || std::abs(d) < 1e-12) return false;
  H /= std::cbrt(d);
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Pyramid

void ImagePyramid::build(ConstImageView im, const Mask* valid, int min_side, int max_levels) {
  int n = 1;
  for (int w = im.width, h = im.height; n < max_levels && std::min(w, h) / 2 >= min_side; w /= 2, h /= 2) ++n;
  img_.resize(static_cast<std::size_t>(n));
  mask_.resize(static_cast<std::size_t>(n));
  Image& i0 = img_[0];
  Mask& m0 = mask_[0];
  i0.resize(im.width, im.height);
  m0.resize(im.width, im.height);
  for (int y = 0; y < im.height; ++y) {
    std::copy(im.row(y), im.row(y) + im.width, i0.data() + static_cast<std::ptrdiff_t>(y) * im.width);
    for (int x = 0; x < im.width; ++x) m0(y, x) = valid == nullptr ? 1 : (*valid)(y, x);
  }
  for (int l = 1; l < n; ++l) {
    const Image& a = img_[static_cast<std::size_t>(l - 1)];
    const Mask& ma = mask_[static_cast<std::size_t>(l - 1)];
    Image& b = img_[static_cast<std::size_t>(l)];
    Mask& mb = mask_[static_cast<std::size_t>(l)];
    const int w = a.width() / 2, h = a.height() / 2;
    b.resize(w, h);
    mb.resize(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        b(y, x) = 0.25F * (a(2 * y, 2 * x) + a(2 * y, 2 * x + 1) + a(2 * y + 1, 2 * x) + a(2 * y + 1, 2 * x + 1));
        mb(y, x) = static_cast<std::uint8_t>(ma(2 * y, 2 * x) & ma(2 * y, 2 * x + 1) & ma(2 * y + 1, 2 * x) &
                                             ma(2 * y + 1, 2 * x + 1));
      }
  }
}

// ---------------------------------------------------------------------------------------------
// ESM alignment

Status HomographyAligner::configure(const AlignConfig& cfg) {
  if (cfg.max_iterations < 1) return bad_input("align: max_iterations must be >= 1");
  if (cfg.min_side < 8) return bad_input("align: min_side must be >= 8");
  if (cfg.finest_level < 0) return bad_input("align: finest_level must be >= 0");
  cfg_ = cfg;
  return ok_status();
}

Status HomographyAligner::set_reference(ConstImageView ref, const Mask* valid) {
  if (ref.width < 16 || ref.height < 16) return bad_input("align: reference too small");
  ref_.build(ref, valid, cfg_.min_side, 16);
  ref_gu_.resize(static_cast<std::size_t>(ref_.levels()));
  ref_gv_.resize(static_cast<std::size_t>(ref_.levels()));
  for (int l = 0; l < ref_.levels(); ++l) {
    const Image& im = ref_.image(l);
    const Mask& m = ref_.mask(l);
    Image& gu = ref_gu_[static_cast<std::size_t>(l)];
    Image& gv = ref_gv_[static_cast<std::size_t>(l)];
    gu.resize(im.width(), im.height());
    gv.resize(im.width(), im.height());
    for (int y = 0; y < im.height(); ++y)
      for (int x = 0; x < im.width(); ++x) {
        const bool in = x > 0 && y > 0 && x + 1 < im.width() && y + 1 < im.height() && m(y, x - 1) && m(y, x + 1) &&
                        m(y - 1, x) && m(y + 1, x);
        gu(y, x) = in ? 0.5F * (im(y, x + 1) - im(y, x - 1)) : 0.0F;
        gv(y, x) = in ? 0.5F * (im(y + 1, x) - im(y - 1, x)) : 0.0F;
      }
  }
  const Image& r0 = ref_.image(0);
  warped_.resize(r0.width(), r0.height());
  warped_valid_.resize(r0.width(), r0.height());
  block_.resize(kBlockRows, 11);
  return ok_status();
}

Status HomographyAligner::set_current(ConstImageView cur, const Mask* valid) {
  if (ref_.levels() == 0) return bad_input("align: no reference");
  if (cur.width != ref_.image(0).width() || cur.height != ref_.image(0).height())
    return bad_input("align: current image size differs from the reference");
  cur_.build(cur, valid, cfg_.min_side, ref_.levels());
  return ok_status();
}

bool HomographyAligner::align_level(int l, Eigen::Matrix3d& G, double& a, double& b, AlignResult& out) {
  const Image& R = ref_.image(l);
  const Mask& RM = ref_.mask(l);
  const Image& C = cur_.image(l);
  const Mask& CM = cur_.mask(l);
  const Image& gu = ref_gu_[static_cast<std::size_t>(l)];
  const Image& gv = ref_gv_[static_cast<std::size_t>(l)];
  const int W = R.width(), Hh = R.height();
  const double r = 0.5 * std::max(W, Hh), cx = 0.5 * (W - 1), cy = 0.5 * (Hh - 1);
  const Eigen::Matrix3d N = normalising_transform(W, Hh);
  const Eigen::Matrix3d Ni = N.inverse();
  const int bd = cfg_.border;
  std::size_t ref_valid = 0;
  for (int y = bd; y < Hh - bd; ++y)
    for (int x = bd; x < W - bd; ++x) ref_valid += RM(y, x) != 0 ? 1U : 0U;
  if (ref_valid == 0) return false;
  Image& Iw = warped_;
  Mask& Mw = warped_valid_;
  Iw.resize(W, Hh);
  Mw.resize(W, Hh);
  for (int it = 0; it < cfg_.max_iterations; ++it) {
    // Warp the current level onto the reference grid.
    const Eigen::Matrix3d P = Ni * G * N;  // reference level pixel -> current level pixel
    for (int y = 0; y < Hh; ++y)
      for (int x = 0; x < W; ++x) {
        const double hx = P(0, 0) * x + P(0, 1) * y + P(0, 2), hy = P(1, 0) * x + P(1, 1) * y + P(1, 2),
                     hz = P(2, 0) * x + P(2, 1) * y + P(2, 2);
        float s = 0;
        const bool ok = RM(y, x) != 0 && hz > 1e-9 && sample(C, CM, hx / hz, hy / hz, s);
        Iw(y, x) = s;
        Mw(y, x) = ok ? 1 : 0;
      }
    // Normal equations from blocks of pixels: each pixel's row [J (10) | e] goes into a float block,
    // whose Gram matrix (one vectorised product per block) is added in double.
    Eigen::Matrix<double, 11, 11> G11 = Eigen::Matrix<double, 11, 11>::Zero();
    std::size_t used = 0;
    int nb = 0;
    auto flush = [&] {
      if (nb == 0) return;
      const auto B = block_.topRows(nb);
      G11.noalias() += (B.transpose() * B).cast<double>();
      nb = 0;
    };
    for (int y = bd; y < Hh - bd; ++y) {
      const float v = static_cast<float>((y - cy) / r);
      for (int x = bd; x < W - bd; ++x) {
        if (!(Mw(y, x) && Mw(y, x - 1) && Mw(y, x + 1) && Mw(y - 1, x) && Mw(y + 1, x))) continue;
        const float iw = Iw(y, x);
        const auto af = static_cast<float>(a), rf = static_cast<float>(r);
        const float e = af * iw + static_cast<float>(b) - R(y, x);
        // ESM: the mean of the two images' gradients (current warped, illumination-corrected),
        // in centred normalised units.
        const float wu = 0.5F * (af * 0.5F * (Iw(y, x + 1) - Iw(y, x - 1)) + gu(y, x)) * rf;
        const float wv = 0.5F * (af * 0.5F * (Iw(y + 1, x) - Iw(y - 1, x)) + gv(y, x)) * rf;
        const float u = static_cast<float>((x - cx) / r);
        // d(warped point)/d(generator) for the sl(3) basis (see the header's reference).
        float* J = block_.row(nb).data();
        J[0] = wu;
        J[1] = wv;
        J[2] = wu * v;
        J[3] = wv * u;
        J[4] = wu * u - wv * v;
        J[5] = -wu * u - 2 * wv * v;
        J[6] = -(wu * u * u + wv * u * v);
        J[7] = -(wu * u * v + wv * v * v);
        J[8] = iw;
        J[9] = 1;
        J[10] = e;
        ++used;
        if (++nb == kBlockRows) flush();
      }
    }
    flush();
    const Eigen::Matrix<double, 10, 10> JtJ = G11.topLeftCorner<10, 10>();
    Eigen::Matrix<double, 10, 1> Jte = G11.block<10, 1>(0, 10);
    const double sse = G11(10, 10);
    out.overlap = static_cast<double>(used) / static_cast<double>(ref_valid);
    if (out.overlap < cfg_.min_overlap || used < 20) {
      out.failure = "overlap";
      return false;
    }
    out.rmse = std::sqrt(sse / static_cast<double>(used));
    Eigen::Matrix<double, 10, 10> A = JtJ;
    if (!cfg_.illumination) {
      A.row(8).setZero();
      A.col(8).setZero();
      A.row(9).setZero();
      A.col(9).setZero();
      A(8, 8) = A(9, 9) = 1;
      Jte(8) = Jte(9) = 0;
    }
    for (int k = 0; k < 10; ++k) A(k, k) *= 1 + 1e-6;
    const Eigen::Matrix<double, 10, 1> d = -A.ldlt().solve(Jte);
    if (!d.allFinite()) {
      out.failure = "degenerate";
      return false;
    }
    Eigen::Matrix3d X;
    X << d(4), d(2), d(0), d(3), -d(4) - d(5), d(1), d(6), d(7), d(5);
    G = G * expm3(X);
    if (!to_sl3(G)) {
      out.failure = "degenerate";
      return false;
    }
    a += d(8);
    b += d(9);
    // A gain far from the images' contrast ratio (or negative: an inverted match) is not a change of
    // light but a lost alignment.
    if (!(a > 0.2 * a0_ && a < 5 * a0_)) {
      out.failure = "gain";
      return false;
    }
    ++out.iterations;
    // The generators act on centred coordinates scaled by r (|u|, |v| <= 1): a component times r
    // bounds the motion it causes, in pixels of this level.
    if (d.head<8>().cwiseAbs().maxCoeff() * r < cfg_.step_tolerance_px) break;
  }
  return true;
}

Status HomographyAligner::align(const Eigen::Matrix3d& H0, int start_level, AlignResult& out, int end_level) {
  if (ref_.levels() == 0 || cur_.levels() == 0) return bad_input("align: reference or current image missing");
  const int top = std::clamp(start_level, 0, ref_.levels() - 1);
  const int finest = std::min(end_level >= 0 ? end_level : cfg_.finest_level, top);
  Eigen::Matrix3d H = H0;  // before out is reset: H0 may be out.H
  out = AlignResult{};
  if (!to_sl3(H)) return ok_status();  // out.ok stays false
  // Initial illumination: the contrast and brightness ratio of the two coarsest images.
  double a = 1, b = 0;
  if (cfg_.illumination) {
    auto stats = [](const Image& im, const Mask& m, double& mean, double& sd) {
      double s1 = 0, s2 = 0;
      std::size_t n = 0;
      for (std::size_t i = 0; i < im.size(); ++i)
        if (m.data()[i]) {
          const double v = static_cast<double>(im.data()[i]);
          s1 += v;
          s2 += v * v;
          ++n;
        }
      mean = n ? s1 / static_cast<double>(n) : 0;
      sd = n ? std::sqrt(std::max(s2 / static_cast<double>(n) - mean * mean, 0.0)) : 0;
    };
    double mr = 0, sr = 0, mc = 0, sc = 0;
    stats(ref_.image(top), ref_.mask(top), mr, sr);
    stats(cur_.image(top), cur_.mask(top), mc, sc);
    if (sr > 1e-9 && sc > 1e-9) {
      a = sr / sc;
      b = mr - a * mc;
    }
  }
  a0_ = a;
  for (int l = top; l >= finest; --l) {
    const Eigen::Matrix3d S = level_transform(l);
    const Image& R = ref_.image(l);
    const Eigen::Matrix3d N = normalising_transform(R.width(), R.height());
    Eigen::Matrix3d G = N * S * H * S.inverse() * N.inverse();
    if (!align_level(l, G, a, b, out)) return ok_status();
    H = (N * S).inverse() * G * (N * S);
    if (!to_sl3(H)) return ok_status();
  }
  // Score at the finest level: the warp of the last update, ZNCC over the overlap.
  const Image& R = ref_.image(finest);
  const Mask& RM = ref_.mask(finest);
  const Image& C = cur_.image(finest);
  const Mask& CM = cur_.mask(finest);
  const Eigen::Matrix3d S = level_transform(finest);
  const Eigen::Matrix3d P = S * H * S.inverse();
  double sr = 0, sc = 0, srr = 0, scc = 0, src = 0, sse = 0;
  std::size_t n = 0, nref = 0;
  const int bd = cfg_.border;
  for (int y = bd; y < R.height() - bd; ++y)
    for (int x = bd; x < R.width() - bd; ++x) {
      if (!RM(y, x)) continue;
      ++nref;
      const double hx = P(0, 0) * x + P(0, 1) * y + P(0, 2), hy = P(1, 0) * x + P(1, 1) * y + P(1, 2),
                   hz = P(2, 0) * x + P(2, 1) * y + P(2, 2);
      float s = 0;
      if (!(hz > 1e-9) || !sample(C, CM, hx / hz, hy / hz, s)) continue;
      const double rv = static_cast<double>(R(y, x)), cv = static_cast<double>(s);
      sr += rv;
      sc += cv;
      srr += rv * rv;
      scc += cv * cv;
      src += rv * cv;
      const double e = a * cv + b - rv;
      sse += e * e;
      ++n;
    }
  if (n < 20 || nref == 0) return ok_status();
  const double dn = static_cast<double>(n);
  const double vr = srr - sr * sr / dn, vc = scc - sc * sc / dn, cov = src - sr * sc / dn;
  out.zncc = vr > 0 && vc > 0 ? cov / std::sqrt(vr * vc) : 0;
  out.rmse = std::sqrt(sse / dn);
  out.overlap = dn / static_cast<double>(nref);
  out.H = H;
  out.gain = a;
  out.bias = b;
  out.ok = out.overlap >= cfg_.min_overlap;
  return ok_status();
}

// ---------------------------------------------------------------------------------------------
// Fourier-Mellin

namespace {

using Cplx = std::complex<float>;

// 2-D FFT of an n x n complex array (row-major) by 1-D transforms of the rows then the columns
// (Eigen's FFT module, KISS FFT back end: header-only, links statically on every target).
class Fft2 {
 public:
  explicit Fft2(int n) : n_(n), col_(static_cast<std::size_t>(n)), out_(static_cast<std::size_t>(n)) {}
  void forward(std::vector<Cplx>& a) { run(a, false); }
  void inverse(std::vector<Cplx>& a) { run(a, true); }

 private:
  void run(std::vector<Cplx>& a, bool inv) {
    const auto n = static_cast<std::size_t>(n_);
    for (std::size_t y = 0; y < n; ++y) {
      Cplx* row = a.data() + y * n;
      std::copy(row, row + n, col_.begin());
      if (inv) {
        fft_.inv(out_.data(), col_.data(), static_cast<Eigen::Index>(n));
      } else {
        fft_.fwd(out_.data(), col_.data(), static_cast<Eigen::Index>(n));
      }
      std::copy(out_.begin(), out_.end(), row);
    }
    for (std::size_t x = 0; x < n; ++x) {
      for (std::size_t y = 0; y < n; ++y) col_[y] = a[y * n + x];
      if (inv) {
        fft_.inv(out_.data(), col_.data(), static_cast<Eigen::Index>(n));
      } else {
        fft_.fwd(out_.data(), col_.data(), static_cast<Eigen::Index>(n));
      }
      for (std::size_t y = 0; y < n; ++y) a[y * n + x] = out_[y];
    }
  }
  int n_;
  Eigen::FFT<float> fft_;
  std::vector<Cplx> col_, out_;
};

struct Peak {
  double i = 0, j = 0;  // sub-pixel position (row, column)
  float value = 0;
};

// The k highest local maxima of a periodic n x n surface (non-maximum suppression radius 2),
// refined by a parabola through each peak's neighbours.
void top_peaks(const std::vector<float>& s, int n, int k, std::vector<Peak>& out) {
  out.clear();
  auto at = [&](int i, int j) { return s[static_cast<std::size_t>(((i + n) % n) * n + (j + n) % n)]; };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float v = at(i, j);
      bool max = true;
      for (int di = -2; di <= 2 && max; ++di)
        for (int dj = -2; dj <= 2; ++dj)
          if ((di || dj) && at(i + di, j + dj) > v) {
            max = false;
            break;
          }
      if (!max) continue;
      auto parab = [](float m, float c, float p) {
        const float den = m - 2 * c + p;
        return std::abs(den) > 1e-12F ? 0.5 * static_cast<double>(m - p) / static_cast<double>(den) : 0.0;
      };
      Peak pk{i + parab(at(i - 1, j), v, at(i + 1, j)), j + parab(at(i, j - 1), v, at(i, j + 1)), v};
      out.push_back(pk);
      std::sort(out.begin(), out.end(), [](const Peak& a, const Peak& b) { return a.value > b.value; });
      if (static_cast<int>(out.size()) > k) out.pop_back();
    }
}

// A signed shift from a periodic index in [0, n).
double signed_shift(double i, int n) { return i >= 0.5 * n ? i - n : i; }

// A square working image sampled from a pyramid: the centred square of the coarsest level that
// still holds n pixels, resampled to n x n; invalid pixels filled with the valid mean.
struct Working {
  int n = 0;
  int level = 0;
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();  // working pixel -> level-0 pixel
  std::vector<float> plain;
  std::vector<std::uint8_t> mask;
  double mean = 0;

  void place(const ImagePyramid& p, int side) {
    n = side;
    level = 0;
    while (level + 1 < p.levels() && std::min(p.image(level + 1).width(), p.image(level + 1).height()) >= n) ++level;
    const Image& im = p.image(level);
    const double k = static_cast<double>(std::min(im.width(), im.height())) / n;  // level px per working px
    Eigen::Matrix3d W;
    W << k, 0, 0.5 * (im.width() - 1) - k * 0.5 * (n - 1), 0, k, 0.5 * (im.height() - 1) - k * 0.5 * (n - 1), 0, 0, 1;
    A = level_transform(level).inverse() * W;
    plain.resize(static_cast<std::size_t>(n) * static_cast<std::size_t>(n));
    mask.resize(plain.size());
  }
  void sample_from(const ImagePyramid& p) {
    const Image& im = p.image(level);
    const Mask& mk = p.mask(level);
    const Eigen::Matrix3d W = level_transform(level) * A;
    double s1 = 0;
    std::size_t cnt = 0;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        float v = 0;
        const bool ok = sample(im, mk, W(0, 0) * j + W(0, 2), W(1, 1) * i + W(1, 2), v);
        const auto q = static_cast<std::size_t>(i * n + j);
        plain[q] = v;
        mask[q] = ok ? 1 : 0;
        if (ok) {
          s1 += static_cast<double>(v);
          ++cnt;
        }
      }
    mean = cnt ? s1 / static_cast<double>(cnt) : 0;
    for (std::size_t q = 0; q < plain.size(); ++q)
      if (!mask[q]) plain[q] = static_cast<float>(mean);
  }
};

// Hann window and Reddy-Chatterji high-pass emphasis of an n x n centred spectrum.
void make_window(int n, std::vector<float>& window, std::vector<float>& highpass) {
  const auto nn = static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
  window.resize(nn);
  highpass.resize(nn);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double wi = 0.5 - 0.5 * std::cos(2 * kPi * (i + 0.5) / n),
                   wj = 0.5 - 0.5 * std::cos(2 * kPi * (j + 0.5) / n);
      window[static_cast<std::size_t>(i * n + j)] = static_cast<float>(wi * wj);
      // (1 - X)(2 - X), X = cos(pi xi) cos(pi eta), xi and eta the frequencies in [-0.5, 0.5).
      const double X = std::cos(kPi * (i - 0.5 * n) / n) * std::cos(kPi * (j - 0.5 * n) / n);
      highpass[static_cast<std::size_t>(i * n + j)] = static_cast<float>((1 - X) * (2 - X));
    }
}

// Similarity about the centre of an n x n image (rotation, scale), reference -> current.
Eigen::Matrix3d similarity(double rot, double scale, int n) {
  const double c = 0.5 * (n - 1), cr = scale * std::cos(rot), sr = scale * std::sin(rot);
  Eigen::Matrix3d S;
  S << cr, -sr, c - cr * c + sr * c, sr, cr, c - sr * c - cr * c, 0, 0, 1;
  return S;
}

// One size of the search: the working images, their FFT and scratch.
struct Stage {
  Working ref, cur;
  Fft2 fft{32};
  std::vector<float> window, highpass, warped, corr;
  std::vector<std::uint8_t> warped_m;
  std::vector<Cplx> cur_f, buf;
  std::vector<Peak> peaks;

  void place(const ImagePyramid& p, int side) {
    ref.place(p, side);
    cur.n = ref.n;
    cur.level = ref.level;
    cur.A = ref.A;
    cur.plain.resize(ref.plain.size());
    cur.mask.resize(ref.plain.size());
    fft = Fft2(side);
    make_window(side, window, highpass);
    warped.resize(ref.plain.size());
    warped_m.resize(ref.plain.size());
    corr.resize(ref.plain.size());
    cur_f.resize(ref.plain.size());
    buf.resize(ref.plain.size());
  }
  // The windowed, zero-mean spectrum of a working image into f.
  void spectrum(const std::vector<float>& v, double mean, const std::vector<std::uint8_t>& m, std::vector<Cplx>& f) {
    for (std::size_t q = 0; q < v.size(); ++q)
      f[q] = Cplx(m[q] ? (v[q] - static_cast<float>(mean)) * window[q] : 0.0F, 0);
    fft.forward(f);
  }
  void set_current(const ImagePyramid& p) {
    cur.sample_from(p);
    spectrum(cur.plain, cur.mean, cur.mask, cur_f);
  }
  // The reference warped by S (reference -> current working pixels) onto the current grid.
  double warp_reference(const Eigen::Matrix3d& S) {
    const int n = ref.n;
    const Eigen::Matrix3d Si = S.inverse();
    double s1 = 0;
    std::size_t cnt = 0;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const double x = Si(0, 0) * j + Si(0, 1) * i + Si(0, 2), y = Si(1, 0) * j + Si(1, 1) * i + Si(1, 2);
        const auto q = static_cast<std::size_t>(i * n + j);
        warped_m[q] = 0;
        warped[q] = 0;
        if (!(x >= 0 && y >= 0 && x < n - 1 && y < n - 1)) continue;  // in double: no undefined conversion
        const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
        const auto q0 = static_cast<std::size_t>(y0 * n + x0), nq = static_cast<std::size_t>(n);
        if (!(ref.mask[q0] && ref.mask[q0 + 1] && ref.mask[q0 + nq] && ref.mask[q0 + nq + 1])) continue;
        const auto fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
        const float* r0 = ref.plain.data() + q0;
        const float* r1 = r0 + n;
        warped[q] = (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
        warped_m[q] = 1;
        s1 += static_cast<double>(warped[q]);
        ++cnt;
      }
    return cnt ? s1 / static_cast<double>(cnt) : 0;
  }
  // Phase correlation of fa against fb into corr.
  void phase_correlate(const std::vector<Cplx>& fa, const std::vector<Cplx>& fb) {
    for (std::size_t q = 0; q < fa.size(); ++q) {
      const Cplx c = fa[q] * std::conj(fb[q]);
      const float m = std::abs(c);
      buf[q] = m > 1e-20F ? c / m : Cplx(0, 0);
    }
    fft.inverse(buf);
    for (std::size_t q = 0; q < buf.size(); ++q) corr[q] = buf[q].real();
  }
  // The translation that best moves the reference warped by S onto the current image (phase
  // correlation), as T with T S the hypothesis; also the ZNCC of the overlap at that shift.
  Eigen::Matrix3d translation(const Eigen::Matrix3d& S, double* zncc) {
    const int n = ref.n;
    const double wm = warp_reference(S);
    spectrum(warped, wm, warped_m, buf);
    phase_correlate(cur_f, buf);  // the current against the warped reference (element-wise: buf may be both)
    top_peaks(corr, n, 1, peaks);
    Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
    if (peaks.empty()) return T;
    T(0, 2) = signed_shift(peaks[0].j, n);
    T(1, 2) = signed_shift(peaks[0].i, n);
    if (zncc != nullptr) {
      // ZNCC of cur(q) against warped(q - t) over the overlap (integer shift).
      const int dx = static_cast<int>(std::lround(T(0, 2))), dy = static_cast<int>(std::lround(T(1, 2)));
      double sr = 0, sc = 0, srr = 0, scc = 0, src = 0;
      std::size_t cnt = 0;
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          const int wi = i - dy, wj = j - dx;
          if (wi < 0 || wj < 0 || wi >= n || wj >= n) continue;
          const auto qw = static_cast<std::size_t>(wi * n + wj), qc = static_cast<std::size_t>(i * n + j);
          if (!warped_m[qw] || !cur.mask[qc]) continue;
          const double r = static_cast<double>(warped[qw]), c = static_cast<double>(cur.plain[qc]);
          sr += r;
          sc += c;
          srr += r * r;
          scc += c * c;
          src += r * c;
          ++cnt;
        }
      *zncc = -1;
      // At least 30 % of the image in the overlap: a shift that leaves a sliver is no match.
      if (cnt * 10 >= static_cast<std::size_t>(n) * static_cast<std::size_t>(n) * 3) {
        const double dn = static_cast<double>(cnt);
        const double vr = srr - sr * sr / dn, vc = scc - sc * sc / dn;
        if (vr > 0 && vc > 0) *zncc = (src - sr * sc / dn) / std::sqrt(vr * vc);
      }
    }
    return T;
  }
};

}  // namespace

struct GlobalRegistrar::Impl {
  Stage fm;      // Fourier-Mellin, cfg.size
  Stage search;  // exhaustive similarity search, cfg.search_size
  double log_base = 1;
  std::vector<Cplx> ref_lp_f, cur_lp_f;
  std::vector<float> mag, lp;
  std::vector<Peak> peaks;
  struct Hyp {
    Eigen::Matrix3d H;
    double rot = 0, scale = 1, coarse = -1;
    AlignResult res;
  };
  std::vector<Hyp> hyps, cand;
  KeypointDetector kp;
  KeypointSet kp_ref, kp_cur;
  std::vector<KeypointMatch> kp_matches;

  // Log-polar resampling of the high-pass emphasised magnitude spectrum of a working image (rows:
  // angle over [0, pi), columns: log radius), transformed, into f.
  void log_polar_spectrum(const Working& w, std::vector<Cplx>& f) {
    const int n = fm.ref.n, h = n / 2;
    fm.spectrum(w.plain, w.mean, w.mask, fm.buf);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        const int si = (i + h) % n, sj = (j + h) % n;  // fftshift
        mag[static_cast<std::size_t>(i * n + j)] =
            std::abs(fm.buf[static_cast<std::size_t>(si * n + sj)]) * fm.highpass[static_cast<std::size_t>(i * n + j)];
      }
    for (int a = 0; a < n; ++a) {
      const double th = kPi * a / n, ca = std::cos(th), sa = std::sin(th);
      for (int c = 0; c < n; ++c) {
        const double rho = std::pow(log_base, c);
        const double x = h + rho * ca, y = h + rho * sa;
        float v = 0;
        const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
        if (x0 >= 0 && y0 >= 0 && x0 + 1 < n && y0 + 1 < n) {
          const auto fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
          const float* r0 = mag.data() + y0 * n + x0;
          const float* r1 = r0 + n;
          v = (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
        }
        f[static_cast<std::size_t>(a * n + c)] = Cplx(v, 0);
      }
    }
    fm.fft.forward(f);
  }
};

GlobalRegistrar::GlobalRegistrar() : impl_(std::make_unique<Impl>()) {}

void GlobalRegistrar::set_plane(const Intrinsics& cam, const PlaneDepth& plane) {
  cam_ = cam;
  plane_ = plane;
  has_plane_ = true;
}

bool GlobalRegistrar::plausible(const Eigen::Matrix3d& H) const {
  if (!has_plane_) return true;
  return plane_inconsistency(H, cam_, plane_) <= cfg_.max_plane_inconsistency;
}

GlobalRegistrar::~GlobalRegistrar() = default;

Status GlobalRegistrar::configure(const RegistrationConfig& cfg, const AlignConfig& align) {
  auto pow2 = [](int v) { return v >= 16 && (v & (v - 1)) == 0; };
  if (!pow2(cfg.size) || !pow2(cfg.search_size)) return bad_input("registration: sizes must be powers of two >= 16");
  if (cfg.peaks < 1 || cfg.keep < 1 || cfg.search_keep < 1) return bad_input("registration: counts must be >= 1");
  if (cfg.search_step_deg <= 0 || cfg.search_scales < 1) return bad_input("registration: bad search grid");
  cfg_ = cfg;
  return aligner_.configure(align);
}

Status GlobalRegistrar::set_reference(ConstImageView ref, const Mask* valid) {
  if (auto st = aligner_.set_reference(ref, valid); !st) return st;
  Impl& m = *impl_;
  auto fit = [&](int want) {
    int n = 16;
    while (n * 2 <= std::min({want, ref.width, ref.height})) n *= 2;
    return n;
  };
  m.fm.place(aligner_.reference(), fit(cfg_.size));
  m.search.place(aligner_.reference(), fit(cfg_.search_size));
  m.fm.ref.sample_from(aligner_.reference());
  m.search.ref.sample_from(aligner_.reference());
  const int n = m.fm.ref.n;
  m.log_base = std::exp(std::log(0.5 * n) / n);
  const auto nn = static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
  m.mag.resize(nn);
  m.ref_lp_f.resize(nn);
  m.cur_lp_f.resize(nn);
  m.log_polar_spectrum(m.fm.ref, m.ref_lp_f);
  m.kp_ref.points.clear();
  m.kp_ref.descriptors.clear();
  if (cfg_.keypoints && std::min(ref.width, ref.height) >= cfg_.keypoint.min_side) {
    m.kp.configure(cfg_.keypoint);
    if (auto st = m.kp.detect(ref, valid, m.kp_ref); !st) return st;
  }
  return ok_status();
}

// Refines hypotheses [first, end) of m.hyps down to the verification level, then the best `keep`
// to the finest; leaves them sorted best first.
Status GlobalRegistrar::refine(std::size_t first, int verify_level) {
  Impl& m = *impl_;
  auto score = [](const Impl::Hyp& h) { return h.res.ok ? h.res.zncc : -2.0; };
  // In the order given (Fourier-Mellin peaks strongest first); a hypothesis that already matches
  // almost perfectly at the verification level ends the coarse round (the rest stay unrefined).
  for (std::size_t k = first; k < m.hyps.size(); ++k) {
    Impl::Hyp& h = m.hyps[k];
    if (auto st = aligner_.align(h.H, aligner_.levels() - 1, h.res, verify_level); !st) return st;
    if (h.res.ok && !plausible(h.res.H)) {
      h.res.ok = false;
      h.res.failure = "plane";
    }
    if (h.res.ok && h.res.zncc >= cfg_.good_enough_zncc) {
      for (std::size_t j = k + 1; j < m.hyps.size(); ++j) m.hyps[j].res.failure = "not tried";
      break;
    }
  }
  auto by_score = [&](const Impl::Hyp& a, const Impl::Hyp& b) { return score(a) > score(b); };
  std::sort(m.hyps.begin(), m.hyps.end(), by_score);
  const std::size_t keep = std::min(m.hyps.size(), static_cast<std::size_t>(cfg_.keep));
  for (std::size_t k = 0; k < keep; ++k) {
    Impl::Hyp& h = m.hyps[k];
    if (!h.res.ok) continue;
    if (auto st = aligner_.align(h.res.H, verify_level, h.res); !st) return st;
    if (h.res.ok && !plausible(h.res.H)) {
      h.res.ok = false;
      h.res.failure = "plane";
    }
  }
  std::sort(m.hyps.begin(), m.hyps.end(), by_score);
  return ok_status();
}

Status GlobalRegistrar::register_image(ConstImageView cur, const Mask* valid, RegistrationResult& out) {
  out.tried.clear();  // keeps its capacity: no allocation once warmed up
  {
    std::vector<RegistrationResult::Tried> keep_capacity;
    keep_capacity.swap(out.tried);
    out = RegistrationResult{};
    out.tried.swap(keep_capacity);
  }
  if (auto st = aligner_.set_current(cur, valid); !st) return st;
  Impl& m = *impl_;
  const int n = m.fm.ref.n;
  m.fm.set_current(aligner_.current());
  m.log_polar_spectrum(m.fm.cur, m.cur_lp_f);
  // Rotation and scale: the current log-polar spectrum is the reference's shifted by (theta, -log s).
  m.fm.phase_correlate(m.cur_lp_f, m.ref_lp_f);
  top_peaks(m.fm.corr, n, cfg_.peaks, m.peaks);
  int verify_level = 0;
  while (verify_level + 1 < aligner_.levels() &&
         std::min(aligner_.reference().image(verify_level + 1).width(),
                  aligner_.reference().image(verify_level + 1).height()) >= cfg_.verify_level_side)
    ++verify_level;

  // 1. Fourier-Mellin: each peak as theta and theta + 180 degrees (the magnitude spectrum is
  // symmetric), its translation by phase correlation.
  m.hyps.clear();
  for (const Peak& pk : m.peaks) {
    const double scale = std::pow(m.log_base, -signed_shift(pk.j, n));
    if (scale < cfg_.min_scale || scale > 1 / cfg_.min_scale) continue;
    for (int flip = 0; flip < 2; ++flip) {
      Impl::Hyp h;
      h.rot = kPi * signed_shift(pk.i, n) / n + flip * kPi;
      h.scale = scale;
      const Eigen::Matrix3d S = similarity(h.rot, scale, n);
      h.H = m.fm.ref.A * m.fm.translation(S, nullptr) * S * m.fm.ref.A.inverse();
      m.hyps.push_back(h);
    }
  }
  if (auto st = refine(0, verify_level); !st) return st;
  out.hypotheses = static_cast<int>(m.hyps.size());
  auto accepted = [&] { return !m.hyps.empty() && m.hyps.front().res.ok && m.hyps.front().res.zncc >= cfg_.min_zncc; };

  // 2. Where no Fourier-Mellin hypothesis verifies (tilted or shifted views: recipes' and our
  // measurements agree that the log-polar peak is then often wrong), an exhaustive similarity
  // search on small images: every rotation step and scale, its translation by phase correlation,
  // ranked by the ZNCC of the overlap; the best few refined as above.
  if (!accepted()) {
    const int ns = m.search.ref.n;
    m.search.set_current(aligner_.current());
    m.cand.clear();
    const int rots = static_cast<int>(std::lround(360.0 / cfg_.search_step_deg));
    for (int si = 0; si < cfg_.search_scales; ++si) {
      const double t = cfg_.search_scales == 1 ? 0.5 : static_cast<double>(si) / (cfg_.search_scales - 1);
      const double scale = std::exp(std::log(cfg_.min_scale) * (1 - 2 * t));
      for (int r = 0; r < rots; ++r) {
        Impl::Hyp h;
        h.rot = 2 * kPi * r / rots;
        h.scale = scale;
        const Eigen::Matrix3d S = similarity(h.rot, scale, ns);
        const Eigen::Matrix3d T = m.search.translation(S, &h.coarse);
        h.H = m.search.ref.A * T * S * m.search.ref.A.inverse();
        m.cand.push_back(h);
      }
    }
    const std::size_t keep = std::min(m.cand.size(), static_cast<std::size_t>(cfg_.search_keep));
    std::partial_sort(m.cand.begin(), m.cand.begin() + static_cast<std::ptrdiff_t>(keep), m.cand.end(),
                      [](const Impl::Hyp& a, const Impl::Hyp& b) { return a.coarse > b.coarse; });
    const std::size_t first = m.hyps.size();
    m.hyps.insert(m.hyps.end(), m.cand.begin(), m.cand.begin() + static_cast<std::ptrdiff_t>(keep));
    if (auto st = refine(first, verify_level); !st) return st;
    out.hypotheses += static_cast<int>(keep);
    out.searched = true;
  }
  // 3. Where neither verifies (a strongly oblique or partly overlapping view): the homography of
  // the matched keypoints, refined as the others.
  if (!accepted() && cfg_.keypoints && !m.kp_ref.points.empty()) {
    if (auto st = m.kp.detect(cur, valid, m.kp_cur); !st) return st;
    match_keypoints(m.kp_ref, m.kp_cur, cfg_.keypoint, m.kp_matches);
    const HomographyEstimate e = estimate_homography(m.kp_ref, m.kp_cur, m.kp_matches, cfg_.keypoint);
    out.keypoint_stage = true;
    out.keypoint_matches = e.matches;
    out.keypoint_inliers = e.inliers;
    if (e.ok) {
      Impl::Hyp h;
      h.H = e.H;
      const std::size_t first = m.hyps.size();
      m.hyps.push_back(h);
      if (auto st = refine(first, verify_level); !st) return st;
      ++out.hypotheses;
    }
  }
  for (std::size_t k = 0; k < m.hyps.size(); ++k)
    out.tried.push_back({rad2deg(m.hyps[k].rot), m.hyps[k].scale, m.hyps[k].res.ok ? m.hyps[k].res.zncc : -2,
                         k < static_cast<std::size_t>(cfg_.keep), m.hyps[k].res.failure,
                         has_plane_ ? plane_inconsistency(m.hyps[k].res.H, cam_, plane_) : 0.0});
  if (m.hyps.empty()) return ok_status();
  const Impl::Hyp& best = m.hyps.front();
  out.best = best.res;
  out.rotation_deg = rad2deg(best.rot);
  out.scale = best.scale;
  out.accepted = accepted();
  return ok_status();
}

// ---------------------------------------------------------------------------------------------
// Pose <-> homography over the known plane

Eigen::Matrix3d homography_from_pose(const Pose& cMcd, const Intrinsics& cam, const PlaneDepth& plane) {
  Eigen::Matrix3d K;
  K << cam.px, 0, cam.u0, 0, cam.py, cam.v0, 0, 0, 1;
  const Eigen::Matrix3d G = cMcd.linear() + cMcd.translation() * plane.normal.transpose() / plane.distance;
  return K * G * K.inverse();
}

namespace {
// The plane's two in-plane directions u1, u2 (n^T u = 0).
void plane_axes(const Eigen::Vector3d& n, Eigen::Vector3d& u1, Eigen::Vector3d& u2) {
  const Eigen::Vector3d any = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  u1 = n.cross(any).normalized();
  u2 = n.cross(u1);
}
}  // namespace

double plane_inconsistency(const Eigen::Matrix3d& H, const Intrinsics& cam, const PlaneDepth& plane) {
  Eigen::Matrix3d K;
  K << cam.px, 0, cam.u0, 0, cam.py, cam.v0, 0, 0, 1;
  const Eigen::Matrix3d G = K.inverse() * H * K;
  Eigen::Vector3d u1, u2;
  plane_axes(plane.normal.normalized(), u1, u2);
  const Eigen::Vector3d g1 = G * u1, g2 = G * u2;
  const double a = g1.norm(), b = g2.norm();
  if (!(a > 1e-12 && b > 1e-12)) return 1e9;
  return std::max(std::abs(a / b - 1), std::abs(g1.dot(g2)) / (a * b));
}

Result<Pose> pose_from_homography(const Eigen::Matrix3d& H, const Intrinsics& cam, const PlaneDepth& plane) {
  Eigen::Matrix3d K;
  K << cam.px, 0, cam.u0, 0, cam.py, cam.v0, 0, 0, 1;
  Eigen::Matrix3d G = K.inverse() * H * K;
  // G ~ R + t n^T / d up to scale: on the plane's directions u (n^T u = 0) G u = s R u.
  const Eigen::Vector3d n = plane.normal.normalized();
  Eigen::Vector3d u1, u2;
  plane_axes(n, u1, u2);
  const Eigen::Vector3d g1 = G * u1, g2 = G * u2;
  double s = 0.5 * (g1.norm() + g2.norm());
  if (!(s > 1e-12) || !std::isfinite(s)) return bad_input("homography: degenerate");
  // The sign: points in front of both cameras (G n has a positive component along R n).
  Eigen::Matrix3d M;
  M.col(0) = g1 / s;
  M.col(1) = g2 / s;
  M.col(2) = M.col(0).cross(M.col(1));
  // Nearest rotation to [R u1, R u2, R n] (SVD), then R = M [u1 u2 n]^T.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d Rm = svd.matrixU() * svd.matrixV().transpose();
  if (Rm.determinant() < 0) {
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) *= -1;
    Rm = U * svd.matrixV().transpose();
  }
  Eigen::Matrix3d B;
  B.col(0) = u1;
  B.col(1) = u2;
  B.col(2) = n;
  Eigen::Matrix3d R = Rm * B.transpose();
  Eigen::Vector3d t = (G * n / s - R * n) * plane.distance;
  // H and -H are the same homography: the plane must lie in front of the current camera
  // (a plane point on the desired optical axis, X* = (0, 0, d / n_z), maps to positive depth).
  const Eigen::Vector3d Xd(0, 0, plane.distance / std::max(n.z(), 1e-9));
  if ((R * Xd + t).z() <= 0) {
    s = -s;
    M.col(0) = -M.col(0);
    M.col(1) = -M.col(1);
    M.col(2) = M.col(0).cross(M.col(1));
    Eigen::JacobiSVD<Eigen::Matrix3d> svd2(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Rm = svd2.matrixU() * svd2.matrixV().transpose();
    R = Rm * B.transpose();
    t = (G * n / s - R * n) * plane.distance;
  }
  Pose p = Pose::Identity();
  p.linear() = R;
  p.translation() = t;
  return p;
}

}  // namespace msvs
