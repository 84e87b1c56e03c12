// Fixed-point row kernels, avx512 build (see fixed_kernels.hpp).
#define MSVS_FIXEDK_NS avx512
// AVX-512 (F, BW, VL, DQ, VNNI, VBMI, VBMI2), chosen at run time when the CPU has it. Empty elsewhere.
#if defined(__x86_64__) && defined(MSVS_HAVE_AVX512_TU)
#define MSVS_FIXEDK_VNNI 1
#include "fixed_kernels.inc"

// Width 16 (the shipped model): hand-written kernels over a planar layout, pixels in the lanes.
//
// Why planar: with one pixel per register (channels-last) the depthwise 7x7 costs a widening and a
// multiply-add per tap and the LayerNorm needs horizontal reductions; that version ran at ~200
// cycles per pixel per block. With pixels in the lanes:
// - depthwise: one int16 plane row loaded at x holds the pairs (x+2i, x+2i+1) in its int32 lanes,
//   so vpdpwssd with the tap pair (w[kx], w[kx+1]) advances 16 even output pixels by two taps, and the
//   same load one pixel later the 16 odd ones: 28 vpdpwssd per pixel for 784 MACs, no shuffles (the
//   7th tap of a row pairs with a zero weight); kBandStep output rows share each load (dw_strip);
// - LayerNorm: the channel sums are vertical adds, the sums of squares vpmaddwd of two channels;
// - the 1x1 layers: vpdpbusd of four channels' u8 (packed per pixel: packs + one in-lane vpshufb)
//   against a broadcast weight quad, 16 pixels per instruction; requantisation and the GELU table
//   (vpermi2b) run on full vectors.
// The arithmetic is the generic kernels' (fixed_kernels.inc) step for step, so the results are
// bit-identical (tests/unit/fusion/test_fixed_encoder.cpp). Layout: fixed_kernels.hpp (planar_row_stride).
namespace msvs::fixedk::avx512 {
namespace {

constexpr __mmask32 kOddWords = 0xAAAAAAAAU;

inline __m512i bcast(std::int32_t v) { return _mm512_set1_epi32(v); }
// A weight quad (four int8) as one int32: the compiler folds it into a broadcast load.
inline std::int32_t quad_at(const std::int8_t* p) {
  std::int32_t v;
  std::memcpy(&v, p, 4);
  return v;
}
inline __mmask16 mask16(int n) {
  return n >= 16 ? static_cast<__mmask16>(0xFFFF) : static_cast<__mmask16>((1U << n) - 1U);
}
inline __mmask32 mask32(int n) {
  return n >= 32 ? static_cast<__mmask32>(0xFFFFFFFFU) : static_cast<__mmask32>((1U << n) - 1U);
}
// Two int32 vectors with values in int16 range -> (a, b) as int16 pairs in each int32 lane.
inline __m512i pair16(__m512i a, __m512i b) { return _mm512_mask_blend_epi16(kOddWords, a, _mm512_slli_epi32(b, 16)); }
// sat(round_half_even(float(acc) * m)) to [lo, hi], as rq15/rq16/rq32: clamping before the rounding
// equals clamping after it (integer bounds), and keeps the conversion in range.
inline __m512i requant(__m512i acc, __m512 m, __m512 lo, __m512 hi) {
  return _mm512_cvtps_epi32(_mm512_min_ps(_mm512_max_ps(_mm512_mul_ps(_mm512_cvtepi32_ps(acc), m), lo), hi));
}
// Four int32 vectors with int8-range values (saturated) -> per-pixel byte quads (v0, v1, v2, v3):
// packs work within 128-bit lanes, leaving [v0 p0-3, v1 p0-3, v2 p0-3, v3 p0-3] per lane; one
// in-lane shuffle puts each pixel's four bytes together.
inline __m512i quads(__m512i v0, __m512i v1, __m512i v2, __m512i v3) {
  const __m512i sh = _mm512_broadcast_i32x4(_mm_setr_epi8(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15));
  const __m512i b = _mm512_packs_epi16(_mm512_packs_epi32(v0, v1), _mm512_packs_epi32(v2, v3));
  return _mm512_shuffle_epi8(b, sh);
}

// Stage 0: the cube rows quantised into band-pair planes.
void quantise(const Ctx& c, int y0, int y1) {
  const std::size_t n = static_cast<std::size_t>(c.W) * static_cast<std::size_t>(c.H);
  const float inv = 1.0F / c.s_in;
  const int CP = (c.C + 1) / 2;
  const __m512 lo = _mm512_set1_ps(-32768.0F), hi = _mm512_set1_ps(32767.0F);
  for (int y = y0; y < y1; ++y) {
    for (int cp = 0; cp < CP; ++cp) {
      std::int32_t* dst = planar_in_row_w(c, cp, y);
      for (int x0 = 0; x0 < c.W; x0 += 16) {
        const __mmask16 m = mask16(c.W - x0);
        auto band = [&](int ch) {
          if (ch >= c.C) return _mm512_setzero_si512();
          const float* src = c.in + static_cast<std::size_t>(ch) * n +
                             static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W) + static_cast<std::size_t>(x0);
          // (src - mean) * scale, then round: the scalar reference's two roundings, in order.
          const __m512 v = _mm512_mul_ps(_mm512_sub_ps(_mm512_maskz_loadu_ps(m, src), _mm512_set1_ps(c.in_mean[ch])),
                                         _mm512_set1_ps(c.in_scale[ch] * inv));
          return _mm512_cvtps_epi32(_mm512_min_ps(_mm512_max_ps(v, lo), hi));
        };
        _mm512_mask_storeu_epi32(dst + x0, m, pair16(band(2 * cp), band(2 * cp + 1)));
      }
    }
  }
}

// Stage 1: the 3x3 stem, 16 pixels x 16 outputs per step, band pairs by vpdpwssd.
void stem(const Ctx& c, int y0, int y1) {
  const int CP = (c.C + 1) / 2;
  const __m512 lo = _mm512_set1_ps(-32768.0F), hi = _mm512_set1_ps(32767.0F);
  for (int y = y0; y < y1; ++y) {
    // Row pointers once per row (the ring slot is a division).
    const std::int32_t* in[3][kPlanarMaxPairs];
    std::int16_t* out[16];
    for (int ky = 0; ky < 3; ++ky)
      for (int cp = 0; cp < CP; ++cp) in[ky][cp] = planar_in_row(c, cp, y - 1 + ky) - 1;
    for (int o = 0; o < 16; ++o) out[o] = planar_row_w(c, 0, o, y);
    for (int x0 = 0; x0 < c.W; x0 += 16) {
      __m512i acc[16];
      for (int o = 0; o < 16; ++o) acc[o] = bcast(c.stem_b[o]);
      for (int ky = 0; ky < 3; ++ky) {
        for (int cp = 0; cp < CP; ++cp) {
          const std::int32_t* r = in[ky][cp] + x0;
          for (int kx = 0; kx < 3; ++kx) {
            const __m512i a = _mm512_loadu_si512(r + kx);
            const std::int32_t* w = c.stem_pw + static_cast<std::size_t>(((ky * 3 + kx) * CP + cp) * 16);
            for (int o = 0; o < 16; ++o) acc[o] = _mm512_dpwssd_epi32(acc[o], a, bcast(w[o]));
          }
        }
      }
      const __mmask16 m = mask16(c.W - x0);
      for (int o = 0; o < 16; ++o)
        _mm256_mask_storeu_epi16(out[o] + x0, m,
                                 _mm512_cvtepi32_epi16(requant(acc[o], _mm512_set1_ps(c.stem_m[o]), lo, hi)));
    }
  }
}

// LayerNorm of a strip's 16 even (d[0]) and 16 odd (d[1]) pixels, one lane each, of the 15-bit
// depthwise output, as y + 128 in u8 quads of channels (4kq .. 4kq+3) per pixel: the u8 operand of
// pw1's vpdpbusd. The two parities go step by step together, so two independent dependency chains
// (sums, square root, division) are in flight rather than one after the other (the tail 3 % faster
// than with one call per parity).
void layer_norm(std::int64_t eps, const __m512i* const d[2], __m512i* const yq[2]) {
  // Mean as round(sum / 16) with floor division (the generic kernel's rule for WD = 16); four
  // partial sums, not one chain.
  __m512i mean[2];
#pragma GCC unroll 2
  for (int s = 0; s < 2; ++s) {
    __m512i s01 = _mm512_add_epi32(d[s][0], d[s][1]), s23 = _mm512_add_epi32(d[s][2], d[s][3]);
    for (int k = 4; k < 16; k += 4) {
      s01 = _mm512_add_epi32(s01, _mm512_add_epi32(d[s][k], d[s][k + 1]));
      s23 = _mm512_add_epi32(s23, _mm512_add_epi32(d[s][k + 2], d[s][k + 3]));
    }
    const __m512i sum = _mm512_add_epi32(s01, s23);
    mean[s] = _mm512_srai_epi32(_mm512_add_epi32(_mm512_slli_epi32(sum, 1), bcast(16)), 5);
  }
  __m512i dc[2][16];
#pragma GCC unroll 2
  for (int s = 0; s < 2; ++s)
    for (int k = 0; k < 16; ++k) dc[s][k] = _mm512_sub_epi32(d[s][k], mean[s]);
  // Sum of squares, exact in uint32: |d| <= 16383 (the depthwise requantisation's clamp), so
  // sum (d - mean)^2 = sum d^2 - 16 mu^2 + 16 (mu - mean)^2 <= 16 * 16383^2 + 4 < 2^32 (mu: the
  // exact mean, |mu - mean| <= 1/2); vpmaddwd of two channels is < 2^31. Widened to int64 once,
  // for eps.
  __m512 rinv[2];
  const __m512i e = _mm512_set1_epi64(eps), one = _mm512_set1_epi64(1);
#pragma GCC unroll 2
  for (int s = 0; s < 2; ++s) {
    __m512i sa = _mm512_setzero_si512(), sb = sa;
    for (int k = 0; k < 16; k += 4) {
      const __m512i p0 = pair16(dc[s][k], dc[s][k + 1]), p1 = pair16(dc[s][k + 2], dc[s][k + 3]);
      sa = _mm512_add_epi32(sa, _mm512_madd_epi16(p0, p0));
      sb = _mm512_add_epi32(sb, _mm512_madd_epi16(p1, p1));
    }
    const __m512i sq = _mm512_add_epi32(sa, sb);
    const __m512i vlo = _mm512_max_epi64(_mm512_add_epi64(e, _mm512_cvtepu32_epi64(_mm512_castsi512_si256(sq))), one);
    const __m512i vhi =
        _mm512_max_epi64(_mm512_add_epi64(e, _mm512_cvtepu32_epi64(_mm512_extracti64x4_epi64(sq, 1))), one);
    // r = 127 / sqrt(v) and y = round(dc * r), as the generic kernel (IEEE, correctly rounded). Its
    // clamp to +-127 never binds (|dc| <= sqrt(v), so |dc * r| <= 127 up to rounding, which stays
    // below 127.5), so it is left out; the packs in quads() saturate regardless.
    const __m512 fv = _mm512_insertf32x8(_mm512_castps256_ps512(_mm512_cvtepi64_ps(vlo)), _mm512_cvtepi64_ps(vhi), 1);
    rinv[s] = _mm512_div_ps(_mm512_set1_ps(127.0F), _mm512_sqrt_ps(fv));
  }
  const __m512i x80 = _mm512_set1_epi8(static_cast<char>(0x80));
  for (int kq = 0; kq < 4; ++kq) {
#pragma GCC unroll 2
    for (int s = 0; s < 2; ++s) {
      __m512i yv[4];
      for (int i = 0; i < 4; ++i)
        yv[i] = _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_cvtepi32_ps(dc[s][4 * kq + i]), rinv[s]));
      yq[s][kq] = _mm512_xor_si512(quads(yv[0], yv[1], yv[2], yv[3]), x80);
    }
  }
}

