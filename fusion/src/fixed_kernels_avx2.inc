// Fixed-point planar kernels for AVX2 (the x86-64 baseline, no AVX-512), included by
// fixed_kernels_avx2.cpp (namespace avx2) and, with MSVS_AVX2_VNNI, by fixed_kernels_avxvnni.cpp
// (namespace avxvnni, built with -mavxvnni: the VEX-encoded u8 x s8 dot products of Alder Lake and
// later and of Zen 5, chosen at run time when the CPU has them). The AVX-512 kernels' layout,
// schedule and arithmetic (fixed_kernels_avx512.cpp, fixed_kernels.hpp) on 256-bit vectors, for x86
// robot computers without AVX-512. Strips of 16 pixels: 8 even + 8 odd lanes.
//
// What AVX2 lacks, and what stands in for it (each result bit-identical to the scalar reference,
// tests/unit/fusion/test_fixed_encoder.cpp):
// - vpdpwssd (int16 pair dot products, the depthwise and the stem): its VEX form with AVX-VNNI, else
//   vpmaddwd + vpaddd (both wrap modulo 2^32 as vpdpwssd does; the operands never reach the one
//   vpmaddwd overflow, -32768^2 x 2);
// - vpdpbusd (u8 x s8 quads, the 1x1 layers): with AVX-VNNI its VEX form on the AVX-512 kernels'
//   operands (y + 128 and the GELU output as u8); without, vpsignb + vpmaddubsw + vpmaddwd(1) on
//   signed operands, |a| x (w * sign(a)): every pair stays below 2 * 128 * 127 < 2^15, so vpmaddubsw
//   never saturates. Those operands are the LayerNorm output y (int8) and the GELU output h - 128
//   (int8), with their biases in that form (Block::pw1_b_s, pw2_b_s);
// - vpermi2b (the 256-byte GELU table): 16 in-lane vpshufb over the 16-byte slices of the table,
//   merged by a vpblendvb tree on the index's high four bits;
// - vcvtepi64_ps (the LayerNorm variance to float): the uint32 sum plus eps exactly in double,
//   then one rounding to float (the same correctly rounded value);
// - masked stores of int16: the last strip of a row goes through a small buffer.
#include "fixed_kernels.hpp"

#include <immintrin.h>

#include <cstring>

#if defined(MSVS_AVX2_VNNI)
#define MSVS_AVX2_NS avxvnni
#else
#define MSVS_AVX2_NS avx2
#endif

