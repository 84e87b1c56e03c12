// Fixed-point planar kernels, NEON with the dot-product extension (ARMv8.2 FEAT_DotProd: Cortex-A76
// and later, the Jetson Orin's A78AE; chosen at run time, else the compiler-vectorised baseline):
// the x86 planar kernels' layout and banded schedule (fixed_kernels.hpp) on 128-bit vectors,
// strips of 8 consecutive pixels (two halves of 4 lanes), every result bit-identical to the scalar
// reference (tests/unit/fusion/test_fixed_encoder.cpp, run under qemu-aarch64):
// - depthwise 7x7: vmlal_n_s16 of 8 input pixels by each tap's weight (widening, exact), one load
//   per input row and tap column feeding the kBandStep output rows it is a tap row of;
// - stem: the band-pair planes (two bands per int32 lane) times (w[b0], w[b1]) by vmlal_s16, the
//   two bands' sums joined by one pairwise add at the end;
// - the 1x1 layers: sdot (vdotq_s32) of each pixel's four-channel int8 quad with a weight quad, on
//   signed operands as the AVX2 kernels (y, and the GELU output - 128; biases Block::pw*_b_s);
// - GELU: the 256-byte table as four 64-byte tbl/tbx lookups;
// - the variance to float: the uint32 sum plus eps exactly in double, then one rounding.
// Rounding: vcvtnq_s32_f32 is round-half-even as the reference's nearbyint; no fused multiply-add
// (separate vmulq/vaddq, FMA contraction off for this file).
#include "fixed_kernels.hpp"

#if defined(__aarch64__) && defined(__ARM_FEATURE_DOTPROD)
#include <arm_neon.h>
#include <asm/hwcap.h>
#include <sys/auxv.h>

#include <cstring>