// pw1 -> GELU -> pw2 -> residual for the 16 even (a) and 16 odd (b) pixels of a strip together, so
// every broadcast weight serves two dot products. rin: the block input rows at the strip start,
// out: the block output rows there (msk: the strip's pixels inside the row).
//
// Written for the out-of-order core rather than in the arithmetic's order (GCC keeps the source
// order on x86: no pre-allocation scheduling). pw1 is software-pipelined: the dot products of
// hidden quad jq + 1 are issued before the requantisation and table lookups of quad jq, whose ~25-
// cycle chain would otherwise leave the dot-product pipes idle; pw2 runs 16 accumulator chains
// (even and odd hidden quads apart, added at the end: wrapping int32 sums, so the order does not
// change the result), and each output channel's residual add, pack and store follow its pw2 at
// once instead of passing through 64 stack vectors. Together the tail takes 18 % less time than
// in source order (the same bits; both versions timed alternately in one process on fixed data,
// best of 60, so the VM's speed phases cancel).
void mlp(const FixedEncoder::Block& B, const __m512i* yqa, const __m512i* yqb, const std::int16_t* const* rin,
         std::int16_t* const* out, int x0, __mmask32 msk) {
  constexpr int E = 64;
  const __m512i x80 = _mm512_set1_epi8(static_cast<char>(0x80));
  const __m512i L0 = _mm512_loadu_si512(B.lut.data()), L1 = _mm512_loadu_si512(B.lut.data() + 64);
  const __m512i L2 = _mm512_loadu_si512(B.lut.data() + 128), L3 = _mm512_loadu_si512(B.lut.data() + 192);
  auto gelu = [&](__m512i g0, __m512i g1, __m512i g2, __m512i g3) {
    const __m512i idx = _mm512_xor_si512(quads(g0, g1, g2, g3), x80);
    const __m512i lo = _mm512_permutex2var_epi8(L0, idx, L1);
    const __m512i hi = _mm512_permutex2var_epi8(L2, idx, L3);
    return _mm512_mask_blend_epi8(_mm512_movepi8_mask(idx), lo, hi);
  };
  // pw1 -> int8 GELU index -> LUT (u8), four hidden channels per quad.
  const std::int8_t* w1q = B.pw1_vnni.data();  // [kq][j][4]
  __m512i hqa[E / 4], hqb[E / 4];
  auto dots = [&](int jq, __m512i* ha, __m512i* hb) {  // hidden channels 4jq .. 4jq+3
    for (int i = 0; i < 4; ++i) ha[i] = hb[i] = bcast(B.pw1_b[static_cast<std::size_t>(4 * jq + i)]);
    for (int kq = 0; kq < 4; ++kq)
      for (int i = 0; i < 4; ++i) {
        const __m512i w = bcast(quad_at(w1q + (kq * E + 4 * jq + i) * 4));
        ha[i] = _mm512_dpbusd_epi32(ha[i], yqa[kq], w);
        hb[i] = _mm512_dpbusd_epi32(hb[i], yqb[kq], w);
      }
  };
  __m512i na[4], nb[4];
  dots(0, na, nb);
  for (int jq = 0; jq < E / 4; ++jq) {
    __m512i ha[4], hb[4];
    for (int i = 0; i < 4; ++i) {
      ha[i] = na[i];
      hb[i] = nb[i];
    }
    if (jq + 1 < E / 4) dots(jq + 1, na, nb);
    // rq8: the packs in quads() saturate to int8 as its clamp does.
    __m512i ga[4], gb[4];
    for (int i = 0; i < 4; ++i) {
      const __m512 m = _mm512_set1_ps(B.pw1_m[static_cast<std::size_t>(4 * jq + i)]);
      ga[i] = _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_cvtepi32_ps(ha[i]), m));
      gb[i] = _mm512_cvtps_epi32(_mm512_mul_ps(_mm512_cvtepi32_ps(hb[i]), m));
    }
    hqa[jq] = gelu(ga[0], ga[1], ga[2], ga[3]);
    hqb[jq] = gelu(gb[0], gb[1], gb[2], gb[3]);
  }
  // pw2 (layer scale folded) -> residual -> store; four output channels at a time.
  const std::int8_t* w2q = B.pw2_vnni.data();  // [jq][k][4]
  // Saturating pack (sat16): [e0-3, o0-3] per 128-bit lane, then one in-lane shuffle to e0 o0 e1 o1 ...
  const __m512i inter = _mm512_broadcast_i32x4(_mm_setr_epi8(0, 1, 8, 9, 2, 3, 10, 11, 4, 5, 12, 13, 6, 7, 14, 15));
  const __m512 lo32 = _mm512_set1_ps(-2147483520.0F), hi32 = _mm512_set1_ps(2147483520.0F);
  for (int k0 = 0; k0 < 16; k0 += 4) {
    __m512i acca[4], accb[4], acca2[4], accb2[4];
    for (int i = 0; i < 4; ++i) {
      acca[i] = accb[i] = bcast(B.pw2_b[static_cast<std::size_t>(k0 + i)]);
      acca2[i] = accb2[i] = _mm512_setzero_si512();
    }
#pragma GCC unroll 16
    for (int jq = 0; jq < E / 4; jq += 2)
      for (int i = 0; i < 4; ++i) {
        const __m512i w = bcast(quad_at(w2q + (jq * 16 + k0 + i) * 4));
        acca[i] = _mm512_dpbusd_epi32(acca[i], hqa[jq], w);
        accb[i] = _mm512_dpbusd_epi32(accb[i], hqb[jq], w);
        const __m512i w2 = bcast(quad_at(w2q + ((jq + 1) * 16 + k0 + i) * 4));
        acca2[i] = _mm512_dpbusd_epi32(acca2[i], hqa[jq + 1], w2);
        accb2[i] = _mm512_dpbusd_epi32(accb2[i], hqb[jq + 1], w2);
      }
    for (int i = 0; i < 4; ++i) {
      acca[i] = _mm512_add_epi32(acca[i], acca2[i]);
      accb[i] = _mm512_add_epi32(accb[i], accb2[i]);
    }
    for (int i = 0; i < 4; ++i) {
      const int k = k0 + i;
      const __m512 m = _mm512_set1_ps(B.pw2_m[static_cast<std::size_t>(k)]);
      const __m512i ra = requant(acca[i], m, lo32, hi32), rb = requant(accb[i], m, lo32, hi32);
      const __m512i rv = _mm512_loadu_si512(rin[k] + x0);
      const __m512i oa = _mm512_add_epi32(_mm512_srai_epi32(_mm512_slli_epi32(rv, 16), 16), ra);
      const __m512i ob = _mm512_add_epi32(_mm512_srai_epi32(rv, 16), rb);
      _mm512_mask_storeu_epi16(out[k] + x0, msk, _mm512_shuffle_epi8(_mm512_packs_epi32(oa, ob), inter));
    }
  }
}