namespace msvs::fixedk::MSVS_AVX2_NS {
namespace {

#if defined(MSVS_AVX2_VNNI)
constexpr bool kVnni = true;
#else
constexpr bool kVnni = false;
#endif

inline __m256i bcast(std::int32_t v) { return _mm256_set1_epi32(v); }
inline std::int32_t quad_at(const std::int8_t* p) {
  std::int32_t v;
  std::memcpy(&v, p, 4);
  return v;
}
// Lanes [0, n) of 8 as an int32 mask (maskload / maskstore).
inline __m256i lanes(int n) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}
// Two int32 vectors with values in int16 range -> (a, b) as int16 pairs in each int32 lane.
inline __m256i pair16(__m256i a, __m256i b) { return _mm256_blend_epi16(a, _mm256_slli_epi32(b, 16), 0xAA); }
// sat(round_half_even(float(acc) * m)) to [lo, hi] (the AVX-512 kernels' requant, op for op).
inline __m256i requant(__m256i acc, __m256 m, __m256 lo, __m256 hi) {
  return _mm256_cvtps_epi32(_mm256_min_ps(_mm256_max_ps(_mm256_mul_ps(_mm256_cvtepi32_ps(acc), m), lo), hi));
}
// Four int32 vectors (int8-range values, saturated) -> per-pixel byte quads (v0, v1, v2, v3).
inline __m256i quads(__m256i v0, __m256i v1, __m256i v2, __m256i v3) {
  const __m256i sh = _mm256_broadcastsi128_si256(_mm_setr_epi8(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15));
  const __m256i b = _mm256_packs_epi16(_mm256_packs_epi32(v0, v1), _mm256_packs_epi32(v2, v3));
  return _mm256_shuffle_epi8(b, sh);
}
// acc + a . w over each int32 lane's two int16 (vpdpwssd with AVX-VNNI, else vpmaddwd + vpaddd).
inline __m256i dot2(__m256i acc, __m256i a, __m256i w) {
#if defined(MSVS_AVX2_VNNI)
  return _mm256_dpwssd_avx_epi32(acc, a, w);
#else
  return _mm256_add_epi32(acc, _mm256_madd_epi16(a, w));
#endif
}
// acc + the sum over four channels of a * w, for a broadcast weight quad w and the quads a: signed
// int8 with |a| given (AVX2), or u8 in a_u (AVX-VNNI; a unused).
inline __m256i dot4(__m256i acc, [[maybe_unused]] __m256i a, __m256i a_u, __m256i w) {
#if defined(MSVS_AVX2_VNNI)
  return _mm256_dpbusd_avx_epi32(acc, a_u, w);
#else
  const __m256i p = _mm256_maddubs_epi16(a_u, _mm256_sign_epi8(w, a));
  return _mm256_add_epi32(acc, _mm256_madd_epi16(p, _mm256_set1_epi16(1)));
#endif
}
// Eight int32 (int16 range) -> eight int16 at dst; the first n only.
inline void store8_i16(std::int16_t* dst, __m256i v, int n) {
  const __m128i p = _mm256_castsi256_si128(_mm256_permute4x64_epi64(_mm256_packs_epi32(v, v), 0x08));
  if (n >= 8) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst), p);
  } else {
    alignas(16) std::int16_t t[8];
    _mm_store_si128(reinterpret_cast<__m128i*>(t), p);
    std::memcpy(dst, t, static_cast<std::size_t>(n) * sizeof(std::int16_t));
  }
}

// Stage 0: the cube rows quantised into band-pair planes.
void quantise(const Ctx& c, int y0, int y1) {
  const std::size_t n = static_cast<std::size_t>(c.W) * static_cast<std::size_t>(c.H);
  const float inv = 1.0F / c.s_in;
  const int CP = (c.C + 1) / 2;
  const __m256 lo = _mm256_set1_ps(-32768.0F), hi = _mm256_set1_ps(32767.0F);
  for (int y = y0; y < y1; ++y) {
    for (int cp = 0; cp < CP; ++cp) {
      std::int32_t* dst = planar_in_row_w(c, cp, y);
      for (int x0 = 0; x0 < c.W; x0 += 8) {
        const __m256i m = lanes(c.W - x0);
        auto band = [&](int ch) {
          if (ch >= c.C) return _mm256_setzero_si256();
          const float* src = c.in + static_cast<std::size_t>(ch) * n +
                             static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W) + static_cast<std::size_t>(x0);
          const __m256 v = _mm256_mul_ps(_mm256_sub_ps(_mm256_maskload_ps(src, m), _mm256_set1_ps(c.in_mean[ch])),
                                         _mm256_set1_ps(c.in_scale[ch] * inv));
          return _mm256_cvtps_epi32(_mm256_min_ps(_mm256_max_ps(v, lo), hi));
        };
        _mm256_maskstore_epi32(dst + x0, m, pair16(band(2 * cp), band(2 * cp + 1)));
      }
    }
  }
}

