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
// 2^40 / q truncated, through IEEE double division (correctly rounded on every target: the same
// bits everywhere, and one division instead of a 64-bit integer divide).
inline std::int64_t recip40(std::uint64_t q) {
  return static_cast<std::int64_t>(1099511627776.0 / static_cast<double>(q));
}
inline std::int8_t rq8(std::int32_t acc, float m) {
  float v = std::nearbyint(static_cast<float>(acc) * m);
  v = std::min(std::max(v, -128.0F), 127.0F);
  return static_cast<std::int8_t>(v);
}
inline std::int16_t sat16(std::int32_t v) { return static_cast<std::int16_t>(std::min(std::max(v, -32768), 32767)); }

// Exact floor(sqrt(n)) for n < 2^62: IEEE sqrt is correctly rounded on every target, then corrected.
inline std::uint64_t isqrt(std::uint64_t n) {
  auto s = static_cast<std::uint64_t>(std::sqrt(static_cast<double>(n)));
  while (s * s > n) --s;
  while ((s + 1) * (s + 1) <= n) ++s;
  return s;
}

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
        const std::uint64_t q = isqrt(static_cast<std::uint64_t>(v) << 16);  // sqrt(v) * 2^8
        const std::int64_t inv = recip40(q);
        std::int8_t yq[WD];
        for (int k = 0; k < WD; ++k) {
          const std::int64_t t = (static_cast<std::int64_t>(dc[k]) * (127 * 256) * inv + (std::int64_t{1} << 39)) >> 40;
          yq[k] = static_cast<std::int8_t>(std::min<std::int64_t>(std::max<std::int64_t>(t, -127), 127));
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

#if defined(MSVS_FIXEDK_VNNI)
  // AVX-512 (BW, DQ, VNNI, VBMI) block for WD = 16: one pixel's 16 channels per zmm, the dw taps
  // as int32 multiply-adds, the 1x1 layers as u8 x s8 dot products (vpdpbusd), GELU as a 256-byte
  // table in four registers (vpermi2b). Same arithmetic as the generic path, bit for bit.
  static void block16(const Ctx& c, int b, int y0, int y1) {
    const FixedEncoder::Block& B = c.blocks[b];
    const int src = b % 2, dst = (b + 1) % 2;
    const std::size_t stride = static_cast<std::size_t>(c.W + PADW) * 16;
    // Each weight as the int16 pair (w, 0) in an int32 lane: vpmaddwd then multiplies the low int16
    // of the sign-extended activation by w and its high half by 0 (cheaper than vpmulld).
    __m512i wdw[49];
    for (int t = 0; t < 49; ++t)
      wdw[t] = _mm512_and_si512(
          _mm512_cvtepi8_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(B.dw.data() + t * 16))),
          _mm512_set1_epi32(0xFFFF));
    const __m512i bdw = _mm512_loadu_si512(B.dw_b.data());
    const __m512 mdw = _mm512_loadu_ps(B.dw_m.data());
    const __m512i lim15 = _mm512_set1_epi32(16383), nlim15 = _mm512_set1_epi32(-16383);
    __m512i b1[4];
    __m512 m1[4];
    for (int q = 0; q < 4; ++q) {
      b1[q] = _mm512_loadu_si512(B.pw1_b.data() + 16 * q);
      m1[q] = _mm512_loadu_ps(B.pw1_m.data() + 16 * q);
    }
    const __m512i L0 = _mm512_loadu_si512(B.lut.data()), L1 = _mm512_loadu_si512(B.lut.data() + 64);
    const __m512i L2 = _mm512_loadu_si512(B.lut.data() + 128), L3 = _mm512_loadu_si512(B.lut.data() + 192);
    const __m512i b2 = _mm512_loadu_si512(B.pw2_b.data());
    const __m512 m2 = _mm512_loadu_ps(B.pw2_m.data());
    const __m512i k32512 = _mm512_set1_epi32(127 * 256);
    const __m512i half40 = _mm512_set1_epi64(std::int64_t{1} << 39);
    const __m512i l127 = _mm512_set1_epi64(127), n127 = _mm512_set1_epi64(-127);
    const std::int8_t* w1 = B.pw1_vnni.data();
    const std::int8_t* w2 = B.pw2_vnni.data();
    alignas(64) std::uint8_t hb[64];
    for (int y = y0; y < y1; ++y) {
      const std::int16_t* in_c = act_row(c, src, y);
      std::int16_t* orow = act_row(c, dst, y);
      // Groups of 8 pixels: depthwise and LayerNorm statistics per pixel, then the square roots and
      // reciprocals of the group in one vector (exact: floor(sqrt) of an integer < 2^52 in double is
      // the integer square root, and the division is the scalar reference's), then the rest.
      for (int xg = 0; xg < c.W; xg += 8) {
        const int gn = std::min(8, c.W - xg);
        alignas(64) std::int32_t dcs[8][16];
        alignas(64) std::int64_t vs[8] = {1, 1, 1, 1, 1, 1, 1, 1};
        alignas(64) std::int64_t invs[8];
        for (int i = 0; i < gn; ++i) {
          const int x = xg + i;
          const std::int16_t* base = in_c - 3 * stride + static_cast<std::size_t>(x - 3) * 16;
          __m512i acc = bdw;
          for (int ky = 0; ky < 7; ++ky) {
            const std::int16_t* r = base + static_cast<std::size_t>(ky) * stride;
            for (int kx = 0; kx < 7; ++kx) {
              const __m512i a =
                  _mm512_cvtepi16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(r + kx * 16)));
              acc = _mm512_add_epi32(acc, _mm512_madd_epi16(a, wdw[ky * 7 + kx]));
            }
          }
          __m512i d = _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_cvtepi32_ps(acc), mdw));
          d = _mm512_max_epi32(_mm512_min_epi32(d, lim15), nlim15);
          const std::int32_t sum = _mm512_reduce_add_epi32(d);
          const std::int32_t mean = (2 * sum + 16) >> 5;
          const __m512i dci = _mm512_sub_epi32(d, _mm512_set1_epi32(mean));
          _mm512_store_si512(dcs[i], dci);
          const __m512i sq = _mm512_mullo_epi32(dci, dci);
          std::int64_t v =
              _mm512_reduce_add_epi64(_mm512_add_epi64(_mm512_cvtepi32_epi64(_mm512_castsi512_si256(sq)),
                                                       _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(sq, 1))));
          v += c.ln_eps_q[b];
          vs[i] = v < 1 ? 1 : v;
        }
        {
          const __m512d nd = _mm512_cvtepi64_pd(_mm512_slli_epi64(_mm512_load_si512(vs), 16));
          const __m512d q = _mm512_roundscale_pd(_mm512_sqrt_pd(nd), _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
          _mm512_store_si512(invs, _mm512_cvttpd_epi64(_mm512_div_pd(_mm512_set1_pd(1099511627776.0), q)));
        }
        for (int i = 0; i < gn; ++i) {
          const int x = xg + i;
          const __m512i dc = _mm512_load_si512(dcs[i]);
          const std::int64_t inv = invs[i];
          const __m512i s = _mm512_mullo_epi32(dc, k32512);
          const __m512i iv = _mm512_set1_epi64(inv);
          __m512i tlo = _mm512_srai_epi64(
              _mm512_add_epi64(_mm512_mullo_epi64(_mm512_cvtepi32_epi64(_mm512_castsi512_si256(s)), iv), half40), 40);
          __m512i thi = _mm512_srai_epi64(
              _mm512_add_epi64(_mm512_mullo_epi64(_mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(s, 1)), iv), half40),
              40);
          tlo = _mm512_max_epi64(_mm512_min_epi64(tlo, l127), n127);
          thi = _mm512_max_epi64(_mm512_min_epi64(thi, l127), n127);
          // y + 128 as u8 (16 bytes).
          const __m128i yq = _mm_unpacklo_epi64(_mm512_cvtepi64_epi8(tlo), _mm512_cvtepi64_epi8(thi));
          alignas(16) std::uint8_t yu[16];
          _mm_store_si128(reinterpret_cast<__m128i*>(yu), _mm_xor_si128(yq, _mm_set1_epi8(static_cast<char>(0x80))));
          std::int32_t quad[4];
          std::memcpy(quad, yu, 16);
          // pw1 -> GELU index (int8) -> LUT (u8).
          __m128i g8[4];
          for (int q = 0; q < 4; ++q) {
            __m512i h = b1[q];
            for (int kq = 0; kq < 4; ++kq)
              h = _mm512_dpbusd_epi32(
                  h, _mm512_set1_epi32(quad[kq]),
                  _mm512_loadu_si512(w1 + (static_cast<std::size_t>(kq) * 64 + 16 * static_cast<std::size_t>(q)) * 4));
            g8[q] = _mm512_cvtsepi32_epi8(_mm512_cvtps_epi32(_mm512_mul_ps(_mm512_cvtepi32_ps(h), m1[q])));
          }
          const __m512i gi = _mm512_inserti32x4(
              _mm512_inserti32x4(_mm512_inserti32x4(_mm512_castsi128_si512(g8[0]), g8[1], 1), g8[2], 2), g8[3], 3);
          const __m512i idx = _mm512_xor_si512(gi, _mm512_set1_epi8(static_cast<char>(0x80)));
          const __m512i lo = _mm512_permutex2var_epi8(L0, idx, L1);
          const __m512i hi = _mm512_permutex2var_epi8(L2, idx, L3);
          const __m512i hq = _mm512_mask_blend_epi8(_mm512_movepi8_mask(idx), lo, hi);
          _mm512_store_si512(hb, hq);
          // pw2 -> residual.
          __m512i p2[4] = {b2, _mm512_setzero_si512(), _mm512_setzero_si512(), _mm512_setzero_si512()};
          for (int jq = 0; jq < 16; ++jq) {
            std::int32_t qd;
            std::memcpy(&qd, hb + 4 * jq, 4);
            p2[jq & 3] = _mm512_dpbusd_epi32(p2[jq & 3], _mm512_set1_epi32(qd),
                                             _mm512_loadu_si512(w2 + static_cast<std::size_t>(jq) * 64));
          }
          const __m512i a2 = _mm512_add_epi32(_mm512_add_epi32(p2[0], p2[1]), _mm512_add_epi32(p2[2], p2[3]));
          const __m512i r = _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_cvtepi32_ps(a2), m2));
          const __m512i res = _mm512_cvtepi16_epi32(
              _mm256_loadu_si256(reinterpret_cast<const __m256i*>(in_c + static_cast<std::size_t>(x) * 16)));
          _mm256_storeu_si256(reinterpret_cast<__m256i*>(orow + static_cast<std::size_t>(x) * 16),
                              _mm512_cvtsepi32_epi16(_mm512_add_epi32(res, r)));
        }
      }
    }
  }
