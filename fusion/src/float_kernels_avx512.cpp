// AVX-512 fused float encoder (see float_kernels.hpp). Built with AVX-512 flags on x86-64 only.
#include "float_kernels.hpp"

#if defined(__x86_64__) && defined(MSVS_HAVE_AVX512_TU)
#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace msvs::floatk {
namespace {

// exp by Cephes' polynomial (as the baseline engine), 16 lanes.
inline __m512 vexp(__m512 x) {
  x = _mm512_max_ps(_mm512_min_ps(x, _mm512_set1_ps(88.0F)), _mm512_set1_ps(-87.0F));
  const __m512 n =
      _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341F)), _MM_FROUND_TO_NEAREST_INT);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375F), x);
  r = _mm512_fmadd_ps(n, _mm512_set1_ps(2.12194440e-4F), r);
  __m512 p = _mm512_set1_ps(1.9875691500E-4F);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.3981999507E-3F));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(8.3334519073E-3F));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(4.1665795894E-2F));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.6666665459E-1F));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.0000001201E-1F));
  p = _mm512_fmadd_ps(_mm512_mul_ps(p, r), r, _mm512_add_ps(r, _mm512_set1_ps(1.0F)));
  return _mm512_scalef_ps(p, n);
}

// GELU, exact form with erf by Abramowitz & Stegun 7.1.26 (|error| <= 1.5e-7), 16 lanes.
inline __m512 vgelu(__m512 x) {
  const __m512 z = _mm512_mul_ps(x, _mm512_set1_ps(0.70710678118654752F));
  const __m512 a = _mm512_abs_ps(z);
  const __m512 t =
      _mm512_div_ps(_mm512_set1_ps(1.0F), _mm512_fmadd_ps(a, _mm512_set1_ps(0.3275911F), _mm512_set1_ps(1.0F)));
  __m512 y = _mm512_fmadd_ps(_mm512_set1_ps(1.061405429F), t, _mm512_set1_ps(-1.453152027F));
  y = _mm512_fmadd_ps(y, t, _mm512_set1_ps(1.421413741F));
  y = _mm512_fmadd_ps(y, t, _mm512_set1_ps(-0.284496736F));
  y = _mm512_fmadd_ps(y, t, _mm512_set1_ps(0.254829592F));
  const __m512 e = vexp(_mm512_mul_ps(_mm512_sub_ps(_mm512_setzero_ps(), a), a));
  __m512 erf = _mm512_fnmadd_ps(_mm512_mul_ps(y, t), e, _mm512_set1_ps(1.0F));
  // sign(z) * erf
  erf = _mm512_castsi512_ps(_mm512_or_si512(_mm512_castps_si512(erf),
                                            _mm512_and_si512(_mm512_castps_si512(z), _mm512_set1_epi32(INT32_MIN))));
  return _mm512_mul_ps(_mm512_mul_ps(_mm512_set1_ps(0.5F), x), _mm512_add_ps(_mm512_set1_ps(1.0F), erf));
}

constexpr int kWd = 16;

struct Ctx {
  const Net* net;
  const float* in;
  int W, H;
  float* out;
  Scratch* s;
};

float* act_row(const Ctx& c, int which, int y) {
  float* base = which == 0 ? c.s->act_a.data() : c.s->act_b.data();
  return base + (static_cast<std::size_t>(y + 3) * static_cast<std::size_t>(c.W + 6) + 3) * kWd;
}

void normalise_rows(const Ctx& c, int y0, int y1) {
  const int C = c.net->C;
  const std::size_t n = static_cast<std::size_t>(c.W) * static_cast<std::size_t>(c.H);
  for (int y = y0; y < y1; ++y) {
    float* row = c.s->inp.data() + (static_cast<std::size_t>(y + 1) * static_cast<std::size_t>(c.W + 2) + 1) *
                                       static_cast<std::size_t>(C);
    for (int ch = 0; ch < C; ++ch) {
      const float* src =
          c.in + static_cast<std::size_t>(ch) * n + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W);
      const float mu = c.net->in_mean[ch], sc = c.net->in_scale[ch];
      for (int x = 0; x < c.W; ++x)
        row[static_cast<std::size_t>(x) * static_cast<std::size_t>(C) + static_cast<std::size_t>(ch)] =
            (src[x] - mu) * sc;
    }
  }
}