// Stage 1: the 3x3 stem, 8 pixels x 8 outputs per step (two halves of the 16: AVX2 has 16
// registers), band pairs by dot2.
void stem(const Ctx& c, int y0, int y1) {
  const int CP = (c.C + 1) / 2;
  const __m256 lo = _mm256_set1_ps(-32768.0F), hi = _mm256_set1_ps(32767.0F);
  for (int y = y0; y < y1; ++y) {
    const std::int32_t* in[3][kPlanarMaxPairs];
    std::int16_t* out[16];
    for (int ky = 0; ky < 3; ++ky)
      for (int cp = 0; cp < CP; ++cp) in[ky][cp] = planar_in_row(c, cp, y - 1 + ky) - 1;
    for (int o = 0; o < 16; ++o) out[o] = planar_row_w(c, 0, o, y);
    for (int x0 = 0; x0 < c.W; x0 += 8) {
      for (int o0 = 0; o0 < 16; o0 += 8) {
        __m256i acc[8];
        for (int o = 0; o < 8; ++o) acc[o] = bcast(c.stem_b[o0 + o]);
        for (int ky = 0; ky < 3; ++ky) {
          for (int cp = 0; cp < CP; ++cp) {
            const std::int32_t* r = in[ky][cp] + x0;
            for (int kx = 0; kx < 3; ++kx) {
              const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(r + kx));
              const std::int32_t* w = c.stem_pw + static_cast<std::size_t>(((ky * 3 + kx) * CP + cp) * 16 + o0);
              for (int o = 0; o < 8; ++o) acc[o] = dot2(acc[o], a, bcast(w[o]));
            }
          }
        }
        for (int o = 0; o < 8; ++o)
          store8_i16(out[o0 + o] + x0, requant(acc[o], _mm256_set1_ps(c.stem_m[o0 + o]), lo, hi), c.W - x0);
      }
    }
  }
}

// LayerNorm of 8 pixels (one lane each) of the 15-bit depthwise output d, as signed int8 quads of
// channels (4kq .. 4kq+3) per pixel (yq) and their absolute values or, for AVX-VNNI, y + 128 (ya):
// pw1's operands.
void layer_norm(std::int64_t eps, const __m256i* d, __m256i* yq, __m256i* ya) {
  __m256i s01 = _mm256_add_epi32(d[0], d[1]), s23 = _mm256_add_epi32(d[2], d[3]);
  for (int k = 4; k < 16; k += 4) {
    s01 = _mm256_add_epi32(s01, _mm256_add_epi32(d[k], d[k + 1]));
    s23 = _mm256_add_epi32(s23, _mm256_add_epi32(d[k + 2], d[k + 3]));
  }
  const __m256i sum = _mm256_add_epi32(s01, s23);
  const __m256i mean = _mm256_srai_epi32(_mm256_add_epi32(_mm256_slli_epi32(sum, 1), bcast(16)), 5);
  __m256i dc[16];
  for (int k = 0; k < 16; ++k) dc[k] = _mm256_sub_epi32(d[k], mean);
  // Sum of squares exact in uint32 (|d| <= 16383, see the AVX-512 kernel).
  __m256i sa = _mm256_setzero_si256(), sb = sa;
  for (int k = 0; k < 16; k += 4) {
    const __m256i p0 = pair16(dc[k], dc[k + 1]), p1 = pair16(dc[k + 2], dc[k + 3]);
    sa = _mm256_add_epi32(sa, _mm256_madd_epi16(p0, p0));
    sb = _mm256_add_epi32(sb, _mm256_madd_epi16(p1, p1));
  }
  // v = max(sum + eps, 1) exactly in double (sum - 2^31 as int32, + 2^31 + eps; all below 2^53),
  // then one rounding to float: the int64 -> float conversion of the reference.
  const __m256i sx = _mm256_xor_si256(_mm256_add_epi32(sa, sb), bcast(static_cast<std::int32_t>(0x80000000U)));
  const __m256d off = _mm256_set1_pd(2147483648.0 + static_cast<double>(eps)), one = _mm256_set1_pd(1.0);
  const __m256d vlo = _mm256_max_pd(_mm256_add_pd(_mm256_cvtepi32_pd(_mm256_castsi256_si128(sx)), off), one);
  const __m256d vhi = _mm256_max_pd(_mm256_add_pd(_mm256_cvtepi32_pd(_mm256_extracti128_si256(sx, 1)), off), one);
  const __m256 fv = _mm256_set_m128(_mm256_cvtpd_ps(vhi), _mm256_cvtpd_ps(vlo));
  const __m256 rinv = _mm256_div_ps(_mm256_set1_ps(127.0F), _mm256_sqrt_ps(fv));
  for (int kq = 0; kq < 4; ++kq) {
    __m256i yv[4];
    for (int i = 0; i < 4; ++i) yv[i] = _mm256_cvtps_epi32(_mm256_mul_ps(_mm256_cvtepi32_ps(dc[4 * kq + i]), rinv));
    yq[kq] = quads(yv[0], yv[1], yv[2], yv[3]);
    // The second operand: |y| for the sign trick, y + 128 (u8) for AVX-VNNI.
    ya[kq] = kVnni ? _mm256_xor_si256(yq[kq], _mm256_set1_epi8(static_cast<char>(0x80))) : _mm256_abs_epi8(yq[kq]);
  }
}

