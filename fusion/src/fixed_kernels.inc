// Included by fixed_kernels_*.cpp with MSVS_FIXEDK_NS (and MSVS_FIXEDK_VNNI on AVX-512 VNNI) set.
// See fixed_kernels.hpp and fixed_encoder.hpp for the arithmetic.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "fixed_kernels.hpp"

#if defined(MSVS_FIXEDK_VNNI)
#include <immintrin.h>
#endif

namespace msvs::fixedk::MSVS_FIXEDK_NS {
namespace {

inline std::int32_t rq32(std::int32_t acc, float m) {
  float v = static_cast<float>(acc) * m;
  v = std::nearbyint(v);
  v = std::min(std::max(v, -2147483520.0F), 2147483520.0F);
  return static_cast<std::int32_t>(v);
}
inline std::int16_t rq16(std::int32_t acc, float m) {
  float v = std::nearbyint(static_cast<float>(acc) * m);
  v = std::min(std::max(v, -32768.0F), 32767.0F);
  return static_cast<std::int16_t>(v);
}
// The depthwise output is kept in 15 bits so (d - mean) fits int16 in the vector LayerNorm.
inline std::int16_t rq15(std::int32_t acc, float m) {
  float v = std::nearbyint(static_cast<float>(acc) * m);
  v = std::min(std::max(v, -16383.0F), 16383.0F);
  return static_cast<std::int16_t>(v);
}
inline std::int8_t rq8(std::int32_t acc, float m) {
  float v = std::nearbyint(static_cast<float>(acc) * m);
  v = std::min(std::max(v, -128.0F), 127.0F);
  return static_cast<std::int8_t>(v);
}
inline std::int16_t sat16(std::int32_t v) { return static_cast<std::int16_t>(std::min(std::max(v, -32768), 32767)); }

template <int WD>
struct K {
  static constexpr int E = 4 * WD;
  static constexpr int PADW = 6;  // 3-pixel halo each side

  static std::int16_t* act_row(const Ctx& c, int which, int y) {
    const std::size_t stride = static_cast<std::size_t>(c.W + PADW) * WD;
    return c.act[which] + static_cast<std::size_t>(y + 3) * stride + 3 * WD;
  }

  static void probe_row(const Ctx& c, int stage, int y, const std::int16_t* row, int per_pixel, float scale) {
    if (c.probe == nullptr || !c.probe->on()) return;
    thread_local std::vector<float> buf;  // diagnostics only
    const std::size_t n = static_cast<std::size_t>(c.W) * static_cast<std::size_t>(per_pixel);
    buf.resize(n);
    for (std::size_t i = 0; i < n; ++i) buf[i] = static_cast<float>(row[i]) * scale;
    c.probe->fn(c.probe->ctx, stage, static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W), buf.data(), per_pixel,
                static_cast<std::size_t>(c.W));
  }

  static void quantise_input(const Ctx& c, int y0, int y1) {
    const std::size_t n = static_cast<std::size_t>(c.W) * static_cast<std::size_t>(c.H);
    const float inv = 1.0F / c.s_in;
    for (int y = y0; y < y1; ++y) {
      std::int16_t* row = c.in_q + (static_cast<std::size_t>(y + 1) * static_cast<std::size_t>(c.W + 2) + 1) *
                                       static_cast<std::size_t>(c.C);
      for (int ch = 0; ch < c.C; ++ch) {
        const float* src =
            c.in + static_cast<std::size_t>(ch) * n + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W);
        const float mu = c.in_mean[ch], sc = c.in_scale[ch] * inv;
        for (int x = 0; x < c.W; ++x) {
          float v = std::nearbyint((src[x] - mu) * sc);  // the vector kernels compute exactly this
          v = std::min(std::max(v, -32768.0F), 32767.0F);
          row[static_cast<std::size_t>(x) * static_cast<std::size_t>(c.C) + static_cast<std::size_t>(ch)] =
              static_cast<std::int16_t>(v);
        }
      }
    }
  }

  static void stem(const Ctx& c, int y0, int y1) {
    const auto C = static_cast<std::size_t>(c.C);
    const std::size_t in_stride = static_cast<std::size_t>(c.W + 2) * C;
    for (int y = y0; y < y1; ++y) {
      std::int16_t* orow = act_row(c, 0, y);
      for (int x = 0; x < c.W; ++x) {
        std::int32_t acc[WD];
        for (int o = 0; o < WD; ++o) acc[o] = c.stem_b[o];
        for (int ky = 0; ky < 3; ++ky) {
          const std::int16_t* ip =
              c.in_q + static_cast<std::size_t>(y + ky) * in_stride + static_cast<std::size_t>(x) * C;
          for (std::size_t t = 0; t < 3 * C; ++t) {  // kx and channel together: contiguous in the padded row
            const std::int32_t v = ip[t];
            const std::int8_t* wk = c.stem + (static_cast<std::size_t>(ky) * 3 * C + t) * WD;
            for (int o = 0; o < WD; ++o) acc[o] += v * wk[o];
          }
        }
        std::int16_t* o16 = orow + static_cast<std::size_t>(x) * WD;
        for (int o = 0; o < WD; ++o) o16[o] = rq16(acc[o], c.stem_m[o]);
      }
      probe_row(c, 1, y, orow, WD, c.s_a);
    }
  }

