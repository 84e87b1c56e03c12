// Google Benchmark suite for the encoder's kernels alone: each stage (stem, one ConvNeXt block,
// projection) of the float and fixed-point engines at every SIMD level this CPU runs, timed through
// the engines' stage hooks on a 512x512 frame, 1 thread; with the machine's measured peaks (fp32
// FMA, int8 VNNI dot products) so every kernel reports its share of the compute bound.
//   build/release/tools/bench/bench_encoder_kernels [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "msvs/drivers/scene.hpp"
#include "msvs/fusion/embedded_models.hpp"
#include "msvs/fusion/encoder.hpp"
#include "msvs/fusion/fixed_encoder.hpp"

namespace {

using msvs::SimdLevel;
constexpr int kSize = 512;

const msvs::Cube& frame() {
  static const msvs::Cube c = [] {
    msvs::SceneSpec s = msvs::default_scene();
    s.size = kSize;
    return *msvs::generate_scene(s);
  }();
  return c;
}
const msvs::EncoderWeights& weights() {
  static const msvs::EncoderWeights w = *msvs::parse_weights(msvs::embedded_encoder_image(), "embedded");
  return w;
}

double stage_macs(int stage, int blocks) {
  const double W = weights().width, px = double{kSize} * kSize;
  if (stage == 1) return px * 90.0 * W;                                        // 3x3 x C=10 -> W
  if (stage >= 2 && stage < 2 + blocks) return px * (49.0 * W + 8.0 * W * W);  // dw + two 1x1
  if (stage == 2 + blocks) return px * W;
  return 0;
}

struct Timer {
  int want = 0;
  double seconds = 0;
  std::chrono::steady_clock::time_point t0;
  static void fn(void* ctx, int stage, bool begin) {
    auto* t = static_cast<Timer*>(ctx);
    if (stage != t->want) return;
    if (begin) {
      t->t0 = std::chrono::steady_clock::now();
    } else {
      t->seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t->t0).count();
    }
  }
};

#if defined(__x86_64__)
// Peaks, one core: kChains independent chains so latency is hidden. 8 chains (latency 4 x 2 pipes
// in theory) read ~6 % below 12 on this Zen 5 (best of 40 alternating probes: 6.4-6.5 against
// 6.9-7.0 G vpdpwssd/s; 16 the same as 12, 24 spill); a probe below the peak would flatter x_bound.
constexpr int kChains = 12;
__attribute__((target("avx512f"))) double fma_peak_gmacs() {
  __m512 a[kChains];
  for (int i = 0; i < kChains; ++i) a[i] = _mm512_set1_ps(1.0F + static_cast<float>(i) * 1e-3F);
  const __m512 m = _mm512_set1_ps(0.999999F), b = _mm512_set1_ps(1e-7F);
  const long n = 20'000'000;
  const auto t0 = std::chrono::steady_clock::now();
  for (long k = 0; k < n; ++k)
#pragma GCC unroll 12
    for (int i = 0; i < kChains; ++i) a[i] = _mm512_fmadd_ps(a[i], m, b);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  float sink = 0;
  for (auto& v : a) sink += _mm512_reduce_add_ps(v);
  benchmark::DoNotOptimize(sink);
  return static_cast<double>(n) * kChains * 16 / s * 1e-9;
}
// Dot-product instructions per second, one core, kChains independent chains: vpdpbusd (u8 x s8,
// 64 MACs each) or vpdpwssd (int16 pairs, 32 MACs each; the depthwise and the stem).
template <bool int16_pairs>
__attribute__((target("avx512f,avx512vnni"))) double dot_rate(long n = 20'000'000) {
  __m512i a[kChains];
  for (int i = 0; i < kChains; ++i) a[i] = _mm512_set1_epi32(i);
  const __m512i u = int16_pairs ? _mm512_set1_epi16(3) : _mm512_set1_epi8(3);
  const __m512i w = int16_pairs ? _mm512_set1_epi16(-2) : _mm512_set1_epi8(-2);
  const auto t0 = std::chrono::steady_clock::now();
  for (long k = 0; k < n; ++k)
#pragma GCC unroll 12
    for (int i = 0; i < kChains; ++i)
      a[i] = int16_pairs ? _mm512_dpwssd_epi32(a[i], u, w) : _mm512_dpbusd_epi32(a[i], u, w);  // constant: no branch
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  long long sink = 0;
  for (auto& v : a) sink += _mm512_reduce_add_epi32(v);
  benchmark::DoNotOptimize(sink);
  return static_cast<double>(n) * kChains / s;
}
// A peak is the best of five runs (a run the VM's scheduler interrupts reads low).
template <bool int16_pairs>
double best_dot_rate() {
  double best = 0;
  for (int k = 0; k < 5; ++k) best = std::max(best, dot_rate<int16_pairs>());
  return best;
}
// The rate right now (best of three 2.6 ms probes): a virtual machine's speed drifts with its neighbours by
// tens of percent within a minute, so x_bound compares each kernel run with a probe taken just
// before it rather than with one peak taken at the start.
double dot_rate_now() {
  double best = 0;
  for (int k = 0; k < 3; ++k) best = std::max(best, dot_rate<true>(1'400'000));
  return best;
}
double vnni_peak_gmacs() { return best_dot_rate<false>() * 64 * 1e-9; }
double dot_peak_per_s() { return best_dot_rate<true>(); }
#endif