namespace msvs::fixedk::neon {
namespace {

inline int32x4_t dup(std::int32_t v) { return vdupq_n_s32(v); }
inline std::int32_t quad_at(const std::int8_t* p) {
  std::int32_t v;
  std::memcpy(&v, p, 4);
  return v;
}
inline int8x16_t quad_dup(const std::int8_t* p) { return vreinterpretq_s8_s32(vdupq_n_s32(quad_at(p))); }
inline int32x4_t requant(int32x4_t acc, float32x4_t m, float32x4_t lo, float32x4_t hi) {
  return vcvtnq_s32_f32(vminq_f32(vmaxq_f32(vmulq_f32(vcvtq_f32_s32(acc), m), lo), hi));
}
// Four int32 vectors (4 pixels each, int8-range values, saturated) -> per-pixel byte quads.
inline int8x16_t quads(int32x4_t v0, int32x4_t v1, int32x4_t v2, int32x4_t v3) {
  static const std::uint8_t kIdx[16] = {0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15};
  const int16x8_t a = vcombine_s16(vqmovn_s32(v0), vqmovn_s32(v1)), b = vcombine_s16(vqmovn_s32(v2), vqmovn_s32(v3));
  return vqtbl1q_s8(vcombine_s8(vqmovn_s16(a), vqmovn_s16(b)), vld1q_u8(kIdx));
}

// Stage 0: the cube rows quantised into band-pair planes (4 pixels per step; the last step of a
// row through a padded buffer).
void quantise(const Ctx& c, int y0, int y1) {
  const std::size_t n = static_cast<std::size_t>(c.W) * static_cast<std::size_t>(c.H);
  const float inv = 1.0F / c.s_in;
  const int CP = (c.C + 1) / 2;
  const float32x4_t lo = vdupq_n_f32(-32768.0F), hi = vdupq_n_f32(32767.0F);
  for (int y = y0; y < y1; ++y) {
    for (int cp = 0; cp < CP; ++cp) {
      std::int32_t* dst = planar_in_row_w(c, cp, y);
      for (int x0 = 0; x0 < c.W; x0 += 4) {
        const int m = std::min(4, c.W - x0);
        auto band = [&](int ch) {
          if (ch >= c.C) return vdupq_n_s32(0);
          const float* src = c.in + static_cast<std::size_t>(ch) * n +
                             static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W) + static_cast<std::size_t>(x0);
          float t[4] = {0, 0, 0, 0};
          std::memcpy(t, src, static_cast<std::size_t>(m) * sizeof(float));
          const float32x4_t v =
              vmulq_f32(vsubq_f32(vld1q_f32(t), vdupq_n_f32(c.in_mean[ch])), vdupq_n_f32(c.in_scale[ch] * inv));
          return vcvtnq_s32_f32(vminq_f32(vmaxq_f32(v, lo), hi));
        };
        const int32x4_t a = band(2 * cp), b = band(2 * cp + 1);
        // (a, b) as int16 pairs: b << 16 inserted over a's low half.
        const int32x4_t p = vsliq_n_s32(a, b, 16);
        if (m == 4) {
          vst1q_s32(dst + x0, p);
        } else {
          std::int32_t t[4];
          vst1q_s32(t, p);
          std::memcpy(dst + x0, t, static_cast<std::size_t>(m) * sizeof(std::int32_t));
        }
      }
    }
  }
}

inline void store_i16(std::int16_t* dst, int16x4_t v, int n) {
  if (n >= 4) {
    vst1_s16(dst, v);
  } else {
    std::int16_t t[4];
    vst1_s16(t, v);
    std::memcpy(dst, t, static_cast<std::size_t>(n) * sizeof(std::int16_t));
  }
}

// Stage 1: the 3x3 stem, 4 pixels x 8 outputs per step (two halves of the 16).
void stem(const Ctx& c, int y0, int y1) {
  const int CP = (c.C + 1) / 2;
  const float32x4_t lo = vdupq_n_f32(-32768.0F), hi = vdupq_n_f32(32767.0F);
  for (int y = y0; y < y1; ++y) {
    const std::int32_t* in[3][kPlanarMaxPairs];
    std::int16_t* out[16];
    for (int ky = 0; ky < 3; ++ky)
      for (int cp = 0; cp < CP; ++cp) in[ky][cp] = planar_in_row(c, cp, y - 1 + ky) - 1;
    for (int o = 0; o < 16; ++o) out[o] = planar_row_w(c, 0, o, y);
    for (int x0 = 0; x0 < c.W; x0 += 4) {
      for (int o0 = 0; o0 < 16; o0 += 8) {
        // acc[o][0]: (b0, b1) terms of pixels 0, 1; acc[o][1]: of pixels 2, 3.
        int32x4_t acc[8][2];
        for (int o = 0; o < 8; ++o) acc[o][0] = acc[o][1] = dup(0);
        for (int ky = 0; ky < 3; ++ky) {
          for (int cp = 0; cp < CP; ++cp) {
            const std::int32_t* r = in[ky][cp] + x0;
            for (int kx = 0; kx < 3; ++kx) {
              const int16x8_t a = vld1q_s16(reinterpret_cast<const std::int16_t*>(r + kx));
              const std::int32_t* w = c.stem_pw + static_cast<std::size_t>(((ky * 3 + kx) * CP + cp) * 16 + o0);
              for (int o = 0; o < 8; ++o) {
                const int16x4_t wv = vreinterpret_s16_s32(vdup_n_s32(w[o]));  // (w[b0], w[b1]) twice
                acc[o][0] = vmlal_s16(acc[o][0], vget_low_s16(a), wv);
                acc[o][1] = vmlal_s16(acc[o][1], vget_high_s16(a), wv);
              }
            }
          }
        }
        for (int o = 0; o < 8; ++o) {
          const int32x4_t s = vaddq_s32(vpaddq_s32(acc[o][0], acc[o][1]), dup(c.stem_b[o0 + o]));
          store_i16(out[o0 + o] + x0, vqmovn_s32(requant(s, vdupq_n_f32(c.stem_m[o0 + o]), lo, hi)), c.W - x0);
        }
      }
    }
  }
}

// LayerNorm of 4 pixels of the 15-bit depthwise output d, as signed int8 quads of channels
// (4kq .. 4kq+3) per pixel.
void layer_norm(std::int64_t eps, const int32x4_t* d, int8x16_t* yq) {
  int32x4_t s01 = vaddq_s32(d[0], d[1]), s23 = vaddq_s32(d[2], d[3]);
  for (int k = 4; k < 16; k += 4) {
    s01 = vaddq_s32(s01, vaddq_s32(d[k], d[k + 1]));
    s23 = vaddq_s32(s23, vaddq_s32(d[k + 2], d[k + 3]));
  }
  const int32x4_t sum = vaddq_s32(s01, s23);
  const int32x4_t mean = vshrq_n_s32(vaddq_s32(vshlq_n_s32(sum, 1), dup(16)), 5);
  int32x4_t dc[16];
  for (int k = 0; k < 16; ++k) dc[k] = vsubq_s32(d[k], mean);
  // Sum of squares exact in uint32 (|d| <= 16383, see the AVX-512 kernel; each square < 2^30).
  int32x4_t sa = dup(0), sb = sa;
  for (int k = 0; k < 16; k += 2) {
    sa = vmlaq_s32(sa, dc[k], dc[k]);
    sb = vmlaq_s32(sb, dc[k + 1], dc[k + 1]);
  }
  const uint32x4_t s = vreinterpretq_u32_s32(vaddq_s32(sa, sb));
  const float64x2_t e = vdupq_n_f64(static_cast<double>(eps)), one = vdupq_n_f64(1.0);
  const float64x2_t vlo = vmaxq_f64(vaddq_f64(vcvtq_f64_u64(vmovl_u32(vget_low_u32(s))), e), one);
  const float64x2_t vhi = vmaxq_f64(vaddq_f64(vcvtq_f64_u64(vmovl_high_u32(s)), e), one);
  const float32x4_t fv = vcombine_f32(vcvt_f32_f64(vlo), vcvt_f32_f64(vhi));
  const float32x4_t rinv = vdivq_f32(vdupq_n_f32(127.0F), vsqrtq_f32(fv));
  for (int kq = 0; kq < 4; ++kq) {
    int32x4_t yv[4];
    for (int i = 0; i < 4; ++i) yv[i] = vcvtnq_s32_f32(vmulq_f32(vcvtq_f32_s32(dc[4 * kq + i]), rinv));
    yq[kq] = quads(yv[0], yv[1], yv[2], yv[3]);
  }
}

// pw1 -> GELU -> pw2 -> residual for the two halves (a, b) of a strip.
void mlp(const FixedEncoder::Block& B, const int8x16_t* yqa, const int8x16_t* yqb, const int32x4_t* resa,
         const int32x4_t* resb, int32x4_t* outa, int32x4_t* outb) {
  constexpr int E = 64;
  const uint8x16x4_t t0 = vld1q_u8_x4(B.lut.data()), t1 = vld1q_u8_x4(B.lut.data() + 64);
  const uint8x16x4_t t2 = vld1q_u8_x4(B.lut.data() + 128), t3 = vld1q_u8_x4(B.lut.data() + 192);
  const uint8x16_t x80 = vdupq_n_u8(0x80), c64 = vdupq_n_u8(64);
  // The table at g + 128 for the int8 GELU index g, minus 128 (pw2's signed operand): tbx leaves the
  // lanes whose index is out of its 64 bytes untouched.
  auto gelu = [&](int8x16_t g) {
    const uint8x16_t u = veorq_u8(vreinterpretq_u8_s8(g), x80);
    uint8x16_t r = vqtbl4q_u8(t0, u);
    const uint8x16_t u1 = vsubq_u8(u, c64), u2 = vsubq_u8(u1, c64), u3 = vsubq_u8(u2, c64);
    r = vqtbx4q_u8(r, t1, u1);
    r = vqtbx4q_u8(r, t2, u2);
    r = vqtbx4q_u8(r, t3, u3);
    return vreinterpretq_s8_u8(veorq_u8(r, x80));
  };
  const std::int8_t* w1q = B.pw1_vnni.data();  // [kq][j][4]
  int8x16_t hqa[E / 4], hqb[E / 4];
  for (int jq = 0; jq < E / 4; ++jq) {
    int32x4_t ga[4], gb[4];
    for (int i = 0; i < 4; ++i) {
      const int j = 4 * jq + i;
      int32x4_t ha = dup(B.pw1_b_s[static_cast<std::size_t>(j)]), hb = ha;
      for (int kq = 0; kq < 4; ++kq) {
        const int8x16_t w = quad_dup(w1q + (kq * E + j) * 4);
        ha = vdotq_s32(ha, yqa[kq], w);
        hb = vdotq_s32(hb, yqb[kq], w);
      }
      const float32x4_t m = vdupq_n_f32(B.pw1_m[static_cast<std::size_t>(j)]);
      ga[i] = vcvtnq_s32_f32(vmulq_f32(vcvtq_f32_s32(ha), m));
      gb[i] = vcvtnq_s32_f32(vmulq_f32(vcvtq_f32_s32(hb), m));
    }
    hqa[jq] = gelu(quads(ga[0], ga[1], ga[2], ga[3]));
    hqb[jq] = gelu(quads(gb[0], gb[1], gb[2], gb[3]));
  }
  const std::int8_t* w2q = B.pw2_vnni.data();  // [jq][k][4]
  const float32x4_t lo32 = vdupq_n_f32(-2147483520.0F), hi32 = vdupq_n_f32(2147483520.0F);
  for (int k0 = 0; k0 < 16; k0 += 4) {
    int32x4_t acca[4], accb[4];
    for (int i = 0; i < 4; ++i) acca[i] = accb[i] = dup(B.pw2_b_s[static_cast<std::size_t>(k0 + i)]);
    for (int jq = 0; jq < E / 4; ++jq)
      for (int i = 0; i < 4; ++i) {
        const int8x16_t w = quad_dup(w2q + (jq * 16 + k0 + i) * 4);
        acca[i] = vdotq_s32(acca[i], hqa[jq], w);
        accb[i] = vdotq_s32(accb[i], hqb[jq], w);
      }
    for (int i = 0; i < 4; ++i) {
      const int k = k0 + i;
      const float32x4_t m = vdupq_n_f32(B.pw2_m[static_cast<std::size_t>(k)]);
      outa[k] = vaddq_s32(resa[k], requant(acca[i], m, lo32, hi32));
      outb[k] = vaddq_s32(resb[k], requant(accb[i], m, lo32, hi32));
    }
  }
}

// The depthwise 7x7 of channel k for a strip of 8 pixels of R output rows: rows[r] is input row
// y - 3 + r at the strip start - 3; da[j] / db[j] receive row y + j's pixels 0-3 / 4-7.
template <int R>
void dw_strip(const FixedEncoder::Block& B, int k, const std::int16_t* const* rows, int32x4_t (*da)[16],
              int32x4_t (*db)[16]) {
  int32x4_t acc[R][2];
  for (int j = 0; j < R; ++j) acc[j][0] = acc[j][1] = dup(B.dw_b[static_cast<std::size_t>(k)]);
  const std::int8_t* w = B.dw.data() + k;  // [ky][kx][16]
  for (int r = 0; r < R + 6; ++r) {
    for (int kx = 0; kx < 7; ++kx) {
      const int16x8_t a = vld1q_s16(rows[r] + kx);
      for (int j = 0; j < R; ++j) {
        const int t = r - j;
        if (t < 0 || t > 6) continue;
        const std::int16_t wt = w[(t * 7 + kx) * 16];
        acc[j][0] = vmlal_n_s16(acc[j][0], vget_low_s16(a), wt);
        acc[j][1] = vmlal_high_n_s16(acc[j][1], a, wt);
      }
    }
  }
  const float32x4_t m = vdupq_n_f32(B.dw_m[static_cast<std::size_t>(k)]);
  const float32x4_t lo15 = vdupq_n_f32(-16383.0F), hi15 = vdupq_n_f32(16383.0F);
  for (int j = 0; j < R; ++j) {
    da[j][k] = requant(acc[j][0], m, lo15, hi15);
    db[j][k] = requant(acc[j][1], m, lo15, hi15);
  }
}

void block_tail(const Ctx& c, int b, const int32x4_t* da, const int32x4_t* db, const std::int16_t* const* rin,
                std::int16_t* const* out, int x0) {
  int32x4_t ra[16], rb[16];
  for (int k = 0; k < 16; ++k) {
    const int16x8_t rv = vld1q_s16(rin[k] + x0);
    ra[k] = vmovl_s16(vget_low_s16(rv));
    rb[k] = vmovl_high_s16(rv);
  }
  int8x16_t yqa[4], yqb[4];
  int32x4_t oa[16], ob[16];
  layer_norm(c.ln_eps_q[b], da, yqa);
  layer_norm(c.ln_eps_q[b], db, yqb);
  mlp(c.blocks[b], yqa, yqb, ra, rb, oa, ob);
  const int n = c.W - x0;
  for (int k = 0; k < 16; ++k) {
    const int16x8_t v = vcombine_s16(vqmovn_s32(oa[k]), vqmovn_s32(ob[k]));
    if (n >= 8) {
      vst1q_s16(out[k] + x0, v);
    } else {
      std::int16_t t[8];
      vst1q_s16(t, v);
      std::memcpy(out[k] + x0, t, static_cast<std::size_t>(n) * sizeof(std::int16_t));
    }
  }
}

// Last stage: the 1x1 projection to one channel, 4 pixels per step.
void project(const Ctx& c, int which, int y0, int y1) {
  const float32x4_t sc = vdupq_n_f32(c.proj_scale), pb = vdupq_n_f32(c.proj_b);
  for (int y = y0; y < y1; ++y) {
    float* out = c.out + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W);
    const std::int16_t* rows[16];
    for (int k = 0; k < 16; ++k) rows[k] = planar_row(c, which, k, y);
    for (int x0 = 0; x0 < c.W; x0 += 4) {
      int32x4_t acc = dup(0);
      for (int k = 0; k < 16; ++k) acc = vmlaq_n_s32(acc, vmovl_s16(vld1_s16(rows[k] + x0)), c.proj[k]);
      const float32x4_t v = vaddq_f32(vmulq_f32(vcvtq_f32_s32(acc), sc), pb);
      if (c.W - x0 >= 4) {
        vst1q_f32(out + x0, v);
      } else {
        float t[4];
        vst1q_f32(t, v);
        std::memcpy(out + x0, t, static_cast<std::size_t>(c.W - x0) * sizeof(float));
      }
    }
  }
}