// The depthwise 7x7 of channel k for a strip of 32 pixels of R output rows y .. y + R - 1: rows[r]
// is input row y - 3 + r at the strip start - 3 (the strip start x0 is 64-byte aligned); de[j] /
// dod[j] receive row y + j's even / odd pixels. Tap pair pr needs the row at x0 + 2pr - 3 (even
// outputs) and x0 + 2pr - 2 (odd): a 64-byte load there crosses a cache line, and a line-crossing
// load takes a load port twice (measured: one per cycle, so a dot product with such an operand runs
// at half rate; tools/bench/pipe_probe.cpp). So the operands are made from two aligned loads
// (x0 - 32, x0 or x0, x0 + 32): valignd for the even int16 offsets, vpshrdd (VBMI2) joining two of
// those for the odd ones, two or three shuffles per tap pair and row (8 % faster than the unaligned
// loads on fixed data, 3-5 % of the block in the band). With R output rows every operand feeds R
// rows' dot products (input row r is tap row r - j of row y + j): R = 3 issues 72 aligned loads for
// 168 vpdpwssd.
template <int R>
__attribute__((noinline)) void dw_strip(const FixedEncoder::Block& B, int k, const std::int16_t* const* rows,
                                        __m512i (*de)[16], __m512i (*dod)[16]) {
  const std::int32_t* w = B.dw_pairs.data() + static_cast<std::size_t>(k) * 28;
  const __m512i bias = bcast(B.dw_b[static_cast<std::size_t>(k)]), z = _mm512_setzero_si512();
  // acc[j][0 / 1][pr]: row y + j, even / odd pixels, tap pair pr (four chains per row and parity:
  // one chain would wait on vpdpwssd's latency).
  __m512i acc[R][2][4];
  for (int j = 0; j < R; ++j) {
    for (int q = 0; q < 2; ++q) {
      acc[j][q][0] = bias;
      acc[j][q][1] = acc[j][q][2] = acc[j][q][3] = z;
    }
  }
  // Tap pair pr outer: its seven weights are broadcast once for all rows.
#pragma GCC unroll 4
  for (int pr = 0; pr < 4; ++pr) {
    __m512i wv[7];
    for (int t = 0; t < 7; ++t) wv[t] = bcast(w[t * 4 + pr]);
#pragma GCC unroll 9
    for (int r = 0; r < R + 6; ++r) {
      // le / lo: int16 offsets 2pr - 3 / 2pr - 2 from x0, i.e. int32 pairs shifted by half a lane.
      const std::int16_t* p = rows[r] + 3;
      __m512i le, lo;
      if (pr < 2) {
        const __m512i a = _mm512_load_si512(p - 32), b = _mm512_load_si512(p);
        const __m512i vm2 = _mm512_alignr_epi32(b, a, 15);
        if (pr == 0) {
          le = _mm512_shrdi_epi32(_mm512_alignr_epi32(b, a, 14), vm2, 16);
          lo = vm2;
        } else {
          le = _mm512_shrdi_epi32(vm2, b, 16);
          lo = b;
        }
      } else {
        const __m512i b = _mm512_load_si512(p), cc = _mm512_load_si512(p + 32);
        const __m512i v2 = _mm512_alignr_epi32(cc, b, 1);
        if (pr == 2) {
          le = _mm512_shrdi_epi32(b, v2, 16);
          lo = v2;
        } else {
          const __m512i v4 = _mm512_alignr_epi32(cc, b, 2);
          le = _mm512_shrdi_epi32(v2, v4, 16);
          lo = v4;
        }
      }
#pragma GCC unroll 3
      for (int j = 0; j < R; ++j) {
        const int t = r - j;
        if (t < 0 || t > 6) continue;
        acc[j][0][pr] = _mm512_dpwssd_epi32(acc[j][0][pr], wv[t], le);
        acc[j][1][pr] = _mm512_dpwssd_epi32(acc[j][1][pr], wv[t], lo);
      }
    }
  }
  const __m512 m = _mm512_set1_ps(B.dw_m[static_cast<std::size_t>(k)]);
  const __m512 lo15 = _mm512_set1_ps(-16383.0F), hi15 = _mm512_set1_ps(16383.0F);
  auto sum = [](const __m512i* a) {
    return _mm512_add_epi32(_mm512_add_epi32(a[0], a[1]), _mm512_add_epi32(a[2], a[3]));
  };
  for (int j = 0; j < R; ++j) {
    de[j][k] = requant(sum(acc[j][0]), m, lo15, hi15);
    dod[j][k] = requant(sum(acc[j][1]), m, lo15, hi15);
  }
}