// The GELU table at index g + 128 for the signed int8 g in each byte (u8). t[h]: bytes
// 16h .. 16h+15 of the table in both lanes.
inline __m256i gelu_lookup(const __m256i* t, __m256i g) {
  const __m256i u = _mm256_xor_si256(g, _mm256_set1_epi8(static_cast<char>(0x80)));  // g + 128
  const __m256i lo4 = _mm256_and_si256(u, _mm256_set1_epi8(0x0F));
  // vpblendvb selects by each byte's top bit: bit 4 + k of u moved there by a 16-bit shift (the
  // bits shifted in from the neighbouring byte land below the top bit).
  const __m256i m4 = _mm256_slli_epi16(u, 3), m5 = _mm256_slli_epi16(u, 2), m6 = _mm256_slli_epi16(u, 1);
  __m256i l2[4];
  for (int q = 0; q < 4; ++q) {
    const __m256i a0 =
        _mm256_blendv_epi8(_mm256_shuffle_epi8(t[4 * q], lo4), _mm256_shuffle_epi8(t[4 * q + 1], lo4), m4);
    const __m256i a1 =
        _mm256_blendv_epi8(_mm256_shuffle_epi8(t[4 * q + 2], lo4), _mm256_shuffle_epi8(t[4 * q + 3], lo4), m4);
    l2[q] = _mm256_blendv_epi8(a0, a1, m5);
  }
  return _mm256_blendv_epi8(_mm256_blendv_epi8(l2[0], l2[1], m6), _mm256_blendv_epi8(l2[2], l2[3], m6), u);
}

