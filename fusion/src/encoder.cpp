#include "msvs/fusion/encoder.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Core>
#include <cstring>

#include "float_kernels.hpp"
#include "msvs/fusion/gradient.hpp"

namespace msvs {

namespace {
const std::vector<float>& T(const EncoderWeights& w, const std::string& name) { return w.tensors.at(name).data; }

// [out][in] -> [in][out] so the inner loop runs over contiguous outputs.
std::vector<float> transpose(const std::vector<float>& m, int out, int in) {
  std::vector<float> t(m.size());
  const auto uo = static_cast<std::size_t>(out);
  const auto ui = static_cast<std::size_t>(in);
  for (std::size_t o = 0; o < uo; ++o)
    for (std::size_t i = 0; i < ui; ++i) t[i * uo + o] = m[o * ui + i];
  return t;
}
// erf(x) by Abramowitz & Stegun 7.1.26 (|error| <= 1.5e-7) with a Cephes-style exp, on 8 lanes
// of GCC's portable vector extension: std::erf per element was 60 % of the encoder's time.
using v8f = float __attribute__((vector_size(32)));
using v8i = std::int32_t __attribute__((vector_size(32)));

inline v8f vexp(v8f x) {
  x = x < -87.0F ? -87.0F : x;
  x = x > 88.0F ? 88.0F : x;
  const v8f fx = x * 1.44269504088896341F;
  v8f n = __builtin_convertvector(__builtin_convertvector(fx + (fx >= 0 ? 0.5F : -0.5F), v8i), v8f);
  const v8f r = x - n * 0.693359375F + n * 2.12194440e-4F;
  v8f p = 1.9875691500E-4F * r + 1.3981999507E-3F;
  p = p * r + 8.3334519073E-3F;
  p = p * r + 4.1665795894E-2F;
  p = p * r + 1.6666665459E-1F;
  p = p * r + 5.0000001201E-1F;
  p = p * r * r + r + 1.0F;
  const v8i e = (__builtin_convertvector(n, v8i) + 127) << 23;
  v8f scale;
  std::memcpy(&scale, &e, sizeof scale);
  return p * scale;
}

inline v8f verf(v8f x) {
  const v8f sgn = x < 0 ? -1.0F : 1.0F;
  const v8f a = x * sgn;
  const v8f t = 1.0F / (1.0F + 0.3275911F * a);
  v8f y = 1.061405429F * t - 1.453152027F;
  y = y * t + 1.421413741F;
  y = y * t - 0.284496736F;
  y = y * t + 0.254829592F;
  y = 1.0F - y * t * vexp(-a * a);
  return sgn * y;
}

// GELU (exact form, erf) in place over n floats.
void gelu(float* v, std::size_t n) {
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    v8f x;
    std::memcpy(&x, v + i, sizeof x);
    x = 0.5F * x * (1.0F + verf(x * 0.70710678118654752F));
    std::memcpy(v + i, &x, sizeof x);
  }
  for (; i < n; ++i) v[i] = 0.5F * v[i] * (1.0F + std::erf(v[i] * 0.70710678118654752F));
}

}  // namespace

namespace floatk {
struct State {
  Net net;
  Scratch scratch;
};
}  // namespace floatk

FloatEncoder::FloatEncoder() = default;
FloatEncoder::~FloatEncoder() = default;
FloatEncoder::FloatEncoder(FloatEncoder&&) noexcept = default;
FloatEncoder& FloatEncoder::operator=(FloatEncoder&&) noexcept = default;

SimdLevel FloatEncoder::level() const {
  if (level_ == SimdLevel::kAvx512 && w_.width == 16 && floatk::avx512_available()) return SimdLevel::kAvx512;
  return best_simd_level() == SimdLevel::kNeon ? SimdLevel::kNeon : SimdLevel::kAvx2;
}