// LayerNorm -> MLP -> residual of one output row's strip (de/dod: its depthwise output; rin: the
// block input row at the strip start; out: the block output row there). Out of line, as dw_strip:
// inlined into planar_block's strip loop (three depthwise variants and the tail in one function)
// the block ran 8 % slower (BM_FixedStage/2/2, alternating runs); a call per strip and row costs
// nothing beside ~1000 cycles of work.
__attribute__((noinline)) void block_tail(const Ctx& c, int b, const __m512i* de, const __m512i* dod,
                                          const std::int16_t* const* rin, std::int16_t* const* out, int x0) {
  __m512i yqe[4], yqo[4];
  const __m512i* const d[2] = {de, dod};
  __m512i* const yq[2] = {yqe, yqo};
  layer_norm(c.ln_eps_q[b], d, yq);
  mlp(c.blocks[b], yqe, yqo, rin, out, x0, mask32(c.W - x0));
}

// Last stage: the 1x1 projection to one channel, 16 pixels per step.
void project(const Ctx& c, int which, int y0, int y1) {
  const __m512 sc = _mm512_set1_ps(c.proj_scale), pb = _mm512_set1_ps(c.proj_b);
  for (int y = y0; y < y1; ++y) {
    float* out = c.out + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W);
    const std::int16_t* rows[16];
    for (int k = 0; k < 16; ++k) rows[k] = planar_row(c, which, k, y);
    for (int x0 = 0; x0 < c.W; x0 += 16) {
      __m512i acc = _mm512_setzero_si512();
      for (int k = 0; k < 16; ++k) {
        // 16 read streams: the hardware prefetchers do not follow them all (stage-by-stage order).
        _mm_prefetch(reinterpret_cast<const char*>(rows[k] + x0 + 256), _MM_HINT_T0);
        const __m512i a = _mm512_cvtepi16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(rows[k] + x0)));
        acc = _mm512_add_epi32(acc, _mm512_mullo_epi32(a, bcast(c.proj[k])));
      }
      _mm512_mask_storeu_ps(out + x0, mask16(c.W - x0), _mm512_add_ps(_mm512_mul_ps(_mm512_cvtepi32_ps(acc), sc), pb));
    }
  }
}