// pw1 -> GELU -> pw2 -> residual for the 8 even (a) and 8 odd (b) pixels of a strip.
void mlp(const FixedEncoder::Block& B, const __m256i* yqa, const __m256i* yaa, const __m256i* yqb, const __m256i* yab,
         const __m256i* resa, const __m256i* resb, __m256i* outa, __m256i* outb) {
  constexpr int E = 64;
  __m256i t[16];
  for (int h = 0; h < 16; ++h)
    t[h] = _mm256_broadcastsi128_si256(_mm_loadu_si128(reinterpret_cast<const __m128i*>(B.lut.data() + 16 * h)));
  const std::int8_t* w1q = B.pw1_vnni.data();  // [kq][j][4]
  __m256i hqa[E / 4], hqb[E / 4];
  for (int jq = 0; jq < E / 4; ++jq) {
    __m256i ga[4], gb[4];
    for (int i = 0; i < 4; ++i) {
      const int j = 4 * jq + i;
      __m256i ha = bcast((kVnni ? B.pw1_b : B.pw1_b_s)[static_cast<std::size_t>(j)]), hb = ha;
      for (int kq = 0; kq < 4; ++kq) {
        const __m256i w = bcast(quad_at(w1q + (kq * E + j) * 4));
        ha = dot4(ha, yqa[kq], yaa[kq], w);
        hb = dot4(hb, yqb[kq], yab[kq], w);
      }
      const __m256 m = _mm256_set1_ps(B.pw1_m[static_cast<std::size_t>(j)]);
      ga[i] = _mm256_cvtps_epi32(_mm256_mul_ps(_mm256_cvtepi32_ps(ha), m));
      gb[i] = _mm256_cvtps_epi32(_mm256_mul_ps(_mm256_cvtepi32_ps(hb), m));
    }
    hqa[jq] = gelu_lookup(t, quads(ga[0], ga[1], ga[2], ga[3]));
    hqb[jq] = gelu_lookup(t, quads(gb[0], gb[1], gb[2], gb[3]));
  }
  // pw2's operands: the table's u8 output (AVX-VNNI), or h - 128 and its absolute value.
  __m256i haa[E / 4], hab[E / 4];
  for (int jq = 0; jq < E / 4; ++jq) {
    if constexpr (kVnni) {
      haa[jq] = hqa[jq];
      hab[jq] = hqb[jq];
    } else {
      const __m256i x80 = _mm256_set1_epi8(static_cast<char>(0x80));
      hqa[jq] = _mm256_xor_si256(hqa[jq], x80);
      hqb[jq] = _mm256_xor_si256(hqb[jq], x80);
      haa[jq] = _mm256_abs_epi8(hqa[jq]);
      hab[jq] = _mm256_abs_epi8(hqb[jq]);
    }
  }
  const std::int8_t* w2q = B.pw2_vnni.data();  // [jq][k][4]
  const __m256 lo32 = _mm256_set1_ps(-2147483520.0F), hi32 = _mm256_set1_ps(2147483520.0F);
  for (int k0 = 0; k0 < 16; k0 += 2) {
    __m256i acca[2], accb[2];
    for (int i = 0; i < 2; ++i)
      acca[i] = accb[i] = bcast((kVnni ? B.pw2_b : B.pw2_b_s)[static_cast<std::size_t>(k0 + i)]);
    for (int jq = 0; jq < E / 4; ++jq)
      for (int i = 0; i < 2; ++i) {
        const __m256i w = bcast(quad_at(w2q + (jq * 16 + k0 + i) * 4));
        acca[i] = dot4(acca[i], hqa[jq], haa[jq], w);
        accb[i] = dot4(accb[i], hqb[jq], hab[jq], w);
      }
    for (int i = 0; i < 2; ++i) {
      const int k = k0 + i;
      const __m256 m = _mm256_set1_ps(B.pw2_m[static_cast<std::size_t>(k)]);
      outa[k] = _mm256_add_epi32(resa[k], requant(acca[i], m, lo32, hi32));
      outb[k] = _mm256_add_epi32(resb[k], requant(accb[i], m, lo32, hi32));
    }
  }
}

// The depthwise 7x7 of channel k for a strip of 16 pixels of R output rows (as the AVX-512
// dw_strip: rows[r] is input row y - 3 + r at the strip start - 3; each load feeds R rows).
template <int R>
void dw_strip(const FixedEncoder::Block& B, int k, const std::int16_t* const* rows, __m256i (*de)[16],
              __m256i (*dod)[16]) {
  const std::int32_t* w = B.dw_pairs.data() + static_cast<std::size_t>(k) * 28;
  __m256i acc[R][2];
  for (int j = 0; j < R; ++j) acc[j][0] = acc[j][1] = bcast(B.dw_b[static_cast<std::size_t>(k)]);
  for (int pr = 0; pr < 4; ++pr) {
    for (int r = 0; r < R + 6; ++r) {
      const __m256i le = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rows[r] + 2 * pr));
      const __m256i lo = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rows[r] + 2 * pr + 1));
      for (int j = 0; j < R; ++j) {
        const int t = r - j;
        if (t < 0 || t > 6) continue;
        const __m256i wv = bcast(w[t * 4 + pr]);
        acc[j][0] = dot2(acc[j][0], le, wv);
        acc[j][1] = dot2(acc[j][1], lo, wv);
      }
    }
  }
  const __m256 m = _mm256_set1_ps(B.dw_m[static_cast<std::size_t>(k)]);
  const __m256 lo15 = _mm256_set1_ps(-16383.0F), hi15 = _mm256_set1_ps(16383.0F);
  for (int j = 0; j < R; ++j) {
    de[j][k] = requant(acc[j][0], m, lo15, hi15);
    dod[j][k] = requant(acc[j][1], m, lo15, hi15);
  }
}