// Stages 2..: one ConvNeXt block over strips of 8 pixels (planar_block).
struct Kernels {
  using Acc = int32x4_t;
  static constexpr int kStrip = 8;
  template <int R>
  static void dw(const FixedEncoder::Block& B, int k, const std::int16_t* const* rows, Acc (*da)[16], Acc (*db)[16]) {
    dw_strip<R>(B, k, rows, da, db);
  }
  static void tail(const Ctx& c, int b, const Acc* da, const Acc* db, const std::int16_t* const* rin,
                   std::int16_t* const* out, int x0) {
    block_tail(c, b, da, db, rin, out, x0);
  }
  static void prefetch(const std::int16_t* const*, int) {}
  static void quantise(const Ctx& c, int y0, int y1) { neon::quantise(c, y0, y1); }
  static void stem(const Ctx& c, int y0, int y1) { neon::stem(c, y0, y1); }
  static void block(const Ctx& c, int b, int y0, int y1) { planar_block<Kernels>(c, b, y0, y1); }
  static void project(const Ctx& c, int which, int y0, int y1) { neon::project(c, which, y0, y1); }
};

bool has_dotprod() {
  static const bool v = (getauxval(AT_HWCAP) & HWCAP_ASIMDDP) != 0;
  return v;
}

}  // namespace
}  // namespace msvs::fixedk::neon

namespace msvs::fixedk {
RowFn row_fn_neon(int wd) { return wd == 16 && neon::has_dotprod() ? &planar_rows<neon::Kernels> : nullptr; }
BandFn band_fn_neon(int wd) { return wd == 16 && neon::has_dotprod() ? &planar_band<neon::Kernels> : nullptr; }
}  // namespace msvs::fixedk
#else
namespace msvs::fixedk {
RowFn row_fn_neon(int) { return nullptr; }
BandFn band_fn_neon(int) { return nullptr; }
}  // namespace msvs::fixedk
#endif