#endif

#if defined(MSVS_FIXEDK_VNNI)
  // Stem as int16 pair dot products (vpdpwssd): two (kx, c) taps per instruction.
  static void stem16(const Ctx& c, int y0, int y1) {
    const auto C = static_cast<std::size_t>(c.C);
    const std::size_t in_stride = static_cast<std::size_t>(c.W + 2) * C;
    const int pairs = (3 * c.C + 1) / 2;
    const __m512i bs = _mm512_loadu_si512(c.stem_b);
    const __m512 ms = _mm512_loadu_ps(c.stem_m);
    for (int y = y0; y < y1; ++y) {
      std::int16_t* orow = act_row(c, 0, y);
      for (int x = 0; x < c.W; ++x) {
        // Four chains: one vpdpwssd chain would be bound by its latency.
        __m512i a0 = bs, a1 = _mm512_setzero_si512(), a2 = _mm512_setzero_si512(), a3 = _mm512_setzero_si512();
        for (int ky = 0; ky < 3; ++ky) {
          const std::int16_t* ip =
              c.in_q + static_cast<std::size_t>(y + ky) * in_stride + static_cast<std::size_t>(x) * C;
          const std::int16_t* wp = c.stem_pairs + static_cast<std::size_t>(ky * pairs) * 32;
          auto tap = [&](__m512i acc, int p) {
            std::int32_t pr;
            std::memcpy(&pr, ip + 2 * p, 4);
            return _mm512_dpwssd_epi32(acc, _mm512_set1_epi32(pr), _mm512_loadu_si512(wp + 32 * p));
          };
          int p = 0;
          for (; p + 4 <= pairs; p += 4) {
            a0 = tap(a0, p);
            a1 = tap(a1, p + 1);
            a2 = tap(a2, p + 2);
            a3 = tap(a3, p + 3);
          }
          for (; p < pairs; ++p) a0 = tap(a0, p);
        }
        __m512i ac[4] = {a0, a1, a2, a3};
        const __m512i acc = _mm512_add_epi32(_mm512_add_epi32(ac[0], ac[1]), _mm512_add_epi32(ac[2], ac[3]));
        const __m512i r = _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_cvtepi32_ps(acc), ms));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(orow + static_cast<std::size_t>(x) * 16),
                            _mm512_cvtsepi32_epi16(r));
      }
    }
  }

  // Input quantisation, 16 pixels per step, then a small transpose to channels-last.
  static void quantise16(const Ctx& c, int y0, int y1) {
    const std::size_t n = static_cast<std::size_t>(c.W) * static_cast<std::size_t>(c.H);
    const float inv = 1.0F / c.s_in;
    alignas(64) std::int16_t t[64][16];
    for (int y = y0; y < y1; ++y) {
      std::int16_t* row = c.in_q + (static_cast<std::size_t>(y + 1) * static_cast<std::size_t>(c.W + 2) + 1) *
                                       static_cast<std::size_t>(c.C);
      int x = 0;
      for (; x + 16 <= c.W && c.C <= 64; x += 16) {
        for (int ch = 0; ch < c.C; ++ch) {
          const float* src =
              c.in + static_cast<std::size_t>(ch) * n + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W) + x;
          const __m512 v = _mm512_mul_ps(_mm512_sub_ps(_mm512_loadu_ps(src), _mm512_set1_ps(c.in_mean[ch])),
                                         _mm512_set1_ps(c.in_scale[ch] * inv));
          _mm256_store_si256(reinterpret_cast<__m256i*>(t[ch]), _mm512_cvtsepi32_epi16(_mm512_cvtps_epi32(v)));
        }
        for (int i = 0; i < 16; ++i)
          for (int ch = 0; ch < c.C; ++ch)
            row[static_cast<std::size_t>(x + i) * static_cast<std::size_t>(c.C) + static_cast<std::size_t>(ch)] =
                t[ch][i];
      }
      for (; x < c.W; ++x) {
        for (int ch = 0; ch < c.C; ++ch) {
          const float* src =
              c.in + static_cast<std::size_t>(ch) * n + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W);
          float v = std::nearbyint((src[x] - c.in_mean[ch]) * (c.in_scale[ch] * inv));
          v = std::min(std::max(v, -32768.0F), 32767.0F);
          row[static_cast<std::size_t>(x) * static_cast<std::size_t>(c.C) + static_cast<std::size_t>(ch)] =
              static_cast<std::int16_t>(v);
        }
      }
    }
  }
#endif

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
#if defined(MSVS_FIXEDK_VNNI)
    if constexpr (WD == 16) {
      if (stage == 0) return quantise16(c, y0, y1);
      if (stage == 1 && (c.probe == nullptr || !c.probe->on())) return stem16(c, y0, y1);
    }
#endif
    if (stage == 0) {
      quantise_input(c, y0, y1);
    } else if (stage == 1) {
      stem(c, y0, y1);
    } else if (stage < 2 + blocks) {
#if defined(MSVS_FIXEDK_VNNI)
      if constexpr (WD == 16) {
        if (c.probe == nullptr || !c.probe->on()) {
          block16(c, stage - 2, y0, y1);
          return;
        }
      }
#endif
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