// Streaming bandwidth, one core: read 64 MB and write 64 MB (bytes moved per second).
double stream_bytes_per_s() {
  static std::vector<float> a(16u << 20, 1.0F), b(16u << 20);
  const auto t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < 4; ++r)
    for (std::size_t i = 0; i < a.size(); ++i) b[i] = a[i] * 1.0001F;
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  benchmark::DoNotOptimize(b.data());
  return 4.0 * 2.0 * static_cast<double>(a.size() * sizeof(float)) / s;
}
double dot_peak() {
#if defined(__x86_64__)
  static const double p = __builtin_cpu_supports("avx512vnni") ? dot_peak_per_s() : 0.0;
  return p;
#else
  return 0.0;
#endif
}
#if !defined(__x86_64__)
double dot_rate_now() { return 0.0; }
#endif
double stream_peak() {
  static const double p = std::max({stream_bytes_per_s(), stream_bytes_per_s(), stream_bytes_per_s()});
  return p;
}
// What bounds each AVX-512 fixed-point stage and its time at that bound (seconds per frame):
// stem and block by their dot-product instructions per pixel (the stem: 16 outputs x 3 rows x 5 band
// pairs x 3 columns per 16 pixels; a block: the depthwise 7 rows x 4 tap pairs x 2 parities per 16
// channels and 32 pixels, pw1 64 x 4 and pw2 16 x 16 per 16 pixels), the projection by the bytes it
// moves when run stage by stage (16 int16 in, one float out plus its write-allocate).
double fixed_bound_seconds(int stage, int blocks, const char** what, double rate) {
  const double px = double{kSize} * kSize;
  if (stage == 1) {
    *what = "dot";
    return rate > 0 ? px * 45.0 / rate : 0.0;
  }
  if (stage >= 2 && stage < 2 + blocks) {
    *what = "dot";
    return rate > 0 ? px * (28.0 + 16.0 + 16.0) / rate : 0.0;
  }
  *what = "memory";
  return px * (16.0 * 2.0 + 8.0) / stream_peak();
}

double fma_peak() {
#if defined(__x86_64__)
  static const double p = __builtin_cpu_supports("avx512f") ? fma_peak_gmacs() : 0.0;
  return p;
#else
  return 0.0;
#endif
}
double vnni_peak() {
#if defined(__x86_64__)
  static const double p = __builtin_cpu_supports("avx512vnni") ? vnni_peak_gmacs() : 0.0;
  return p;
#else
  return 0.0;
#endif
}

void BM_PeakFma(benchmark::State& st) {
  for (auto _ : st) benchmark::DoNotOptimize(fma_peak());
  st.counters["GMAC/s"] = fma_peak();
}
void BM_PeakVnni(benchmark::State& st) {
  for (auto _ : st) benchmark::DoNotOptimize(vnni_peak());
  st.counters["GMAC/s"] = vnni_peak();
}
void BM_PeakDotInstructions(benchmark::State& st) {
  for (auto _ : st) benchmark::DoNotOptimize(dot_peak());
  st.counters["G/s"] = dot_peak() * 1e-9;
}
void BM_StreamBandwidth(benchmark::State& st) {
  for (auto _ : st) benchmark::DoNotOptimize(stream_peak());
  st.counters["GB/s"] = stream_peak() * 1e-9;
}