Status FloatEncoder::load(const EncoderWeights& w) {
  // parse_weights has checked every shape; a hand-built EncoderWeights is checked here.
  for (const auto& [name, shape] : w.expected_shapes()) {
    const auto it = w.tensors.find(name);
    if (it == w.tensors.end() || it->second.shape != shape || it->second.data.size() != it->second.count())
      return bad_input("encoder: tensor '" + name + "' missing or of the wrong shape");
  }
  if (w.dw_kernel != 7 || w.expansion != 4) return bad_input("encoder: only 7x7 depthwise, expansion 4 supported");
  w_ = w;
  const int C = w.channels;
  const int Wd = w.width;
  const int E = w.expansion * Wd;
  // stem [Wd][C][3][3] -> [ky][kx][c][o]
  const auto& st = T(w, "stem.weight");
  stem_.assign(st.size(), 0);
  for (int o = 0; o < Wd; ++o)
    for (int c = 0; c < C; ++c)
      for (int k = 0; k < 9; ++k)
        stem_[static_cast<std::size_t>((k * C + c) * Wd + o)] = st[static_cast<std::size_t>((o * C + c) * 9 + k)];
  stem_b_ = T(w, "stem.bias");
  blocks_.clear();
  for (int b = 0; b < w.blocks; ++b) {
    const std::string p = "blocks." + std::to_string(b) + ".";
    Block blk;
    // dw [Wd][1][7][7] -> [k][c]
    const auto& dw = T(w, p + "dw.weight");
    blk.dw.assign(dw.size(), 0);
    for (int c = 0; c < Wd; ++c)
      for (int k = 0; k < 49; ++k)
        blk.dw[static_cast<std::size_t>(k * Wd + c)] = dw[static_cast<std::size_t>(c * 49 + k)];
    blk.dw_b = T(w, p + "dw.bias");
    blk.ln_w = T(w, p + "ln.weight");
    blk.ln_b = T(w, p + "ln.bias");
    blk.pw1_t = transpose(T(w, p + "pw1.weight"), E, Wd);
    blk.pw1_b = T(w, p + "pw1.bias");
    blk.pw2_t = transpose(T(w, p + "pw2.weight"), Wd, E);
    blk.pw2_b = T(w, p + "pw2.bias");
    blk.gamma = T(w, p + "gamma");
    blocks_.push_back(std::move(blk));
  }
  proj_ = T(w, "proj.weight");
  proj_b_ = T(w, "proj.bias")[0];
  fast_ = std::make_unique<floatk::State>();
  floatk::Net& n = fast_->net;
  n.C = C;
  n.in_mean = w_.in_mean.data();
  n.in_scale = w_.in_scale.data();
  n.stem = stem_.data();
  n.stem_b = stem_b_.data();
  for (const Block& b : blocks_)
    n.blocks.push_back({b.dw.data(), b.dw_b.data(), b.ln_w.data(), b.ln_b.data(), b.pw1_t.data(), b.pw1_b.data(),
                        b.pw2_t.data(), b.pw2_b.data(), b.gamma.data()});
  n.proj = proj_.data();
  n.proj_b = proj_b_;
  n.ln_eps = w_.ln_eps;
  return ok_status();
}

void FloatEncoder::probe(int stage, std::size_t first, const float* d, int per, std::size_t np) const {
  if (probe_.on()) probe_.fn(probe_.ctx, stage, first, d, per, np);
}