// Stages 2..: one ConvNeXt block over strips of 32 pixels (16 even + 16 odd lanes), kBandStep
// output rows at a time where the range has them (planar_block, dw_strip).
struct Kernels {
  using Acc = __m512i;
  static constexpr int kStrip = 32;
  template <int R>
  static void dw(const FixedEncoder::Block& B, int k, const std::int16_t* const* rows, Acc (*de)[16], Acc (*dod)[16]) {
    dw_strip<R>(B, k, rows, de, dod);
  }
  static void tail(const Ctx& c, int b, const Acc* de, const Acc* dod, const std::int16_t* const* rin,
                   std::int16_t* const* out, int x0) {
    block_tail(c, b, de, dod, rin, out, x0);
  }
  // The pass's n new input rows (the rest were read by the previous pass): 16 channels x n read
  // streams, more than the hardware prefetchers follow (stage by stage they come from memory,
  // measured as stalls on their first loads); four strips ahead (past a row's end on the last
  // strips: a prefetch never faults).
  static void prefetch(const std::int16_t* const* rk, int n) {
    for (int r = 6; r < n + 6; ++r) _mm_prefetch(reinterpret_cast<const char*>(rk[r] + 3 + 128), _MM_HINT_T0);
  }
  static void quantise(const Ctx& c, int y0, int y1) { avx512::quantise(c, y0, y1); }
  static void stem(const Ctx& c, int y0, int y1) { avx512::stem(c, y0, y1); }
  static void block(const Ctx& c, int b, int y0, int y1) { planar_block<Kernels>(c, b, y0, y1); }
  static void project(const Ctx& c, int which, int y0, int y1) { avx512::project(c, which, y0, y1); }
};

}  // namespace
}  // namespace msvs::fixedk::avx512

namespace msvs::fixedk {
RowFn row_fn_avx512(int wd) { return wd == 16 ? &planar_rows<avx512::Kernels> : avx512::row_fn(wd); }
BandFn band_fn_avx512(int wd) { return wd == 16 ? &planar_band<avx512::Kernels> : nullptr; }
}  // namespace msvs::fixedk
#else
#include "fixed_kernels.hpp"
namespace msvs::fixedk {
RowFn row_fn_avx512(int) { return nullptr; }
BandFn band_fn_avx512(int) { return nullptr; }
}  // namespace msvs::fixedk
#endif