void stem_rows(const Ctx& c, int y0, int y1) {
  const int C = c.net->C;
  const std::size_t stride = static_cast<std::size_t>(c.W + 2) * static_cast<std::size_t>(C);
  const __m512 b = _mm512_loadu_ps(c.net->stem_b);
  for (int y = y0; y < y1; ++y) {
    float* orow = act_row(c, 0, y);
    for (int x = 0; x < c.W; ++x) {
      // Four named chains (an indexed array of accumulators would live in memory).
      __m512 c0 = b, c1 = _mm512_setzero_ps(), c2 = _mm512_setzero_ps(), c3 = _mm512_setzero_ps();
      for (int ky = 0; ky < 3; ++ky) {
        const float* ip = c.s->inp.data() + static_cast<std::size_t>(y + ky) * stride +
                          static_cast<std::size_t>(x) * static_cast<std::size_t>(C);
        const float* wk = c.net->stem + static_cast<std::size_t>(ky) * 3 * static_cast<std::size_t>(C) * kWd;
        int t = 0;
        for (; t + 4 <= 3 * C; t += 4) {
          c0 = _mm512_fmadd_ps(_mm512_set1_ps(ip[t]), _mm512_loadu_ps(wk + static_cast<std::size_t>(t) * kWd), c0);
          c1 = _mm512_fmadd_ps(_mm512_set1_ps(ip[t + 1]), _mm512_loadu_ps(wk + static_cast<std::size_t>(t + 1) * kWd),
                               c1);
          c2 = _mm512_fmadd_ps(_mm512_set1_ps(ip[t + 2]), _mm512_loadu_ps(wk + static_cast<std::size_t>(t + 2) * kWd),
                               c2);
          c3 = _mm512_fmadd_ps(_mm512_set1_ps(ip[t + 3]), _mm512_loadu_ps(wk + static_cast<std::size_t>(t + 3) * kWd),
                               c3);
        }
        for (; t < 3 * C; ++t)
          c0 = _mm512_fmadd_ps(_mm512_set1_ps(ip[t]), _mm512_loadu_ps(wk + static_cast<std::size_t>(t) * kWd), c0);
      }
      const __m512 acc0 = _mm512_add_ps(c0, c1);
      const __m512 acc1 = _mm512_add_ps(c2, c3);
      _mm512_storeu_ps(orow + static_cast<std::size_t>(x) * kWd, _mm512_add_ps(acc0, acc1));
    }
  }
}

void block_rows(const Ctx& c, int b, int y0, int y1) {
  const BlockW& B = c.net->blocks[static_cast<std::size_t>(b)];
  const int src = b % 2, dst = (b + 1) % 2;
  const std::size_t stride = static_cast<std::size_t>(c.W + 6) * kWd;
  __m512 wdw[49];
  for (int t = 0; t < 49; ++t) wdw[t] = _mm512_loadu_ps(B.dw + t * kWd);
  const __m512 bdw = _mm512_loadu_ps(B.dw_b), g = _mm512_loadu_ps(B.ln_w), be = _mm512_loadu_ps(B.ln_b);
  __m512 b1[4];
  for (int q = 0; q < 4; ++q) b1[q] = _mm512_loadu_ps(B.pw1_b + 16 * q);
  const __m512 b2 = _mm512_loadu_ps(B.pw2_b), gam = _mm512_loadu_ps(B.gamma);
  const __m512 inv_c = _mm512_set1_ps(1.0F / kWd);
  alignas(64) float yv[kWd];
  alignas(64) float hv[4 * kWd];
  for (int y = y0; y < y1; ++y) {
    const float* in_c = act_row(c, src, y);
    float* orow = act_row(c, dst, y);
    for (int x = 0; x < c.W; ++x) {
      const float* base = in_c - 3 * stride + static_cast<std::size_t>(x - 3) * kWd;
      __m512 a0 = bdw, a1 = _mm512_setzero_ps();
      for (int ky = 0; ky < 7; ++ky) {
        const float* r = base + static_cast<std::size_t>(ky) * stride;
        a0 = _mm512_fmadd_ps(_mm512_loadu_ps(r), wdw[ky * 7], a0);
        a1 = _mm512_fmadd_ps(_mm512_loadu_ps(r + kWd), wdw[ky * 7 + 1], a1);
        a0 = _mm512_fmadd_ps(_mm512_loadu_ps(r + 2 * kWd), wdw[ky * 7 + 2], a0);
        a1 = _mm512_fmadd_ps(_mm512_loadu_ps(r + 3 * kWd), wdw[ky * 7 + 3], a1);
        a0 = _mm512_fmadd_ps(_mm512_loadu_ps(r + 4 * kWd), wdw[ky * 7 + 4], a0);
        a1 = _mm512_fmadd_ps(_mm512_loadu_ps(r + 5 * kWd), wdw[ky * 7 + 5], a1);
        a0 = _mm512_fmadd_ps(_mm512_loadu_ps(r + 6 * kWd), wdw[ky * 7 + 6], a0);
      }
      const __m512 d = _mm512_add_ps(a0, a1);
      const __m512 mean = _mm512_mul_ps(_mm512_set1_ps(_mm512_reduce_add_ps(d)), inv_c);
      const __m512 dc = _mm512_sub_ps(d, mean);
      const float var = _mm512_reduce_add_ps(_mm512_mul_ps(dc, dc)) * (1.0F / kWd);
      const __m512 inv = _mm512_set1_ps(1.0F / std::sqrt(var + c.net->ln_eps));
      _mm512_store_ps(yv, _mm512_fmadd_ps(_mm512_mul_ps(dc, inv), g, be));
      // pw1 (16 -> 64): four accumulators, one broadcast per input channel.
      __m512 h0 = b1[0], h1 = b1[1], h2 = b1[2], h3 = b1[3];
      for (int k = 0; k < kWd; ++k) {
        const __m512 v = _mm512_set1_ps(yv[k]);
        const float* wk = B.pw1_t + static_cast<std::size_t>(k) * 64;
        h0 = _mm512_fmadd_ps(v, _mm512_loadu_ps(wk), h0);
        h1 = _mm512_fmadd_ps(v, _mm512_loadu_ps(wk + 16), h1);
        h2 = _mm512_fmadd_ps(v, _mm512_loadu_ps(wk + 32), h2);
        h3 = _mm512_fmadd_ps(v, _mm512_loadu_ps(wk + 48), h3);
      }
      _mm512_store_ps(hv, vgelu(h0));
      _mm512_store_ps(hv + 16, vgelu(h1));
      _mm512_store_ps(hv + 32, vgelu(h2));
      _mm512_store_ps(hv + 48, vgelu(h3));
      // pw2 (64 -> 16), four partial sums for latency.
      __m512 o0 = b2, o1 = _mm512_setzero_ps(), o2 = _mm512_setzero_ps(), o3 = _mm512_setzero_ps();
      for (int j = 0; j < 64; j += 4) {
        o0 = _mm512_fmadd_ps(_mm512_set1_ps(hv[j]), _mm512_loadu_ps(B.pw2_t + static_cast<std::size_t>(j) * kWd), o0);
        o1 = _mm512_fmadd_ps(_mm512_set1_ps(hv[j + 1]),
                             _mm512_loadu_ps(B.pw2_t + static_cast<std::size_t>(j + 1) * kWd), o1);
        o2 = _mm512_fmadd_ps(_mm512_set1_ps(hv[j + 2]),
                             _mm512_loadu_ps(B.pw2_t + static_cast<std::size_t>(j + 2) * kWd), o2);
        o3 = _mm512_fmadd_ps(_mm512_set1_ps(hv[j + 3]),
                             _mm512_loadu_ps(B.pw2_t + static_cast<std::size_t>(j + 3) * kWd), o3);
      }
      const __m512 o = _mm512_add_ps(_mm512_add_ps(o0, o1), _mm512_add_ps(o2, o3));
      const __m512 res = _mm512_loadu_ps(in_c + static_cast<std::size_t>(x) * kWd);
      _mm512_storeu_ps(orow + static_cast<std::size_t>(x) * kWd, _mm512_fmadd_ps(o, gam, res));
    }
  }
}