// Normalised input, channels-last, then the stem: 3x3, zero padding. Per kernel tap, the x range
// that stays inside the image is computed once, so the inner loops have no bounds checks.
void FloatEncoder::run_stem(const float* in, int W, int H) {
  using std::size_t;
  const auto uC = static_cast<size_t>(w_.channels);
  const auto uW = static_cast<size_t>(W);
  const auto uWd = static_cast<size_t>(w_.width);
  const size_t n = uW * static_cast<size_t>(H);
  inp_.resize(n * uC);
  parallel_for(pool_, H, [&](int y0, int y1) {
    for (size_t c = 0; c < uC; ++c)
      for (size_t p = static_cast<size_t>(y0) * uW; p < static_cast<size_t>(y1) * uW; ++p)
        inp_[p * uC + c] = (in[c * n + p] - w_.in_mean[c]) * w_.in_scale[c];
  });
  probe(0, 0, inp_.data(), w_.channels, n);
  parallel_for(pool_, H, [&](int ya, int yb) {
    for (int y = ya; y < yb; ++y) {
      float* orow = act_.data() + static_cast<size_t>(y) * uW * uWd;
      for (size_t x = 0; x < uW; ++x) std::copy(stem_b_.begin(), stem_b_.end(), orow + x * uWd);
      for (int ky = 0; ky < 3; ++ky) {
        const int yy = y + ky - 1;
        if (yy < 0 || yy >= H) continue;
        const float* irow = inp_.data() + static_cast<size_t>(yy) * uW * uC;
        for (int kx = 0; kx < 3; ++kx) {
          const int x0 = std::max(0, 1 - kx);
          const int x1 = std::min(W, W + 1 - kx);
          const float* wk = stem_.data() + static_cast<size_t>(ky * 3 + kx) * uC * uWd;
          for (int x = x0; x < x1; ++x) {
            const float* iv = irow + static_cast<size_t>(x + kx - 1) * uC;
            float* o = orow + static_cast<size_t>(x) * uWd;
            for (size_t c = 0; c < uC; ++c) {
              const float v = iv[c];
              const float* wc = wk + c * uWd;
              for (size_t k = 0; k < uWd; ++k) o[k] += v * wc[k];
            }
          }
        }
      }
    }
  });
  probe(1, 0, act_.data(), w_.width, n);
}

// Depthwise 7x7 of act_ into tmp_, zero padding; per tap the in-image x range, no per-pixel checks.
void FloatEncoder::run_depthwise(const Block& b, int W, int H) {
  using std::size_t;
  const auto uW = static_cast<size_t>(W);
  const auto uWd = static_cast<size_t>(w_.width);
  parallel_for(pool_, H, [&](int ya, int yb) {
    for (int y = ya; y < yb; ++y) {
      float* orow = tmp_.data() + static_cast<size_t>(y) * uW * uWd;
      for (size_t x = 0; x < uW; ++x) std::copy(b.dw_b.begin(), b.dw_b.end(), orow + x * uWd);
      for (int ky = 0; ky < 7; ++ky) {
        const int yy = y + ky - 3;
        if (yy < 0 || yy >= H) continue;
        const float* arow = act_.data() + static_cast<size_t>(yy) * uW * uWd;
        for (int kx = 0; kx < 7; ++kx) {
          const int x0 = std::max(0, 3 - kx);
          const int x1 = std::min(W, W + 3 - kx);
          const float* wk = b.dw.data() + static_cast<size_t>(ky * 7 + kx) * uWd;
          for (int x = x0; x < x1; ++x) {
            const float* a = arow + static_cast<size_t>(x + kx - 3) * uWd;
            float* o = orow + static_cast<size_t>(x) * uWd;
            for (size_t k = 0; k < uWd; ++k) o[k] += a[k] * wk[k];
          }
        }
      }
    }
  });
}