// One fixed-point stage (st.range(0): 1 stem, 2 block 0, 6 projection) at `level`, 1 thread, timed
// through the stage hook: alone (the stages one by one over whole planes, the input streamed from
// memory) or, in_bands, inside the production (banded) schedule, the hook bracketing the stage's
// rows of every band step so its input comes from the rings (L2) as in a real frame. x_bound (the
// AVX-512 kernels) against the stage's bound either way.
void fixed_stage(benchmark::State& st, SimdLevel level, bool in_bands) {
  const int stage = static_cast<int>(st.range(0));
  msvs::FixedEncoder q;
  if (!q.load(weights()).ok()) {
    st.SkipWithError("no calibrated weights");
    return;
  }
  q.set_level(level);
  const bool avx512 = q.level() == SimdLevel::kAvx512;
  if (in_bands && !avx512) {
    st.SkipWithError("the banded schedule's per-kernel x_bound is measured for the AVX-512 kernels");
    return;
  }
  Timer t;
  t.want = stage;
  q.set_stage_hook({&Timer::fn, &t}, in_bands);
  msvs::Image out;
  (void)q.run(frame(), out);
  const char* what = "";
  std::vector<double> ratios;  // per run: its time / the time at the bound (the dot rate probed just before)
  for (auto _ : st) {
    const double rate = avx512 ? dot_rate_now() : 0.0;
    t.seconds = 0;
    (void)q.run(frame(), out);
    st.SetIterationTime(t.seconds);
    const double bound = fixed_bound_seconds(stage, weights().blocks, &what, rate);
    if (bound > 0) ratios.push_back(t.seconds / bound);
  }
  const std::string label = std::string(to_string(q.level())) +
                            (stage == 1   ? " stem"
                             : stage == 2 ? " block"
                                          : " projection") +
                            (in_bands ? " in the banded schedule" : "");
  st.SetLabel(label);
  const double macs = stage_macs(stage, weights().blocks);
  st.counters["GMAC/s"] =
      benchmark::Counter(macs * 1e-9 * static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
  if (avx512 && !ratios.empty()) {
    // x_bound: the median over runs of time / time at the stage's bound (1 = at the bound).
    std::sort(ratios.begin(), ratios.end());
    st.counters["x_bound"] = ratios[ratios.size() / 2];
    st.SetLabel(label + ", bound: " + what);
  }
}

// Args: stage, level.
void BM_FixedStage(benchmark::State& st) { fixed_stage(st, static_cast<SimdLevel>(st.range(1)), false); }
// Args: stage (1 stem, 2 block 0).
void BM_FixedStageInBand(benchmark::State& st) { fixed_stage(st, SimdLevel::kAvx512, true); }

// The whole fixed-point encoder in the production (banded) schedule on one thread: every stage's
// rows stay in the rings (L1/L2), so this is what the kernels cost together; x_bound against
// the sum of the stages' bounds (stem + blocks + projection; the input quantisation has none).
void BM_FixedBanded(benchmark::State& st) {
  msvs::FixedEncoder q;
  if (!q.load(weights()).ok()) {
    st.SkipWithError("no calibrated weights");
    return;
  }
  q.set_level(SimdLevel::kAvx512);
  if (q.level() != SimdLevel::kAvx512) {
    st.SkipWithError("the banded schedule runs the planar AVX-512 kernels");
    return;
  }
  msvs::Image out;
  (void)q.run(frame(), out);
  const int L = weights().blocks;
  std::vector<double> ratios;
  for (auto _ : st) {
    const double rate = dot_rate_now();
    const auto t0 = std::chrono::steady_clock::now();
    (void)q.run(frame(), out);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    st.SetIterationTime(s);
    const char* what = "";
    double bound = fixed_bound_seconds(1, L, &what, rate) + fixed_bound_seconds(2 + L, L, &what, rate);
    for (int b = 0; b < L; ++b) bound += fixed_bound_seconds(2 + b, L, &what, rate);
    if (bound > 0) ratios.push_back(s / bound);
  }
  if (!ratios.empty()) {
    std::sort(ratios.begin(), ratios.end());
    st.counters["x_bound"] = ratios[ratios.size() / 2];
  }
  st.SetLabel("avx512-vnni, 1 thread, banded: stem + " + std::to_string(L) + " blocks + projection");
}

void BM_FloatStage(benchmark::State& st) {
  const int stage = static_cast<int>(st.range(0));
  msvs::FloatEncoder f;
  if (!f.load(weights()).ok()) return;
  f.set_level(SimdLevel::kAvx512);
  if (f.level() != SimdLevel::kAvx512) {
    st.SkipWithError("the per-stage hook exists on the fused AVX-512 path only");
    return;
  }
  Timer t;
  t.want = stage;
  f.set_stage_hook({&Timer::fn, &t});
  msvs::Image out;
  (void)f.run(frame(), out);
  for (auto _ : st) {
    t.seconds = 0;
    (void)f.run(frame(), out);
    st.SetIterationTime(t.seconds);
  }
  const double macs = stage_macs(stage, weights().blocks);
  st.counters["GMAC/s"] =
      benchmark::Counter(macs * 1e-9 * static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
  if (fma_peak() > 0)
    st.counters["of_fma_peak"] = benchmark::Counter(macs * 1e-9 / fma_peak() * static_cast<double>(st.iterations()),
                                                    benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_PeakFma)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PeakVnni)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PeakDotInstructions)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StreamBandwidth)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FloatStage)->Arg(1)->Arg(2)->Arg(6)->UseManualTime()->Iterations(5)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FixedBanded)->UseManualTime()->Iterations(7)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FixedStageInBand)->Arg(1)->Arg(2)->UseManualTime()->Iterations(7)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FixedStage)
    ->ArgsProduct({{1, 2, 6},
                   {static_cast<int>(SimdLevel::kScalar), static_cast<int>(SimdLevel::kAvx2),
                    static_cast<int>(SimdLevel::kAvx512), static_cast<int>(SimdLevel::kAvxVnni)}})
    ->UseManualTime()
    ->Iterations(7)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
