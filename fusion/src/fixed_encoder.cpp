// Fixed-point encoder: weight folding and quantisation at load, row-parallel integer kernels at run
// time (fixed_kernels.inc). Scheme (docs/inference.md): the TensorFlow Lite 8-bit quantization
// specification's per-channel symmetric int8
// weights, fp32 requantisation as XNNPACK, LN constants folded into pw1, layer scale into pw2, GELU as
// a 256-entry LUT as TFLite's int8 GELU).
#include "msvs/fusion/fixed_encoder.hpp"

#if defined(__x86_64__)
#include <cpuid.h>
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "fixed_kernels.hpp"

namespace msvs {
namespace {

const std::vector<float>& T(const EncoderWeights& w, const std::string& name) { return w.tensors.at(name).data; }

// Per-row symmetric int8: rows x cols, row-major. Returns the scales.
std::vector<float> quantise_rows(const std::vector<float>& m, int rows, int cols, std::vector<std::int8_t>& q) {
  std::vector<float> s(static_cast<std::size_t>(rows));
  q.assign(m.size(), 0);
  for (int r = 0; r < rows; ++r) {
    float mx = 0;
    for (int c = 0; c < cols; ++c) mx = std::max(mx, std::abs(m[static_cast<std::size_t>(r * cols + c)]));
    const float sc = mx > 0 ? mx / 127.0F : 1.0F;
    s[static_cast<std::size_t>(r)] = sc;
    for (int c = 0; c < cols; ++c) {
      const float v = std::nearbyint(m[static_cast<std::size_t>(r * cols + c)] / sc);
      q[static_cast<std::size_t>(r * cols + c)] = static_cast<std::int8_t>(std::clamp(v, -127.0F, 127.0F));
    }
  }
  return s;
}

std::int32_t qbias(double b, double scale) {
  const double v = std::nearbyint(b / scale);
  return static_cast<std::int32_t>(std::clamp(v, -2.0e9, 2.0e9));
}

double gelu(double x) { return 0.5 * x * std::erfc(-x / std::sqrt(2.0)); }

}  // namespace

const char* to_string(SimdLevel s) {
  switch (s) {
    case SimdLevel::kScalar:
      return "scalar";
    case SimdLevel::kAvx2:
      return "avx2";
    case SimdLevel::kAvx512:
      return "avx512-vnni";
    case SimdLevel::kNeon:
      return "neon";
    case SimdLevel::kAvxVnni:
      return "avx-vnni";
  }
  return "?";
}

namespace {
bool avx_vnni_available() {
#if defined(__x86_64__)
  // CPUID leaf 7, sub-leaf 1, EAX bit 4 (Intel SDM, vol. 2A, CPUID): read directly because clang 14's
  // __builtin_cpu_supports does not know "avxvnni" (the fuzz build uses clang).
  unsigned a = 0, b = 0, c = 0, d = 0;
  const bool vnni = __get_cpuid_count(7, 1, &a, &b, &c, &d) != 0 && (a & (1u << 4)) != 0;
  return fixedk::row_fn_avxvnni(16) != nullptr && __builtin_cpu_supports("avx2") && vnni;
#else
  return false;
#endif
}
}  // namespace

SimdLevel best_simd_level() {
#if defined(__x86_64__)
  if (fixedk::row_fn_avx512(16) != nullptr && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512vnni") &&
      __builtin_cpu_supports("avx512vbmi") && __builtin_cpu_supports("avx512vbmi2") &&
      __builtin_cpu_supports("avx512dq"))
    return SimdLevel::kAvx512;
  if (avx_vnni_available()) return SimdLevel::kAvxVnni;
  return SimdLevel::kAvx2;
#elif defined(__aarch64__)
  return SimdLevel::kNeon;
#else
  return SimdLevel::kScalar;
#endif
}

std::string probe_stage_name(int stage) {
  if (stage == 0) return "input";
  if (stage == 1) return "stem";
  const int b = (stage - 2) / 4;
  static const char* names[] = {"dw", "ln", "gelu_in", "out"};
  return "block" + std::to_string(b) + "." + names[(stage - 2) % 4];
}

void FixedEncoder::set_level(SimdLevel l) {
  const SimdLevel best = best_simd_level();
  if (l == SimdLevel::kScalar || best == SimdLevel::kNeon || best == SimdLevel::kScalar) {
    level_ = l == SimdLevel::kScalar ? l : best;
  } else if (l == SimdLevel::kAvx512 && best == SimdLevel::kAvx512) {
    level_ = l;  // x86-64: the highest level this CPU runs that is at most the one asked for
  } else if ((l == SimdLevel::kAvx512 || l == SimdLevel::kAvxVnni) && avx_vnni_available()) {
    level_ = SimdLevel::kAvxVnni;
  } else {
    level_ = SimdLevel::kAvx2;  // also for kNeon asked on x86-64: the baseline
  }
}

namespace {

using Block = FixedEncoder::Block;

// Depthwise [Wd][49] -> per channel scale, packed [49][Wd] and as int16 pairs per row.
void pack_depthwise(const EncoderWeights& w, const std::string& p, float s_a, Block& B) {
  const int Wd = w.width;
  std::vector<std::int8_t> q;
  const auto sdw = quantise_rows(T(w, p + "dw.weight"), Wd, 49, q);
  B.dw.assign(static_cast<std::size_t>(49 * Wd), 0);
  for (int c = 0; c < Wd; ++c)
    for (int k = 0; k < 49; ++k) B.dw[static_cast<std::size_t>(k * Wd + c)] = q[static_cast<std::size_t>(c * 49 + k)];
  B.dw_pairs.assign(static_cast<std::size_t>(Wd * 28), 0);
  for (int c = 0; c < Wd; ++c)
    for (int ky = 0; ky < 7; ++ky)
      for (int kx = 0; kx < 7; ++kx) {
        const auto w16 = static_cast<std::uint16_t>(B.dw[static_cast<std::size_t>((ky * 7 + kx) * Wd + c)]);
        auto& pr = B.dw_pairs[static_cast<std::size_t>((c * 7 + ky) * 4 + kx / 2)];
        pr = static_cast<std::int32_t>(static_cast<std::uint32_t>(pr) |
                                       (static_cast<std::uint32_t>(w16) << (16 * (kx % 2))));
      }
  B.dw_b.resize(static_cast<std::size_t>(Wd));
  B.dw_m.resize(static_cast<std::size_t>(Wd));
  for (int c = 0; c < Wd; ++c) {
    const double sc = static_cast<double>(s_a) * sdw[static_cast<std::size_t>(c)];
    B.dw_b[static_cast<std::size_t>(c)] = qbias(T(w, p + "dw.bias")[static_cast<std::size_t>(c)], sc);
    B.dw_m[static_cast<std::size_t>(c)] = static_cast<float>(sc / B.s_d);
  }
}

// pw1 with the LayerNorm folded in; the input y is at s_y = sqrt(Wd)/127.
void pack_pw1(const EncoderWeights& w, const std::string& p, Block& B) {
  const int Wd = w.width, E = 4 * Wd;
  // pw1 with LN folded: W1' = W1 diag(gamma), b1' = b1 + W1 beta. Input y at s_y = sqrt(C)/127.
  const auto& w1 = T(w, p + "pw1.weight");
  const auto& g = T(w, p + "ln.weight");
  const auto& be = T(w, p + "ln.bias");
  std::vector<float> w1f(w1.size());
  std::vector<double> b1f(static_cast<std::size_t>(E));
  for (int j = 0; j < E; ++j) {
    double acc = T(w, p + "pw1.bias")[static_cast<std::size_t>(j)];
    for (int k = 0; k < Wd; ++k) {
      const float wv = w1[static_cast<std::size_t>(j * Wd + k)];
      w1f[static_cast<std::size_t>(j * Wd + k)] = wv * g[static_cast<std::size_t>(k)];
      acc += static_cast<double>(wv) * be[static_cast<std::size_t>(k)];
    }
    b1f[static_cast<std::size_t>(j)] = acc;
  }
  std::vector<std::int8_t> q1;  // [E][Wd]
  const auto s1 = quantise_rows(w1f, E, Wd, q1);
  const double s_y = std::sqrt(static_cast<double>(Wd)) / 127.0;
  B.pw1_t.assign(static_cast<std::size_t>(Wd * E), 0);
  B.pw1_vnni.assign(static_cast<std::size_t>(Wd * E), 0);
  B.pw1_b.resize(static_cast<std::size_t>(E));
  B.pw1_b_s.resize(static_cast<std::size_t>(E));
  B.pw1_m.resize(static_cast<std::size_t>(E));
  for (int j = 0; j < E; ++j) {
    std::int32_t wsum = 0;
    for (int k = 0; k < Wd; ++k) {
      const std::int8_t v = q1[static_cast<std::size_t>(j * Wd + k)];
      B.pw1_t[static_cast<std::size_t>(k * E + j)] = v;
      B.pw1_vnni[static_cast<std::size_t>(((k / 4) * E + j) * 4 + k % 4)] = v;
      wsum += v;
    }
    const double sc = s_y * s1[static_cast<std::size_t>(j)];
    // The VNNI kernels feed y + 128 (u8): subtract 128 * sum(w); the AVX2 and NEON ones feed y.
    B.pw1_b_s[static_cast<std::size_t>(j)] = qbias(b1f[static_cast<std::size_t>(j)], sc);
    B.pw1_b[static_cast<std::size_t>(j)] = B.pw1_b_s[static_cast<std::size_t>(j)] - 128 * wsum;
    B.pw1_m[static_cast<std::size_t>(j)] = static_cast<float>(sc / B.s_g);
  }
}

// GELU as a lookup table over the int8 index; output u8 with a zero point.
void make_gelu_lut(Block& B) {
  const double gmin = -0.1700406;  // min of GELU
  const double gmax = gelu(127.0 * B.s_g);
  B.s_h = static_cast<float>((gmax - gmin) / 255.0);
  B.z_h = static_cast<int>(std::nearbyint(-gmin / B.s_h));
  for (int i = -128; i < 128; ++i) {
    const double h = std::nearbyint(gelu(i * static_cast<double>(B.s_g)) / B.s_h) + B.z_h;
    B.lut[static_cast<std::size_t>(i + 128)] = static_cast<std::uint8_t>(std::clamp(h, 0.0, 255.0));
  }
}

// pw2 with the layer scale folded in; requantised to the activations' scale s_a.
void pack_pw2(const EncoderWeights& w, const std::string& p, float s_a, Block& B) {
  const int Wd = w.width, E = 4 * Wd;
  // pw2 with layer scale folded: W2' = diag(ls) W2, b2' = ls * b2.
  const auto& w2 = T(w, p + "pw2.weight");
  const auto& ls = T(w, p + "gamma");
  std::vector<float> w2f(w2.size());
  for (int c = 0; c < Wd; ++c)
    for (int j = 0; j < E; ++j)
      w2f[static_cast<std::size_t>(c * E + j)] =
          w2[static_cast<std::size_t>(c * E + j)] * ls[static_cast<std::size_t>(c)];
  std::vector<std::int8_t> q2;  // [Wd][E]
  const auto s2 = quantise_rows(w2f, Wd, E, q2);
  B.pw2_t.assign(static_cast<std::size_t>(Wd * E), 0);
  B.pw2_vnni.assign(static_cast<std::size_t>(Wd * E), 0);
  B.pw2_b.resize(static_cast<std::size_t>(Wd));
  B.pw2_b_s.resize(static_cast<std::size_t>(Wd));
  B.pw2_m.resize(static_cast<std::size_t>(Wd));
  for (int c = 0; c < Wd; ++c) {
    std::int32_t wsum = 0;
    for (int j = 0; j < E; ++j) {
      const std::int8_t v = q2[static_cast<std::size_t>(c * E + j)];
      B.pw2_t[static_cast<std::size_t>(j * Wd + c)] = v;
      B.pw2_vnni[static_cast<std::size_t>(((j / 4) * Wd + c) * 4 + j % 4)] = v;
      wsum += v;
    }
    const double sc = static_cast<double>(B.s_h) * s2[static_cast<std::size_t>(c)];
    const double b2 =
        static_cast<double>(ls[static_cast<std::size_t>(c)]) * T(w, p + "pw2.bias")[static_cast<std::size_t>(c)];
    B.pw2_b[static_cast<std::size_t>(c)] = qbias(b2, sc) - B.z_h * wsum;
    // The AVX2 and NEON kernels feed h - 128 (int8) rather than h (u8): add 128 * sum(w) back.
    B.pw2_b_s[static_cast<std::size_t>(c)] = B.pw2_b[static_cast<std::size_t>(c)] + 128 * wsum;
    B.pw2_m[static_cast<std::size_t>(c)] = static_cast<float>(sc / s_a);
  }
}

}  // namespace

// Stem [Wd][C][3][3] -> per output channel scales, packed [ky][kx][c][o].
void FixedEncoder::pack_stem(const EncoderWeights& w) {
  const int C = w.channels, Wd = w.width;
  std::vector<std::int8_t> q;
  const auto s = quantise_rows(T(w, "stem.weight"), Wd, C * 9, q);
  stem_.assign(static_cast<std::size_t>(9 * C * Wd), 0);
  for (int o = 0; o < Wd; ++o)
    for (int c = 0; c < C; ++c)
      for (int k = 0; k < 9; ++k)
        stem_[static_cast<std::size_t>((k * C + c) * Wd + o)] = q[static_cast<std::size_t>((o * C + c) * 9 + k)];
  // Band pairs (2cp, 2cp+1) per tap for the planar kernels; an odd last band pairs with 0.
  const int CP = (C + 1) / 2;
  stem_pw_.assign(static_cast<std::size_t>(9 * CP * Wd), 0);
  for (int k = 0; k < 9; ++k)
    for (int c = 0; c < C; ++c)
      for (int o = 0; o < Wd; ++o) {
        const auto w16 = static_cast<std::uint16_t>(stem_[static_cast<std::size_t>((k * C + c) * Wd + o)]);
        auto& pr = stem_pw_[static_cast<std::size_t>((k * CP + c / 2) * Wd + o)];
        pr = static_cast<std::int32_t>(static_cast<std::uint32_t>(pr) |
                                       (static_cast<std::uint32_t>(w16) << (16 * (c % 2))));
      }
  stem_b_.resize(static_cast<std::size_t>(Wd));
  stem_m_.resize(static_cast<std::size_t>(Wd));
  for (int o = 0; o < Wd; ++o) {
    const double sc = static_cast<double>(s_in_) * s[static_cast<std::size_t>(o)];
    stem_b_[static_cast<std::size_t>(o)] = qbias(T(w, "stem.bias")[static_cast<std::size_t>(o)], sc);
    stem_m_[static_cast<std::size_t>(o)] = static_cast<float>(sc / s_a_);
  }
}

Status FixedEncoder::load(const EncoderWeights& w) {
  for (const auto& [name, shape] : w.expected_shapes()) {
    const auto it = w.tensors.find(name);
    if (it == w.tensors.end() || it->second.shape != shape)
      return bad_input("fixed encoder: tensor '" + name + "' missing or misshapen");
  }
  const auto qa = w.tensors.find("quant.absmax");
  if (qa == w.tensors.end())
    return bad_input(
        "fixed encoder: the weights carry no activation calibration ('quant.absmax'); run msvs-lab calibrate");
  if (w.dw_kernel != 7 || w.expansion != 4) return bad_input("fixed encoder: only 7x7 depthwise, expansion 4");
  if (w.width != 8 && w.width != 16 && w.width != 32) return bad_input("fixed encoder: width must be 8, 16 or 32");
  if (w.blocks > 8) return bad_input("fixed encoder: at most 8 blocks");
  const std::vector<float>& am = qa->second.data;
  for (float v : am)
    if (!(v > 0) || !std::isfinite(v))
      return bad_input("fixed encoder: calibration 'quant.absmax' has a non-positive range");
  w_ = w;
  level_ = best_simd_level();
  const int Wd = w.width;
  // int16 tensors get a 2x margin over the calibrated range (13+ bits still below it).
  s_in_ = 2.0F * am[0] / 32767.0F;
  s_a_ = 2.0F * am[1] / 32767.0F;
  pack_stem(w);
  blocks_.assign(static_cast<std::size_t>(w.blocks), Block{});
  for (int b = 0; b < w.blocks; ++b) {
    const std::string p = "blocks." + std::to_string(b) + ".";
    Block& B = blocks_[static_cast<std::size_t>(b)];
    B.s_d = 2.0F * am[static_cast<std::size_t>(2 + 2 * b)] / 16383.0F;  // 15-bit, see rq15
    B.s_g = 1.1F * am[static_cast<std::size_t>(3 + 2 * b)] / 127.0F;
    pack_depthwise(w, p, s_a_, B);
    pack_pw1(w, p, B);
    make_gelu_lut(B);
    pack_pw2(w, p, s_a_, B);
  }
  // Projection: one output, per-tensor scale.
  std::vector<std::int8_t> q;
  const auto sp = quantise_rows(T(w, "proj.weight"), 1, Wd, q);
  proj_ = q;
  proj_scale_ = s_a_ * sp[0];
  proj_b_ = T(w, "proj.bias")[0];
  alloc_w_ = alloc_h_ = 0;
  return ok_status();
}

Status FixedEncoder::run(const float* in, int C, int W, int H, Image& out) {
  if (blocks_.empty() && stem_.empty()) return bad_input("fixed encoder: no weights loaded");
  if (C != w_.channels)
    return bad_input("fixed encoder: cube has " + std::to_string(C) + " bands, the model takes " +
                     std::to_string(w_.channels));
  if (W < 1 || H < 1) return bad_input("fixed encoder: empty image");
  switch (w_.width) {
    case 8:
      return run_impl<8>(in, W, H, out);
    case 16:
      return run_impl<16>(in, W, H, out);
    default:
      return run_impl<32>(in, W, H, out);
  }
}

namespace {
// The planar rows start on 64-byte boundaries (rows and planes are whole cache lines long): a
// vector's own storage is only 16-byte aligned (glibc; large blocks sit 16 bytes past a page), which
// put every 64-byte load and store of a row across two cache lines (aligned: the block 1-2 % faster,
// in-process alternation). assign_for_aligned64 sizes a vector for n elements from aligned64 on.
template <class T>
void assign_for_aligned64(std::vector<T>& v, std::size_t n) {
  v.assign(n + 64 / sizeof(T), T{0});
}
template <class T>
T* aligned64(std::vector<T>& v) {
  const auto a = reinterpret_cast<std::uintptr_t>(v.data());
  return v.data() + ((64 - a % 64) % 64) / sizeof(T);
}
}  // namespace

namespace {
// The row and band kernels of a SIMD level for width WD. Probing runs the channels-last kernels; so
// do cubes of more bands than the planar stem holds. planar: the row kernels are planar too.
struct Kernels {
  fixedk::RowFn row = nullptr;
  fixedk::BandFn band = nullptr;
  bool planar = false;
};
Kernels pick_kernels(SimdLevel level, int WD, int C, bool probing) {
  Kernels k;
  if (level == SimdLevel::kScalar) {
    k.row = fixedk::row_fn_scalar(WD);
  } else if (!probing && (C + 1) / 2 <= fixedk::kPlanarMaxPairs) {
    if (level == SimdLevel::kAvx512) {
      k.row = fixedk::row_fn_avx512(WD);
      k.band = fixedk::band_fn_avx512(WD);
    } else if (level == SimdLevel::kAvxVnni) {
      k.row = fixedk::row_fn_avxvnni(WD);
      k.band = fixedk::band_fn_avxvnni(WD);
    } else if (level == SimdLevel::kAvx2) {
      k.row = fixedk::row_fn_avx2(WD);
      k.band = fixedk::band_fn_avx2(WD);
    } else {
      k.row = fixedk::row_fn_neon(WD);
      k.band = fixedk::band_fn_neon(WD);
    }
    k.planar = k.row != nullptr && k.band != nullptr;
  }
  if (k.row == nullptr) k.row = fixedk::row_fn_base(WD);
  return k;
}
}  // namespace

void FixedEncoder::size_buffers(int W, int H, int WD, bool planar, int bands, std::size_t ring_in,
                                std::size_t ring_act) {
  if (W == alloc_w_ && H == alloc_h_ && planar == alloc_planar_ && bands == alloc_bands_) return;
  // Sized once per image size, layout and band count; the zero halos are never written afterwards.
  const int C = w_.channels;
  const int L = static_cast<int>(blocks_.size());
  const int rs = fixedk::planar_row_stride(W);
  in_q_.clear();
  in_pairs_.clear();
  act_a_.clear();
  act_b_.clear();
  if (bands > 0) {
    assign_for_aligned64(in_pairs_, ring_in * static_cast<std::size_t>(bands));
    assign_for_aligned64(act_a_, ring_act * static_cast<std::size_t>(L + 1) * static_cast<std::size_t>(bands));
  } else if (planar) {
    const std::size_t plane = static_cast<std::size_t>(H) * static_cast<std::size_t>(rs);
    assign_for_aligned64(in_pairs_, static_cast<std::size_t>((C + 1) / 2) * plane);
    assign_for_aligned64(act_a_, static_cast<std::size_t>(WD) * plane);
    assign_for_aligned64(act_b_, static_cast<std::size_t>(WD) * plane);
  } else {
    in_q_.assign(static_cast<std::size_t>((W + 2) * (H + 2) * C + 2), 0);  // +2: the last tap pair may read one past
    act_a_.assign(static_cast<std::size_t>((W + 6) * (H + 6) * WD), 0);
    act_b_.assign(static_cast<std::size_t>((W + 6) * (H + 6) * WD), 0);
  }
  assign_for_aligned64(zero_row_, static_cast<std::size_t>(2 * rs));
  alloc_w_ = W;
  alloc_h_ = H;
  alloc_planar_ = planar;
  alloc_bands_ = bands;
}

fixedk::Ctx FixedEncoder::make_context(const float* in, int W, int H, int WD, Image& out, bool band_hook) {
  fixedk::Ctx c;
  c.blocks = blocks_.data();
  c.stem = stem_.data();
  c.stem_b = stem_b_.data();
  c.stem_m = stem_m_.data();
  c.proj = proj_.data();
  c.proj_scale = proj_scale_;
  c.proj_b = proj_b_;
  c.s_in = s_in_;
  c.s_a = s_a_;
  c.in = in;
  c.in_mean = w_.in_mean.data();
  c.in_scale = w_.in_scale.data();
  c.C = w_.channels;
  c.W = W;
  c.H = H;
  c.in_q = in_q_.data();
  c.act[0] = act_a_.data();
  c.act[1] = act_b_.data();
  c.out = out.data();
  for (std::size_t b = 0; b < blocks_.size(); ++b) {
    // eps in units of sum (d - mean)^2: eps * C / s_d^2.
    const double e = static_cast<double>(w_.ln_eps) * WD / (static_cast<double>(blocks_[b].s_d) * blocks_[b].s_d);
    c.ln_eps_q[b] = static_cast<std::int64_t>(std::ceil(e));
  }
  c.probe = probe_.on() ? &probe_ : nullptr;
  c.rs = fixedk::planar_row_stride(W);
  c.zero_row = aligned64(zero_row_);
  c.stem_pw = stem_pw_.data();
  c.band_hook = band_hook ? &hook_ : nullptr;
  return c;
}

// Stage by stage over whole images: the stem (with the input's per-stage report when probing),
// then every later stage, each across the pool.
void FixedEncoder::run_stages(fixedk::RowFn fn, fixedk::Ctx& c, int W, int H) {
  const int C = w_.channels;
  const int L = static_cast<int>(blocks_.size());
  ParallelFor* pool = probe_.on() ? nullptr : pool_;
  if (probe_.on()) {
    // The input as the engine sees it (dequantised) for the per-stage report.
    std::vector<float> row(static_cast<std::size_t>(W * C));
    fn(c, 0, L, 0, H);
    for (int y = 0; y < H; ++y) {
      const std::int16_t* q = in_q_.data() + (static_cast<std::size_t>(y + 1) * static_cast<std::size_t>(W + 2) + 1) *
                                                 static_cast<std::size_t>(C);
      for (std::size_t i = 0; i < row.size(); ++i) row[i] = q[i] * s_in_;
      probe_.fn(probe_.ctx, 0, static_cast<std::size_t>(y) * static_cast<std::size_t>(W), row.data(), C,
                static_cast<std::size_t>(W));
    }
  } else {
    hook_(0, true);
    parallel_for(pool, H, [&](int y0, int y1) { fn(c, 0, L, y0, y1); });
    hook_(0, false);
  }
  for (int stage = 1; stage < 3 + L; ++stage) {
    hook_(stage, true);
    parallel_for(pool, H, [&](int y0, int y1) { fn(c, stage, L, y0, y1); });
    hook_(stage, false);
  }
}

template <int WD>
Status FixedEncoder::run_impl(const float* in, int W, int H, Image& out) {
  const int C = w_.channels;
  const Kernels k = pick_kernels(level_, WD, C, probe_.on());
  const int rs = fixedk::planar_row_stride(W);
  const int L = static_cast<int>(blocks_.size());
  // The planar kernels run every stage in one pass over row bands (one per worker, ring buffers)
  // unless a stage hook asks for the stages one by one (to time each kernel alone); a hook set
  // in_bands keeps the bands but only one, so it is never called from two workers at once.
  const bool band_hook = hook_.fn != nullptr && hook_in_bands_;
  fixedk::BandFn band = k.planar && (hook_.fn == nullptr || band_hook) ? k.band : nullptr;
  const int workers = pool_ != nullptr && !band_hook ? pool_->workers() : 1;
  const int bands = band == nullptr ? 0 : std::clamp(workers, 1, std::min(H, 16));
  const std::size_t ring_in = static_cast<std::size_t>((C + 1) / 2) * fixedk::kRingRows * static_cast<std::size_t>(rs);
  const std::size_t ring_act = static_cast<std::size_t>(WD) * fixedk::kRingRows * static_cast<std::size_t>(rs);
  size_buffers(W, H, WD, k.planar, bands, ring_in, ring_act);
  out.resize(W, H);
  fixedk::Ctx c = make_context(in, W, H, WD, out, band_hook);
  if (bands > 0) {
    // Band k: rows [k H / n, (k+1) H / n) of the output, its own rings.
    std::array<fixedk::Ctx, 16> bc;
    for (int kb = 0; kb < bands; ++kb) {
      bc[static_cast<std::size_t>(kb)] = c;
      fixedk::Ctx& b = bc[static_cast<std::size_t>(kb)];
      b.ring_rows = fixedk::kRingRows;
      b.in_pairs = aligned64(in_pairs_) + ring_in * static_cast<std::size_t>(kb);
      for (int st = 0; st <= L; ++st)
        b.buf[st] = aligned64(act_a_) + ring_act * (static_cast<std::size_t>(kb) * static_cast<std::size_t>(L + 1) +
                                                    static_cast<std::size_t>(st));
    }
    parallel_for(pool_, bands, [&](int k0, int k1) {
      for (int kb = k0; kb < k1; ++kb) band(bc[static_cast<std::size_t>(kb)], L, kb * H / bands, (kb + 1) * H / bands);
    });
    return ok_status();
  }
  if (k.planar) {
    // Stage by stage: whole planes, ping-pong.
    c.ring_rows = H;
    c.in_pairs = aligned64(in_pairs_);
    for (int st = 0; st <= L; ++st) c.buf[st] = st % 2 == 0 ? aligned64(act_a_) : aligned64(act_b_);
  }
  run_stages(k.row, c, W, H);
  return ok_status();
}

void QuantCalibrator::probe_fn(void* ctx, int stage, std::size_t, const float* data, int per_pixel, std::size_t npix) {
  auto* self = static_cast<QuantCalibrator*>(ctx);
  int slot = -1;
  if (stage == 0)
    slot = 0;
  else if (stage == 1 || (stage >= 2 && (stage - 2) % 4 == 3))
    slot = 1;  // stem and block outputs: residual
  else if ((stage - 2) % 4 == 0)
    slot = 2 + 2 * ((stage - 2) / 4);  // dw
  else if ((stage - 2) % 4 == 2)
    slot = 3 + 2 * ((stage - 2) / 4);  // GELU input
  if (slot < 0 || static_cast<std::size_t>(slot) >= self->absmax_.size()) return;
  float m = self->absmax_[static_cast<std::size_t>(slot)];
  const std::size_t n = npix * static_cast<std::size_t>(per_pixel);
  for (std::size_t i = 0; i < n; ++i) m = std::max(m, std::abs(data[i]));
  self->absmax_[static_cast<std::size_t>(slot)] = m;
}

void QuantCalibrator::store(EncoderWeights& w) const {
  Tensor t;
  t.shape = {static_cast<std::uint32_t>(absmax_.size())};
  t.data = absmax_;
  for (float& v : t.data) v = std::max(v, 1e-6F);
  w.tensors["quant.absmax"] = std::move(t);
}

}  // namespace msvs