// Per tile of pixels: LayerNorm over channels, 1x1 up, GELU (exact), 1x1 down, layer scale,
// residual. The tile's 4W expansion (kTile x 4W floats) stays in cache; the two 1x1 layers are
// small matrix products (Eigen).
void FloatEncoder::run_mlp(const Block& b, int bi, std::size_t n) {
  using std::size_t;
  const auto uWd = static_cast<size_t>(w_.width);
  const auto uE = static_cast<size_t>(w_.expansion) * uWd;
  using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const RowMat> w1(b.pw1_t.data(), static_cast<Eigen::Index>(uWd), static_cast<Eigen::Index>(uE));
  const Eigen::Map<const RowMat> w2(b.pw2_t.data(), static_cast<Eigen::Index>(uE), static_cast<Eigen::Index>(uWd));
  const Eigen::Map<const Eigen::RowVectorXf> b1(b.pw1_b.data(), static_cast<Eigen::Index>(uE));
  const Eigen::Map<const Eigen::RowVectorXf> b2(b.pw2_b.data(), static_cast<Eigen::Index>(uWd));
  const Eigen::Map<const Eigen::RowVectorXf> gam(b.gamma.data(), static_cast<Eigen::Index>(uWd));
  constexpr std::size_t kTile = 128;
  const int nw = pool_ != nullptr ? pool_->workers() : 1;
  hid_.resize(static_cast<size_t>(nw) * kTile * uE);  // one tile buffer per worker
  const size_t tiles = (n + kTile - 1) / kTile;
  parallel_for(pool_, nw, [&](int wa, int wb) {
    for (int wi = wa; wi < wb; ++wi) {
      float* hid = hid_.data() + static_cast<size_t>(wi) * kTile * uE;
      for (size_t ti = tiles * static_cast<size_t>(wi) / static_cast<size_t>(nw);
           ti < tiles * static_cast<size_t>(wi + 1) / static_cast<size_t>(nw); ++ti) {
        const std::size_t p0 = ti * kTile;
        const std::size_t np = std::min(kTile, n - p0);
        float* d0 = tmp_.data() + p0 * uWd;
        for (std::size_t q = 0; q < np; ++q) {
          float* d = d0 + q * uWd;
          float mean = 0;
          for (size_t k = 0; k < uWd; ++k) mean += d[k];
          mean /= static_cast<float>(uWd);
          float var = 0;
          for (size_t k = 0; k < uWd; ++k) var += (d[k] - mean) * (d[k] - mean);
          var /= static_cast<float>(uWd);
          const float inv = 1.0F / std::sqrt(var + w_.ln_eps);
          for (size_t k = 0; k < uWd; ++k) d[k] = (d[k] - mean) * inv * b.ln_w[k] + b.ln_b[k];
        }
        probe(3 + 4 * bi, p0, d0, w_.width, np);
        const auto rows = static_cast<Eigen::Index>(np);
        Eigen::Map<RowMat> X(d0, rows, static_cast<Eigen::Index>(uWd));
        Eigen::Map<RowMat> Hd(hid, rows, static_cast<Eigen::Index>(uE));
        Hd.noalias() = X * w1;
        Hd.rowwise() += b1;
        probe(4 + 4 * bi, p0, hid, static_cast<int>(uE), np);
        gelu(hid, np * uE);
        X.noalias() = Hd * w2;  // the LayerNorm output is no longer needed
        X.rowwise() += b2;
        Eigen::Map<RowMat> A(act_.data() + p0 * uWd, rows, static_cast<Eigen::Index>(uWd));
        A += (X.array().rowwise() * gam.array()).matrix();
      }
    }
  });
}

