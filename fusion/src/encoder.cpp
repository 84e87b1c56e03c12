#include "msvs/fusion/encoder.hpp"

#include <algorithm>
#include <cmath>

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
}  // namespace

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
  return ok_status();
}

Status FloatEncoder::run(const float* in, int C, int W, int H, Image& out) {
  if (stem_.empty()) return bad_input("encoder: no weights loaded");
  if (C != w_.channels)
    return bad_input("encoder: cube has " + std::to_string(C) + " bands, the model takes " +
                     std::to_string(w_.channels));
  using std::size_t;
  const auto uC = static_cast<size_t>(C);
  const auto uW = static_cast<size_t>(W);
  const auto uWd = static_cast<size_t>(w_.width);
  const auto uE = static_cast<size_t>(w_.expansion) * uWd;
  const size_t n = uW * static_cast<size_t>(H);
  act_.resize(n * uWd);
  tmp_.resize(n * uWd);
  out.resize(W, H);
  auto at = [&](std::vector<float>& v, int y, int x) {
    return v.data() + (static_cast<size_t>(y) * uW + static_cast<size_t>(x)) * uWd;
  };
  // Stem: 3x3, zero padding, on the normalised input.
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float* o = at(act_, y, x);
      std::copy(stem_b_.begin(), stem_b_.end(), o);
      for (int ky = 0; ky < 3; ++ky) {
        const int yy = y + ky - 1;
        if (yy < 0 || yy >= H) continue;
        for (int kx = 0; kx < 3; ++kx) {
          const int xx = x + kx - 1;
          if (xx < 0 || xx >= W) continue;
          const float* wk = stem_.data() + static_cast<size_t>(ky * 3 + kx) * uC * uWd;
          const size_t pix = static_cast<size_t>(yy) * uW + static_cast<size_t>(xx);
          for (size_t c = 0; c < uC; ++c) {
            const float v = (in[c * n + pix] - w_.in_mean[c]) * w_.in_scale[c];
            const float* wc = wk + c * uWd;
            for (size_t k = 0; k < uWd; ++k) o[k] += v * wc[k];
          }
        }
      }
    }
  std::vector<float> t(uWd);
  std::vector<float> h(uE);
  for (const Block& b : blocks_) {
    // Depthwise 7x7, zero padding.
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        float* o = at(tmp_, y, x);
        std::copy(b.dw_b.begin(), b.dw_b.end(), o);
        for (int ky = 0; ky < 7; ++ky) {
          const int yy = y + ky - 3;
          if (yy < 0 || yy >= H) continue;
          for (int kx = 0; kx < 7; ++kx) {
            const int xx = x + kx - 3;
            if (xx < 0 || xx >= W) continue;
            const float* a = at(act_, yy, xx);
            const float* wk = b.dw.data() + static_cast<size_t>(ky * 7 + kx) * uWd;
            for (size_t k = 0; k < uWd; ++k) o[k] += a[k] * wk[k];
          }
        }
      }
    // Per pixel: LayerNorm over channels, 1x1 up, GELU (exact, erf), 1x1 down, scale, residual.
    for (size_t p = 0; p < n; ++p) {
      const float* d = tmp_.data() + p * uWd;
      float mean = 0;
      for (size_t k = 0; k < uWd; ++k) mean += d[k];
      mean /= static_cast<float>(uWd);
      float var = 0;
      for (size_t k = 0; k < uWd; ++k) var += (d[k] - mean) * (d[k] - mean);
      var /= static_cast<float>(uWd);
      const float inv = 1.0F / std::sqrt(var + w_.ln_eps);
      for (size_t k = 0; k < uWd; ++k) t[k] = (d[k] - mean) * inv * b.ln_w[k] + b.ln_b[k];
      std::copy(b.pw1_b.begin(), b.pw1_b.end(), h.begin());
      for (size_t i = 0; i < uWd; ++i) {
        const float v = t[i];
        const float* wr = b.pw1_t.data() + i * uE;
        for (size_t o = 0; o < uE; ++o) h[o] += v * wr[o];
      }
      for (auto& v : h) v = 0.5F * v * (1.0F + std::erf(v * 0.70710678118654752F));
      float* a = act_.data() + p * uWd;
      std::copy(b.pw2_b.begin(), b.pw2_b.end(), t.begin());
      for (size_t i = 0; i < uE; ++i) {
        const float v = h[i];
        const float* wr = b.pw2_t.data() + i * uWd;
        for (size_t o = 0; o < uWd; ++o) t[o] += v * wr[o];
      }
      for (size_t k = 0; k < uWd; ++k) a[k] += b.gamma[k] * t[k];
    }
  }
  // Projection to one channel.
  for (size_t p = 0; p < n; ++p) {
    const float* a = act_.data() + p * uWd;
    float s = proj_b_;
    for (size_t k = 0; k < uWd; ++k) s += a[k] * proj_[k];
    out.data()[p] = s;
  }
  return ok_status();
}

Result<std::unique_ptr<LearnedFusion>> LearnedFusion::create(const EncoderWeights& w) {
  if (w.kind != EncoderKind::kImage) return bad_input("lb: weights are a gradient encoder, not the image encoder");
  auto f = std::make_unique<LearnedFusion>();
  if (auto st = f->enc_.load(w); !st) return st.error();
  return f;
}

Status LearnedFusion::fuse(const Cube& cube, Image& out) {
  if (auto st = enc_.run(cube, out); !st) return st;
  const float off = enc_.weights().out_offset;
  const float sc = enc_.weights().out_scale;
  for (std::size_t i = 0; i < out.size(); ++i) out.data()[i] = (out.data()[i] - off) * sc;
  return ok_status();
}

Result<std::unique_ptr<GradientEncoders>> GradientEncoders::create(const EncoderWeights& gx, const EncoderWeights& gy) {
  if (gx.kind != EncoderKind::kGradX || gy.kind != EncoderKind::kGradY)
    return bad_input("gradient encoders: need a horizontal (gradx) and a vertical (grady) encoder");
  auto g = std::make_unique<GradientEncoders>();
  if (auto st = g->ex_.load(gx); !st) return st.error();
  if (auto st = g->ey_.load(gy); !st) return st.error();
  return g;
}

Status GradientEncoders::gradients(const Cube& cube, Image& gu, Image& gv) {
  if (dcube_.bands() != cube.bands() || dcube_.width() != cube.width() || dcube_.height() != cube.height())
    dcube_ = Cube(cube.bands(), cube.width(), cube.height());
  for (int k = 0; k < 2; ++k) {
    for (int c = 0; c < cube.bands(); ++c)
      (k == 0 ? derivative_x : derivative_y)(cube.band_view(c), dcube_.band_view(c));
    Image& out = k == 0 ? gu : gv;
    FloatEncoder& e = k == 0 ? ex_ : ey_;
    if (auto st = e.run(dcube_, out); !st) return st;
    const float off = e.weights().out_offset;
    const float sc = e.weights().out_scale;
    for (std::size_t i = 0; i < out.size(); ++i) out.data()[i] = (out.data()[i] - off) * sc;
  }
  return ok_status();
}

}  // namespace msvs