void proj_rows(const Ctx& c, int which, int y0, int y1) {
  const __m512 w = _mm512_loadu_ps(c.net->proj);
  for (int y = y0; y < y1; ++y) {
    const float* row = act_row(c, which, y);
    float* out = c.out + static_cast<std::size_t>(y) * static_cast<std::size_t>(c.W);
    for (int x = 0; x < c.W; ++x)
      out[x] = _mm512_reduce_add_ps(_mm512_mul_ps(_mm512_loadu_ps(row + static_cast<std::size_t>(x) * kWd), w)) +
               c.net->proj_b;
  }
}

}  // namespace

bool avx512_available() { return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq"); }

bool run_avx512_w16(const Net& net, const float* in, int W, int H, float* out, Scratch& s, ParallelFor* pool,
                    const StageHook& hook) {
  if (!avx512_available()) return false;
  if (s.w != W || s.h != H) {
    s.inp.assign(static_cast<std::size_t>((W + 2) * (H + 2) * net.C), 0.0F);
    s.act_a.assign(static_cast<std::size_t>((W + 6) * (H + 6) * kWd), 0.0F);
    s.act_b.assign(static_cast<std::size_t>((W + 6) * (H + 6) * kWd), 0.0F);
    s.w = W;
    s.h = H;
  }
  const Ctx c{&net, in, W, H, out, &s};
  const int L = static_cast<int>(net.blocks.size());
  hook(0, true);
  parallel_for(pool, H, [&](int a, int b) { normalise_rows(c, a, b); });
  hook(0, false);
  hook(1, true);
  parallel_for(pool, H, [&](int a, int b) { stem_rows(c, a, b); });
  hook(1, false);
  for (int b = 0; b < L; ++b) {
    hook(2 + b, true);
    parallel_for(pool, H, [&](int y0, int y1) { block_rows(c, b, y0, y1); });
    hook(2 + b, false);
  }
  hook(2 + L, true);
  parallel_for(pool, H, [&](int a, int b) { proj_rows(c, L % 2, a, b); });
  hook(2 + L, false);
  return true;
}

}  // namespace msvs::floatk

#else

namespace msvs::floatk {
bool avx512_available() { return false; }
bool run_avx512_w16(const Net&, const float*, int, int, float*, Scratch&, ParallelFor*, const StageHook&) {
  return false;
}
}  // namespace msvs::floatk

#endif