Status FloatEncoder::run(const float* in, int C, int W, int H, Image& out) {
  if (stem_.empty()) return bad_input("encoder: no weights loaded");
  if (C != w_.channels)
    return bad_input("encoder: cube has " + std::to_string(C) + " bands, the model takes " +
                     std::to_string(w_.channels));
  if (!probe_.on() && level() == SimdLevel::kAvx512 && fast_) {
    out.resize(W, H);
    if (floatk::run_avx512_w16(fast_->net, in, W, H, out.data(), fast_->scratch, pool_, hook_)) return ok_status();
  }
  ParallelFor* const saved_pool = pool_;
  if (probe_.on()) pool_ = nullptr;
  struct Restore {
    ParallelFor*& p;
    ParallelFor* v;
    ~Restore() { p = v; }
  } restore{pool_, saved_pool};
  const auto uWd = static_cast<std::size_t>(w_.width);
  const std::size_t n = static_cast<std::size_t>(W) * static_cast<std::size_t>(H);
  act_.resize(n * uWd);
  tmp_.resize(n * uWd);
  out.resize(W, H);
  run_stem(in, W, H);
  int bi = 0;
  for (const Block& b : blocks_) {
    run_depthwise(b, W, H);
    probe(2 + 4 * bi, 0, tmp_.data(), w_.width, n);
    run_mlp(b, bi, n);
    probe(5 + 4 * bi, 0, act_.data(), w_.width, n);
    ++bi;
  }
  // Projection to one channel.
  parallel_for(pool_, H, [&](int ya, int yb) {
    for (std::size_t p = static_cast<std::size_t>(ya) * static_cast<std::size_t>(W);
         p < static_cast<std::size_t>(yb) * static_cast<std::size_t>(W); ++p) {
      const float* a = act_.data() + p * uWd;
      float s = proj_b_;
      for (std::size_t k = 0; k < uWd; ++k) s += a[k] * proj_[k];
      out.data()[p] = s;
    }
  });
  return ok_status();
}

namespace {
bool want_fixed(const EncoderWeights& w, EncoderEngine e) {
  return e == EncoderEngine::kFixed || (e == EncoderEngine::kAuto && w.tensors.count("quant.absmax") != 0);
}
}  // namespace

Result<std::unique_ptr<LearnedFusion>> LearnedFusion::create(const EncoderWeights& w, EncoderEngine e) {
  if (w.kind != EncoderKind::kImage) return bad_input("lb: weights are a gradient encoder, not the image encoder");
  auto f = std::make_unique<LearnedFusion>();
  if (auto st = f->enc_.load(w); !st) return st.error();
  f->use_fixed_ = want_fixed(w, e);
  if (f->use_fixed_) {
    if (auto st = f->fixed_.load(w); !st) return st.error();
  }
  return f;
}

Status LearnedFusion::fuse(const Cube& cube, Image& out) {
  if (auto st = use_fixed_ ? fixed_.run(cube, out) : enc_.run(cube, out); !st) return st;
  const float off = enc_.weights().out_offset;
  const float sc = enc_.weights().out_scale;
  for (std::size_t i = 0; i < out.size(); ++i) out.data()[i] = (out.data()[i] - off) * sc;
  return ok_status();
}

Result<std::unique_ptr<GradientEncoders>> GradientEncoders::create(const EncoderWeights& gx, const EncoderWeights& gy,
                                                                   EncoderEngine e) {
  if (gx.kind != EncoderKind::kGradX || gy.kind != EncoderKind::kGradY)
    return bad_input("gradient encoders: need a horizontal (gradx) and a vertical (grady) encoder");
  auto g = std::make_unique<GradientEncoders>();
  if (auto st = g->ex_.load(gx); !st) return st.error();
  if (auto st = g->ey_.load(gy); !st) return st.error();
  g->use_fixed_ = want_fixed(gx, e) && want_fixed(gy, e);
  if (g->use_fixed_) {
    if (auto st = g->qx_.load(gx); !st) return st.error();
    if (auto st = g->qy_.load(gy); !st) return st.error();
  }
  return g;
}

Status GradientEncoders::gradients(const Cube& cube, Image& gu, Image& gv) {
  for (int k = 0; k < 2; ++k) {
    band_derivatives(cube, k == 0, dcube_);
    Image& out = k == 0 ? gu : gv;
    FloatEncoder& e = k == 0 ? ex_ : ey_;
    FixedEncoder& q = k == 0 ? qx_ : qy_;
    if (auto st = use_fixed_ ? q.run(dcube_, out) : e.run(dcube_, out); !st) return st;
    const float off = e.weights().out_offset;
    const float sc = e.weights().out_scale;
    for (std::size_t i = 0; i < out.size(); ++i) out.data()[i] = (out.data()[i] - off) * sc;
  }
  return ok_status();
}

}  // namespace msvs