// LayerNorm -> MLP -> residual of one output row's strip.
void block_tail(const Ctx& c, int b, const __m256i* de, const __m256i* dod, const std::int16_t* const* rin,
                std::int16_t* const* out, int x0) {
  __m256i re[16], ro[16];
  for (int k = 0; k < 16; ++k) {
    const __m256i rv = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rin[k] + x0));
    re[k] = _mm256_srai_epi32(_mm256_slli_epi32(rv, 16), 16);
    ro[k] = _mm256_srai_epi32(rv, 16);
  }
  __m256i yqe[4], yae[4], yqo[4], yao[4], oe[16], oo[16];
  layer_norm(c.ln_eps_q[b], de, yqe, yae);
  layer_norm(c.ln_eps_q[b], dod, yqo, yao);
  mlp(c.blocks[b], yqe, yae, yqo, yao, re, ro, oe, oo);
  const int n = c.W - x0;
  const __m256i inter =
      _mm256_broadcastsi128_si256(_mm_setr_epi8(0, 1, 8, 9, 2, 3, 10, 11, 4, 5, 12, 13, 6, 7, 14, 15));
  for (int k = 0; k < 16; ++k) {
    const __m256i v = _mm256_shuffle_epi8(_mm256_packs_epi32(oe[k], oo[k]), inter);
    if (n >= 16) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(out[k] + x0), v);
    } else {
      alignas(32) std::int16_t t[16];
      _mm256_store_si256(reinterpret_cast<__m256i*>(t), v);
      std::memcpy(out[k] + x0, t, static_cast<std::size_t>(n) * sizeof(std::int16_t));
    }
  }
}

// Last stage: the 1x1 projection to one channel, 8 pixels per step.
void project(const Ctx& c, int which, int y0, int y1) {
  const __m256 sc = _mm256_set1_ps(c.proj_scale), pb = _mm256_set1_ps(c.proj_b);
  for (int y = y0; y < y1; ++y) {
    float* out = c.out + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W);
    const std::int16_t* rows[16];
    for (int k = 0; k < 16; ++k) rows[k] = planar_row(c, which, k, y);
    for (int x0 = 0; x0 < c.W; x0 += 8) {
      __m256i acc = _mm256_setzero_si256();
      for (int k = 0; k < 16; ++k) {
        const __m256i a = _mm256_cvtepi16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(rows[k] + x0)));
        acc = _mm256_add_epi32(acc, _mm256_mullo_epi32(a, bcast(c.proj[k])));
      }
      _mm256_maskstore_ps(out + x0, lanes(c.W - x0), _mm256_add_ps(_mm256_mul_ps(_mm256_cvtepi32_ps(acc), sc), pb));
    }
  }
}

// Stages 2..: one ConvNeXt block over strips of 16 pixels (planar_block).
struct Kernels {
  using Acc = __m256i;
  static constexpr int kStrip = 16;
  template <int R>
  static void dw(const FixedEncoder::Block& B, int k, const std::int16_t* const* rows, Acc (*de)[16], Acc (*dod)[16]) {
    dw_strip<R>(B, k, rows, de, dod);
  }
  static void tail(const Ctx& c, int b, const Acc* de, const Acc* dod, const std::int16_t* const* rin,
                   std::int16_t* const* out, int x0) {
    block_tail(c, b, de, dod, rin, out, x0);
  }
  static void prefetch(const std::int16_t* const*, int) {}
  static void quantise(const Ctx& c, int y0, int y1) { MSVS_AVX2_NS::quantise(c, y0, y1); }
  static void stem(const Ctx& c, int y0, int y1) { MSVS_AVX2_NS::stem(c, y0, y1); }
  static void block(const Ctx& c, int b, int y0, int y1) { planar_block<Kernels>(c, b, y0, y1); }
  static void project(const Ctx& c, int which, int y0, int y1) { MSVS_AVX2_NS::project(c, which, y0, y1); }
};

}  // namespace
}  // namespace msvs::fixedk::MSVS_AVX2_NS
#undef MSVS_AVX2_NS
