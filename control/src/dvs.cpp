#include "msvs/control/dvs.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstring>

namespace msvs {

namespace {

// Dot product with 8 independent partial sums: vectorises without -ffast-math.
float dot(const float* a, const float* b, int n) {
  float acc[8] = {};
  int i = 0;
  for (; i + 8 <= n; i += 8)
    for (int k = 0; k < 8; ++k) acc[k] += a[i + k] * b[i + k];
  float tail = 0;
  for (; i < n; ++i) tail += a[i] * b[i];
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail;
}

// H (upper triangle, 21 entries) and g from one image row of interaction rows and errors.
void accumulate(const float* const L[6], const float* e, int n, double H[21], double g[6]) {
  int k = 0;
  for (int a = 0; a < 6; ++a)
    for (int b = a; b < 6; ++b) H[k++] += static_cast<double>(dot(L[a], L[b], n));
  for (int a = 0; a < 6; ++a) g[a] += static_cast<double>(dot(L[a], e, n));
}

// Upper triangle of the 7x7 Gram matrix of seven columns of n floats, added to G. Three passes
// over the columns keep each pass's accumulators within the vector registers. Written with GCC's
// portable vector extension (8 floats: one AVX register, two NEON registers) because the
// auto-vectoriser does not see through the pair loops; no intrinsics per architecture needed.
using v8f = float __attribute__((vector_size(32)));

inline v8f load8(const float* p) {
  v8f v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store8(float* p, v8f v) { std::memcpy(p, &v, sizeof v); }
using v8u8 = unsigned char __attribute__((vector_size(8)));
inline v8f mask8(const std::uint8_t* a, const std::uint8_t* b) {
  v8u8 x;
  v8u8 y;
  std::memcpy(&x, a, 8);
  std::memcpy(&y, b, 8);
  return __builtin_convertvector(x & y & 1, v8f);
}

template <int A0, int A1>
void gram_pass(const float* const c[7], int n, Eigen::Matrix<double, 7, 7>& G) {
  constexpr std::size_t kPairs = [] {
    std::size_t p = 0;
    for (int a = A0; a < A1; ++a) p += static_cast<std::size_t>(7 - a);
    return p;
  }();
  v8f acc[kPairs] = {};
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    v8f x[7];
    for (int a = A0; a < 7; ++a) x[a] = load8(c[a] + i);
    std::size_t p = 0;
#pragma GCC unroll 28
    for (int a = A0; a < A1; ++a)
#pragma GCC unroll 7
      for (int b = a; b < 7; ++b, ++p) acc[p] += x[a] * x[b];
  }
  std::size_t p = 0;
  for (int a = A0; a < A1; ++a)
    for (int b = a; b < 7; ++b, ++p) {
      double sum = 0;
      for (int k = 0; k < 8; ++k) sum += static_cast<double>(acc[p][k]);
      for (int j = i; j < n; ++j) sum += static_cast<double>(c[a][j]) * static_cast<double>(c[b][j]);
      G(a, b) += sum;
      if (a != b) G(b, a) += sum;
    }
}

void gram7(const float* const c[7], int n, Eigen::Matrix<double, 7, 7>& G) {
  gram_pass<0, 1>(c, n, G);  // 7 sums
  gram_pass<1, 3>(c, n, G);  // 11 sums
  gram_pass<3, 7>(c, n, G);  // 10 sums
}

Mat6 unpack(const double H[21]) {
  Mat6 M;
  int k = 0;
  for (int a = 0; a < 6; ++a)
    for (int b = a; b < 6; ++b) {
      M(a, b) = H[k];
      M(b, a) = H[k];
      ++k;
    }
  return M;
}

}  // namespace

Status Dvs::configure(const DvsConfig& cfg) {
  if (cfg.cam.width <= 2 * cfg.border || cfg.cam.height <= 2 * cfg.border)
    return bad_input("dvs: image " + std::to_string(cfg.cam.width) + "x" + std::to_string(cfg.cam.height) +
                     " too small for border " + std::to_string(cfg.border));
  if (cfg.border < 3) return bad_input("dvs: border must be at least 3 (the derivative filter's radius)");
  if (!(cfg.plane.distance > 0)) return bad_input("dvs: plane distance must be > 0");
  if (!(cfg.cam.px > 0 && cfg.cam.py > 0)) return bad_input("dvs: focal lengths must be > 0");
  if (cfg.robust && cfg.interaction == InteractionAt::kDesired)
    return bad_input("dvs: robust weights need the interaction at the current image or the mean, not the desired");
  cfg_ = cfg;
  W_ = cfg.cam.width;
  H_ = cfg.cam.height;
  x_.resize(static_cast<std::size_t>(W_));
  y_.resize(static_cast<std::size_t>(H_));
  for (int u = 0; u < W_; ++u) x_[static_cast<std::size_t>(u)] = static_cast<float>((u - cfg.cam.u0) / cfg.cam.px);
  for (int v = 0; v < H_; ++v) y_[static_cast<std::size_t>(v)] = static_cast<float>((v - cfg.cam.v0) / cfg.cam.py);
  const auto n = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
  ref_.assign(n, 0.0F);
  rvalid_.assign(n, 0);
  ref_gu_.assign(n, 0.0F);
  ref_gv_.assign(n, 0.0F);
  scratch_.assign(7 * static_cast<std::size_t>(W_), 0.0F);  // row scratch (gradients, mask, error)
  block_.setZero(std::max(kBlock, W_), 8);
  Lstar_.clear();
  if (cfg.interaction == InteractionAt::kDesired) Lstar_.assign(6 * n, 0.0F);
  abs_err_.assign(cfg.robust ? n : 0, 0.0F);
  comp_.configure(cfg.photometric, cfg.photometric_window, W_, H_);
  has_ref_ = false;
  return ok_status();
}

void Dvs::row_interaction(int y, int u0, int count, const float* gu_in, const float* gv_in, float* const L[6],
                          const float* mask) const {
  const Eigen::Vector3d& nrm = cfg_.plane.normal;
  const auto yy = y_[static_cast<std::size_t>(y)];
  const auto a = static_cast<float>(nrm.x() / cfg_.plane.distance);
  const float bz = static_cast<float>((nrm.y() * static_cast<double>(yy) + nrm.z()) / cfg_.plane.distance);
  const auto px = static_cast<float>(cfg_.cam.px);
  const auto py = static_cast<float>(cfg_.cam.py);
  // Distinct, non-overlapping arrays: tell the compiler so the loop vectorises.
  const float* __restrict xs = x_.data() + u0;
  const float* __restrict gu = gu_in;
  const float* __restrict gv = gv_in;
  float* __restrict L0 = L[0];
  float* __restrict L1 = L[1];
  float* __restrict L2 = L[2];
  float* __restrict L3 = L[3];
  float* __restrict L4 = L[4];
  float* __restrict L5 = L[5];
  const float c3 = 1 + yy * yy;
  auto body = [&](auto m, auto x, auto g_u, auto g_v, auto store) {
    const auto iz = a * x + bz;
    const auto Ix = m * px * g_u;
    const auto Iy = m * py * g_v;
    store(0, Ix * iz);
    store(1, Iy * iz);
    store(2, -(x * Ix + yy * Iy) * iz);
    store(3, -x * yy * Ix - c3 * Iy);
    store(4, (1 + x * x) * Ix + x * yy * Iy);
    store(5, x * Iy - yy * Ix);
  };
  float* __restrict out[6] = {L0, L1, L2, L3, L4, L5};
  int u = 0;
  const v8f one = {1, 1, 1, 1, 1, 1, 1, 1};
  for (; u + 8 <= count; u += 8) {
    const v8f m = mask != nullptr ? load8(mask + u) : one;
    body(m, load8(xs + u), load8(gu + u), load8(gv + u), [&](int k, v8f v) { store8(out[k] + u, v); });
  }
  for (; u < count; ++u) {
    const float m = mask != nullptr ? mask[u] : 1.0F;
    body(m, xs[u], gu[u], gv[u], [&](int k, float v) { out[k][u] = v; });
  }
}

Vec6 Dvs::interaction_row(int u, int v, float gu, float gv) const {
  const float x = x_[static_cast<std::size_t>(u)];
  const float yy = y_[static_cast<std::size_t>(v)];
  const double iz = (cfg_.plane.normal.x() * static_cast<double>(x) + cfg_.plane.normal.y() * static_cast<double>(yy) +
                     cfg_.plane.normal.z()) /
                    cfg_.plane.distance;
  const double Ix = cfg_.cam.px * static_cast<double>(gu);
  const double Iy = cfg_.cam.py * static_cast<double>(gv);
  const double xd = static_cast<double>(x);
  const double yd = static_cast<double>(yy);
  Vec6 row;
  row << Ix * iz, Iy * iz, -(xd * Ix + yd * Iy) * iz, -xd * yd * Ix - (1 + yd * yd) * Iy,
      (1 + xd * xd) * Ix + xd * yd * Iy, xd * Iy - yd * Ix;
  return row;
}

Status Dvs::set_reference(ConstImageView desired, ConstImageView gu, ConstImageView gv, const Mask* valid) {
  if (desired.width != W_ || desired.height != H_ || gu.width != W_ || gv.width != W_ || gu.height != H_ ||
      gv.height != H_)
    return bad_input("dvs: reference size does not match the configured camera");
  for (int y = 0; y < H_; ++y)
    for (int x = 0; x < W_; ++x) {
      const auto i = static_cast<std::size_t>(y * W_ + x);
      const bool inside = x >= cfg_.border && x < W_ - cfg_.border && y >= cfg_.border && y < H_ - cfg_.border;
      ref_[i] = desired(y, x);
      ref_gu_[i] = gu(y, x);
      ref_gv_[i] = gv(y, x);
      rvalid_[i] = static_cast<std::uint8_t>(inside && (valid == nullptr || (*valid)(y, x) != 0));
    }
  if (cfg_.interaction == InteractionAt::kDesired) {
    std::fill(std::begin(Hstar_), std::end(Hstar_), 0.0);
    double g[6] = {};
    const std::size_t n = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
    for (int y = 0; y < H_; ++y) {
      float* L[6];
      for (int k = 0; k < 6; ++k)
        L[k] = Lstar_.data() + static_cast<std::size_t>(k) * n + static_cast<std::size_t>(y * W_);
      row_interaction(y, 0, W_, ref_gu_.data() + y * W_, ref_gv_.data() + y * W_, L, nullptr);
      for (int u = 0; u < W_; ++u)
        if (rvalid_[static_cast<std::size_t>(y * W_ + u)] == 0)
          for (auto& l : L) l[u] = 0.0F;
      float* e = scratch_.data();
      std::fill(e, e + W_, 0.0F);
      accumulate(L, e, W_, Hstar_, g);
    }
  }
  if (cfg_.photometric != Photometric::kNone) comp_.set_reference(desired, rvalid_.data());
  has_ref_ = true;
  return ok_status();
}

bool Dvs::compensate(ConstImageView& current, ConstImageView& gu, ConstImageView& gv, const Mask* valid, double& a,
                     double& b) {
  if (!comp_.apply(current, valid != nullptr ? valid->data() : nullptr, cfg_.border, norm_, a, b)) return false;
  current = ConstImageView{norm_.data(), W_, H_, W_};
  if (cfg_.interaction == InteractionAt::kDesired) return true;
  // The compensated image's gradients: the gain (or the gain field, its own gradient neglected)
  // times the current's.
  const auto np = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
  norm_gu_.resize(np);
  norm_gv_.resize(np);
  const bool field = cfg_.photometric == Photometric::kLocal;
  for (int y = 0; y < H_; ++y)
    for (int x = 0; x < W_; ++x) {
      const auto i = static_cast<std::size_t>(y * W_ + x);
      const float g = field ? comp_.gain()[i] : static_cast<float>(a);
      norm_gu_[i] = g * gu(y, x);
      norm_gv_[i] = g * gv(y, x);
    }
  gu = ConstImageView{norm_gu_.data(), W_, H_, W_};
  gv = ConstImageView{norm_gv_.data(), W_, H_, W_};
  return true;
}

Mat6 GradientNoise::step_covariance() const {
  const Eigen::LDLT<Mat6> f(H);
  const Mat6 a = f.solve(sigma_g);
  const Mat6 c = f.solve(a.transpose());
  return 0.5 * (c + c.transpose());
}

Result<GradientNoise> Dvs::gradient_noise(const Capture& a, const Capture& b, const Mask* valid, int grid) const {
  if (!has_ref_) return bad_input("dvs: no reference image");
  const bool need_grad = cfg_.interaction != InteractionAt::kDesired;
  for (const Capture* c : {&a, &b}) {
    if (c->image.width != W_ || c->image.height != H_) return bad_input("dvs: a noise capture of the wrong size");
    if (need_grad && (c->gu.width != W_ || c->gu.height != H_ || c->gv.width != W_ || c->gv.height != H_))
      return bad_input("dvs: a noise capture's gradients missing or of the wrong size");
  }
  if (grid == 0) grid = std::clamp((std::min(W_, H_) - 2 * cfg_.border) / 16, 4, 16);
  if (grid < 2) return bad_input("dvs: noise grid below 2 x 2");
  const float wc = cfg_.interaction == InteractionAt::kMean      ? 0.5F
                   : cfg_.interaction == InteractionAt::kCurrent ? 1.0F
                                                                 : 0.0F;
  auto row = [&](const Capture& c, int x, int y, std::size_t i) {
    return need_grad
               ? interaction_row(x, y, wc * c.gu(y, x) + (1 - wc) * ref_gu_[i], wc * c.gv(y, x) + (1 - wc) * ref_gv_[i])
               : interaction_row(x, y, ref_gu_[i], ref_gv_[i]);
  };
  GradientNoise out;
  const int bd = cfg_.border;
  const int iw = W_ - 2 * bd, ih = H_ - 2 * bd;  // the blocks tile the whole inside
  for (int by = 0; by < grid; ++by)
    for (int bx = 0; bx < grid; ++bx) {
      Vec6 dj = Vec6::Zero();
      int used = 0;
      for (int y = bd + by * ih / grid; y < bd + (by + 1) * ih / grid; ++y)
        for (int x = bd + bx * iw / grid; x < bd + (bx + 1) * iw / grid; ++x) {
          const auto i = static_cast<std::size_t>(y * W_ + x);
          if (rvalid_[i] == 0 || (valid != nullptr && (*valid)(y, x) == 0)) continue;
          const Vec6 la = row(a, x, y, i);
          dj += la * static_cast<double>(a.image(y, x) - ref_[i]) -
                row(b, x, y, i) * static_cast<double>(b.image(y, x) - ref_[i]);
          out.H += la * la.transpose();
          ++used;
        }
      if (used == 0) continue;
      out.sigma_g += 0.5 * dj * dj.transpose();
      ++out.blocks;
    }
  if (out.blocks < 6 || !out.sigma_g.allFinite()) return runtime_error("dvs: too few valid blocks for the noise");
  return out;
}

double photometric_sse_255(ConstImageView current, ConstImageView desired, const Mask* current_valid,
                           const Mask* desired_valid, int border) {
  double s = 0;
  for (int y = border; y < current.height - border; ++y)
    for (int x = border; x < current.width - border; ++x) {
      if ((current_valid != nullptr && (*current_valid)(y, x) == 0) ||
          (desired_valid != nullptr && (*desired_valid)(y, x) == 0))
        continue;
      const double e = 255.0 * static_cast<double>(current(y, x) - desired(y, x));
      s += e * e;
    }
  return s;
}

float Dvs::robust_scale(ConstImageView current, const Mask* valid) {
  std::size_t k = 0;
  const int b = cfg_.border;
  for (int y = b; y < H_ - b; ++y) {
    const auto row0 = static_cast<std::size_t>(y * W_);
    const float* cur = current.row(y);
    for (int u = b; u < W_ - b; ++u) {
      const std::size_t i = row0 + static_cast<std::size_t>(u);
      if (rvalid_[i] == 0 || (valid != nullptr && valid->data()[i] == 0)) continue;
      abs_err_[k++] = std::abs(cur[u] - ref_[i]);
    }
  }
  if (k == 0) return 0.0F;
  const auto mid = abs_err_.begin() + static_cast<std::ptrdiff_t>(k / 2);
  std::nth_element(abs_err_.begin(), mid, abs_err_.begin() + static_cast<std::ptrdiff_t>(k));
  // A floor keeps an exact match (a clean image at the goal) from weighing every pixel out.
  return 4.685F * 1.4826F * std::max(*mid, 1e-4F);
}

Status Dvs::step(ConstImageView current, ConstImageView gu, ConstImageView gv, const Mask* valid, int iteration,
                 double dt, DvsStep& out) {
  if (!has_ref_) return bad_input("dvs: no reference image");
  if (current.width != W_ || current.height != H_) return bad_input("dvs: image size does not match the reference");
  if (!(dt > 0)) return bad_input("dvs: dt must be > 0");
  const bool need_grad = cfg_.interaction != InteractionAt::kDesired;
  if (need_grad && (gu.width != W_ || gu.height != H_ || gv.width != W_ || gv.height != H_))
    return bad_input("dvs: current gradients missing or of the wrong size");

  out.photometric_gain = 1;
  out.photometric_bias = 0;
  out.noise_scale = 1;
  if (cfg_.photometric != Photometric::kNone &&
      !compensate(current, gu, gv, valid, out.photometric_gain, out.photometric_bias)) {
    out.velocity.setZero();
    return runtime_error("dvs: a flat image: no photometric normalisation");
  }
  if (cfg_.photometric == Photometric::kNormalised) out.noise_scale = out.photometric_gain * out.photometric_gain;
  if (cfg_.photometric == Photometric::kLocal && !comp_.gain().empty()) {
    double s2 = 0;
    for (const float g : comp_.gain()) s2 += static_cast<double>(g) * static_cast<double>(g);
    out.noise_scale = s2 / static_cast<double>(comp_.gain().size());
  }
  double Hacc[21] = {};
  double g[6] = {};
  double sse = 0;
  std::size_t used = 0;
  const std::size_t n = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
  float* e = scratch_.data() + 6 * static_cast<std::size_t>(W_);
  for (int y = cfg_.border; y < H_ - cfg_.border && cfg_.interaction == InteractionAt::kDesired; ++y) {
    const auto row0 = static_cast<std::size_t>(y * W_);
    const float* cur = current.row(y);
    const std::uint8_t* cv = valid != nullptr ? valid->data() + row0 : nullptr;
    bool any_lost = false;
    for (int u = 0; u < W_; ++u) {
      const bool ok = rvalid_[row0 + static_cast<std::size_t>(u)] != 0 && (cv == nullptr || cv[u] != 0);
      const float d = ok ? cur[u] - ref_[row0 + static_cast<std::size_t>(u)] : 0.0F;
      e[u] = d;
      sse += static_cast<double>(d) * static_cast<double>(d);
      used += ok ? 1U : 0U;
      any_lost = any_lost || (!ok && rvalid_[row0 + static_cast<std::size_t>(u)] != 0);
    }
    {
      const float* L[6];
      for (int k = 0; k < 6; ++k) L[k] = Lstar_.data() + static_cast<std::size_t>(k) * n + row0;
      for (int a = 0; a < 6; ++a) g[a] += static_cast<double>(dot(L[a], e, W_));
      if (any_lost) {
        // Pixels valid in the reference but not in this frame leave H*.
        for (int u = 0; u < W_; ++u) {
          if (rvalid_[row0 + static_cast<std::size_t>(u)] == 0 || cv == nullptr || cv[u] != 0) continue;
          int k = 0;
          for (int a = 0; a < 6; ++a)
            for (int b = a; b < 6; ++b) Hacc[k++] -= static_cast<double>(L[a][u]) * static_cast<double>(L[b][u]);
        }
      }
    }
  }
  Mat6 H = Mat6::Zero();
  if (cfg_.interaction == InteractionAt::kDesired) {
    H = unpack(Hacc) + unpack(Hstar_);
  } else {
    // L and e go into a pixel block [L0..L5 e] (column-major, kBlock rows); each full block adds
    // its 7x7 Gram matrix B^T B (H, L^T e) through Eigen's matrix product, in float within the
    // block and in double across blocks.
    Eigen::Matrix<double, 7, 7> G = Eigen::Matrix<double, 7, 7>::Zero();
    const int b = cfg_.border;
    const int cols = W_ - 2 * b;
    int pos = 0;
    auto flush = [&] {
      if (pos == 0) return;
      const float* c[7];
      for (int k = 0; k < 7; ++k) c[k] = block_.data() + static_cast<std::ptrdiff_t>(k) * kBlock;
      gram7(c, pos, G);
      pos = 0;
    };
    float* base = block_.data();
    used = 0;
    const float c = cfg_.robust ? robust_scale(current, valid) : 0.0F;
    std::size_t inliers = 0;
    v8f vused = {};  // exact: at most kBlock x rows < 2^24 per lane
    for (int y = b; y < H_ - b; ++y) {
      if (pos + cols > kBlock) flush();
      const auto row0 = static_cast<std::size_t>(y * W_ + b);
      float* L[6];
      for (int k = 0; k < 6; ++k) L[k] = base + static_cast<std::ptrdiff_t>(k) * kBlock + pos;
      float* eb = base + static_cast<std::ptrdiff_t>(6) * kBlock + pos;
      const float* cgu = gu.row(y) + b;
      const float* cgv = gv.row(y) + b;
      // Per pixel: validity as 0/1, error, and the gradients used for L (mean or current), in
      // one branch-free pass over restrict-qualified rows; then the rows of L, masked.
      float* __restrict mgu = scratch_.data();
      float* __restrict mgv = scratch_.data() + W_;
      float* __restrict mk = scratch_.data() + 2 * static_cast<std::ptrdiff_t>(W_);
      float* __restrict ebr = eb;
      const float* __restrict rgu = ref_gu_.data() + row0;
      const float* __restrict rgv = ref_gv_.data() + row0;
      const float* __restrict cur = current.row(y) + b;
      const float* __restrict ref = ref_.data() + row0;
      const std::uint8_t* __restrict rv = rvalid_.data() + row0;
      const std::uint8_t* __restrict cv = valid != nullptr ? valid->data() + row0 : rv;
      const float wc = cfg_.interaction == InteractionAt::kMean ? 0.5F : 1.0F;
      const float wr = cfg_.interaction == InteractionAt::kMean ? 0.5F : 0.0F;
      int u = 0;
      for (; u + 8 <= cols; u += 8) {
        const v8f m = mask8(rv + u, cv + u);
        store8(mk + u, m);
        store8(ebr + u, m * (load8(cur + u) - load8(ref + u)));
        store8(mgu + u, wc * load8(cgu + u) + wr * load8(rgu + u));
        store8(mgv + u, wc * load8(cgv + u) + wr * load8(rgv + u));
        vused += m;
      }
      for (; u < cols; ++u) {
        const float m = static_cast<float>(rv[u] & cv[u] & 1U);
        mk[u] = m;
        ebr[u] = m * (cur[u] - ref[u]);
        mgu[u] = wc * cgu[u] + wr * rgu[u];
        mgv[u] = wc * cgv[u] + wr * rgv[u];
        used += static_cast<std::size_t>(m);
      }
      if (c > 0)
        for (int k = 0; k < cols; ++k) {
          // sqrt of Tukey's weight on both L and e: the Gram block sums w L^T L and w L^T e.
          const float t = ebr[k] / c;
          const float sw = t * t < 1.0F ? 1.0F - t * t : 0.0F;
          inliers += sw > 0.0F && mk[k] > 0.0F ? 1U : 0U;
          mk[k] *= sw;
          ebr[k] *= sw;
        }
      row_interaction(y, b, cols, mgu, mgv, L, mk);
      pos += cols;
    }
    flush();
    H = G.topLeftCorner<6, 6>();
    for (int a2 = 0; a2 < 6; ++a2) g[a2] = G(a2, 6);
    sse = G(6, 6);
    for (int k = 0; k < 8; ++k) used += static_cast<std::size_t>(vused[k]);
    out.robust_scale = c;
    out.inlier_fraction = c > 0 && used > 0 ? static_cast<double>(inliers) / static_cast<double>(used) : 1.0;
  }
  const double mu = iteration < cfg_.mu_switch_iteration ? cfg_.mu_initial : cfg_.mu_final;
  Mat6 A = H;
  A.diagonal() += mu * H.diagonal();
  Vec6 gv6;
  for (int a = 0; a < 6; ++a) gv6(a) = g[a];
  const Vec6 delta = A.ldlt().solve(gv6);
  out.delta = delta;
  out.H = H;
  out.g = gv6;
  out.mu = mu;
  out.pixels = used;
  out.sse_255 = sse * 255.0 * 255.0;
  out.rmse = used > 0 ? std::sqrt(sse / static_cast<double>(used)) : 0.0;
  out.gain_boost = cfg_.adaptive ? cfg_.adaptive->boost(delta.cwiseAbs().maxCoeff()) : 1.0;
  if (used < 6 || !delta.allFinite()) {
    out.velocity.setZero();
    return runtime_error("dvs: degenerate step (" + std::to_string(used) + " usable pixels)");
  }
  out.velocity = -(cfg_.gain.cwiseProduct(delta)) * (out.gain_boost / dt);
  return ok_status();
}

}  // namespace msvs