  // One ConvNeXt block for rows [y0, y1): dw 7x7 -> LN -> pw1 -> GELU -> pw2 -> residual, per pixel;
  // the 4W hidden vector lives in a 4W-byte stack buffer.
  static void block(const Ctx& c, int b, int y0, int y1) {
    const FixedEncoder::Block& B = c.blocks[b];
    const int src = b % 2, dst = (b + 1) % 2;
    const std::size_t stride = static_cast<std::size_t>(c.W + PADW) * WD;
    const bool probing = c.probe != nullptr && c.probe->on();
    thread_local std::vector<std::int16_t> dwrow, lnrow, girow;  // diagnostics only
    if (probing) {
      dwrow.resize(static_cast<std::size_t>(c.W) * WD);
      lnrow.resize(static_cast<std::size_t>(c.W) * WD);
      girow.resize(static_cast<std::size_t>(c.W) * E);
    }
    for (int y = y0; y < y1; ++y) {
      const std::int16_t* in_c = act_row(c, src, y);
      std::int16_t* orow = act_row(c, dst, y);
      for (int x = 0; x < c.W; ++x) {
        // Depthwise 7x7 (zero halo: no border branches).
        std::int32_t acc[WD];
        for (int k = 0; k < WD; ++k) acc[k] = B.dw_b[static_cast<std::size_t>(k)];
        const std::int16_t* base = in_c - 3 * stride + static_cast<std::size_t>(x - 3) * WD;
        for (int ky = 0; ky < 7; ++ky) {
          for (int kx = 0; kx < 7; ++kx) {
            const std::int16_t* a = base + static_cast<std::size_t>(ky) * stride + static_cast<std::size_t>(kx) * WD;
            const std::int8_t* wk = B.dw.data() + static_cast<std::size_t>(ky * 7 + kx) * WD;
            for (int k = 0; k < WD; ++k) acc[k] += static_cast<std::int32_t>(a[k]) * wk[k];
          }
        }
        std::int16_t d[WD];
        for (int k = 0; k < WD; ++k) d[k] = rq15(acc[k], B.dw_m[static_cast<std::size_t>(k)]);
        // Integer LayerNorm: y = 127 * (d - mean) / sqrt(sum (d - mean)^2), |y| <= 127.
        std::int32_t sum = 0;
        for (int k = 0; k < WD; ++k) sum += d[k];
        // mean = round(sum / WD), floor division so the rule is the same for negative sums.
        const std::int32_t num = 2 * sum + WD;
        const std::int32_t mean = num >= 0 ? num / (2 * WD) : -((-num + 2 * WD - 1) / (2 * WD));
        std::int32_t dc[WD];
        std::int64_t v = 0;
        for (int k = 0; k < WD; ++k) {
          dc[k] = d[k] - mean;
          v += static_cast<std::int64_t>(dc[k]) * dc[k];
        }
        v += c.ln_eps_q[b];
        if (v < 1) v = 1;
        // The requantisation rule with a per-pixel multiplier r = 127 / sqrt(v): IEEE conversion,
        // square root and division are correctly rounded on every target, so every build agrees.
        const float r = 127.0F / std::sqrt(static_cast<float>(v));
        std::int8_t yq[WD];
        for (int k = 0; k < WD; ++k) {
          float t = std::nearbyint(static_cast<float>(dc[k]) * r);
          t = std::min(std::max(t, -127.0F), 127.0F);
          yq[k] = static_cast<std::int8_t>(t);
        }
        // pw1 (gamma/beta folded) -> GELU index -> LUT.
        std::int32_t h1[E];
#if defined(MSVS_FIXEDK_VNNI)
        if constexpr (WD % 4 == 0 && E % 16 == 0) {
          // u8 x s8 dot products: y + 128 as u8, the 128 * sum(w) correction is in pw1_b (see load()).
          alignas(64) std::uint8_t yu[WD];
          for (int k = 0; k < WD; ++k) yu[k] = static_cast<std::uint8_t>(yq[k] + 128);
          for (int j0 = 0; j0 < E; j0 += 16) {
            __m512i accv = _mm512_loadu_si512(B.pw1_b.data() + j0);
            for (int k = 0; k < WD; k += 4) {
              std::int32_t quad;
              std::memcpy(&quad, yu + k, 4);
              // weights pre-packed [k/4][j][4] in pw1_t for this path
              const __m512i wv = _mm512_loadu_si512(
                  B.pw1_vnni.data() + (static_cast<std::size_t>(k / 4) * E + static_cast<std::size_t>(j0)) * 4);
              accv = _mm512_dpbusd_epi32(accv, _mm512_set1_epi32(quad), wv);
            }
            _mm512_storeu_si512(h1 + j0, accv);
          }
        } else
#endif
        {
          for (int j = 0; j < E; ++j) h1[j] = B.pw1_b[static_cast<std::size_t>(j)];
          for (int k = 0; k < WD; ++k) {
            const std::int32_t yv = yq[k] + 128;  // same u8 form as the VNNI path
            const std::int8_t* wk = B.pw1_t.data() + static_cast<std::size_t>(k) * E;
            for (int j = 0; j < E; ++j) h1[j] += yv * wk[j];
          }
        }
        alignas(64) std::uint8_t hq[E];
        std::int8_t gi[E];
        for (int j = 0; j < E; ++j) {
          gi[j] = rq8(h1[j], B.pw1_m[static_cast<std::size_t>(j)]);
          hq[j] = B.lut[static_cast<std::size_t>(gi[j] + 128)];
        }
        // pw2 (layer scale folded; -z_h * sum(w) in the bias) -> residual.
        std::int32_t acc2[WD];
#if defined(MSVS_FIXEDK_VNNI)
        if constexpr (WD % 16 == 0 && E % 4 == 0) {
          for (int c0 = 0; c0 < WD; c0 += 16) {
            __m512i accv = _mm512_loadu_si512(B.pw2_b.data() + c0);
            for (int j = 0; j < E; j += 4) {
              std::int32_t quad;
              std::memcpy(&quad, hq + j, 4);
              const __m512i wv = _mm512_loadu_si512(
                  B.pw2_vnni.data() + (static_cast<std::size_t>(j / 4) * WD + static_cast<std::size_t>(c0)) * 4);
              accv = _mm512_dpbusd_epi32(accv, _mm512_set1_epi32(quad), wv);
            }
            _mm512_storeu_si512(acc2 + c0, accv);
          }
        } else
#endif
        {
          for (int k = 0; k < WD; ++k) acc2[k] = B.pw2_b[static_cast<std::size_t>(k)];
          for (int j = 0; j < E; ++j) {
            const std::int32_t hv = hq[j];
            const std::int8_t* wj = B.pw2_t.data() + static_cast<std::size_t>(j) * WD;
            for (int k = 0; k < WD; ++k) acc2[k] += hv * wj[k];
          }
        }
        const std::int16_t* res = in_c + static_cast<std::size_t>(x) * WD;
        std::int16_t* o = orow + static_cast<std::size_t>(x) * WD;
        for (int k = 0; k < WD; ++k) o[k] = sat16(res[k] + rq32(acc2[k], B.pw2_m[static_cast<std::size_t>(k)]));
        if (probing) {
          const auto xs = static_cast<std::size_t>(x);
          for (int k = 0; k < WD; ++k) dwrow[xs * WD + static_cast<std::size_t>(k)] = d[k];
          for (int k = 0; k < WD; ++k) lnrow[xs * WD + static_cast<std::size_t>(k)] = yq[k];
          for (int j = 0; j < E; ++j) girow[xs * E + static_cast<std::size_t>(j)] = gi[j];
        }
      }
      if (probing) {
        probe_row(c, 2 + 4 * b, y, dwrow.data(), WD, B.s_d);
        probe_row(c, 3 + 4 * b, y, lnrow.data(), WD, std::sqrt(static_cast<float>(WD)) / 127.0F);
        probe_row(c, 4 + 4 * b, y, girow.data(), E, B.s_g);
        probe_row(c, 5 + 4 * b, y, orow, WD, c.s_a);
      }
    }
  }

  static void project(const Ctx& c, int which, int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const std::int16_t* row = act_row(c, which, y);
      float* out = c.out + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W);
      for (int x = 0; x < c.W; ++x) {
        std::int32_t acc = 0;
        const std::int16_t* a = row + static_cast<std::size_t>(x) * WD;
        for (int k = 0; k < WD; ++k) acc += static_cast<std::int32_t>(a[k]) * c.proj[k];
        out[x] = static_cast<float>(acc) * c.proj_scale + c.proj_b;
      }
    }
  }

  static void rows(const Ctx& c, int stage, int blocks, int y0, int y1) {
    if (stage == 0) {
      quantise_input(c, y0, y1);
    } else if (stage == 1) {
      stem(c, y0, y1);
    } else if (stage < 2 + blocks) {
      block(c, stage - 2, y0, y1);
    } else {
      project(c, blocks % 2, y0, y1);
    }
  }
};

}  // namespace

RowFn row_fn(int wd) {
  if (wd == 16) return &K<16>::rows;
  if (wd == 32) return &K<32>::rows;
  if (wd == 8) return &K<8>::rows;
  return nullptr;
}

}  // namespace msvs::fixedk::MSVS_FIXEDK_NS
