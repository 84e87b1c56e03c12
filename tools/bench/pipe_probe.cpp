// Which instructions compete with the dot products for issue slots, and what a line-crossing load
// costs: the evidence behind the block kernel's layout (README, "What limits it now").
// x86-64 with AVX-512 VNNI only; inline assembly, so the compiler cannot fold, hoist or drop the
// instructions under test. Each probe runs 8 independent vpdpwssd chains (enough to hide their
// latency) with one instruction X after each dot product and prints the time per (dot + X) against
// dots alone: ~1.0x means X issues beside the dots, ~2x that X takes a dot product's slot.
#include <chrono>
#include <cstdint>
#include <cstdio>

namespace {

alignas(64) std::int32_t g_mem[4096];

template <class F>
double seconds(F f, long n) {
  f(1000);
  const auto t0 = std::chrono::steady_clock::now();
  f(n);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

#define MSVS_DOT(i) "vpdpwssd %%zmm20,%%zmm21,%%zmm" #i "\n"
#define MSVS_PROBE(name, ...) MSVS_PROBE_(name, __VA_ARGS__)  // expands MSVS_SAME first
#define MSVS_PROBE_(name, X0, X1, X2, X3, X4, X5, X6, X7)                                                       \
  {                                                                                                             \
    auto f = [](long n) {                                                                                       \
      for (long i = 0; i < n; ++i)                                                                              \
        asm volatile(MSVS_DOT(0) X0 MSVS_DOT(1) X1 MSVS_DOT(2) X2 MSVS_DOT(3) X3 MSVS_DOT(4) X4 MSVS_DOT(5)     \
                         X5 MSVS_DOT(6) X6 MSVS_DOT(7) X7 ::"r"(g_mem)                                          \
                     : "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7", "xmm8", "xmm9", "xmm10", \
                       "xmm11", "memory");                                                                      \
    };                                                                                                          \
    const double t = seconds(f, kN);                                                                            \
    std::printf("  %-34s %.3f ns per dot, %.2fx dots alone\n", name, t / (kN * 8.0) * 1e9, t / base);           \
  }
#define MSVS_SAME(x) x "\n", x "\n", x "\n", x "\n", x "\n", x "\n", x "\n", x "\n"

}  // namespace

int main() {
#if defined(__x86_64__)
  if (!__builtin_cpu_supports("avx512vnni")) {
    std::printf("pipe_probe: needs AVX-512 VNNI\n");
    return 0;
  }
  constexpr long kN = 20'000'000;
  auto dots = [](long n) {
    for (long i = 0; i < n; ++i)
      asm volatile(MSVS_DOT(0) MSVS_DOT(1) MSVS_DOT(2) MSVS_DOT(3) MSVS_DOT(4) MSVS_DOT(5) MSVS_DOT(6) MSVS_DOT(7)::
                       : "xmm0", "xmm1", "xmm2", "xmm3", "xmm4", "xmm5", "xmm6", "xmm7");
  };
  const double base = seconds(dots, kN);
  std::printf("vpdpwssd alone: %.3f ns per dot (8 chains)\nwith one X after each dot:\n", base / (kN * 8.0) * 1e9);
  MSVS_PROBE("vpaddd", MSVS_SAME("vpaddd %%zmm22,%%zmm23,%%zmm8"))
  MSVS_PROBE("vpsrad", MSVS_SAME("vpsrad $5,%%zmm22,%%zmm8"))
  MSVS_PROBE("vpxord", MSVS_SAME("vpxord %%zmm22,%%zmm23,%%zmm8"))
  MSVS_PROBE("vcvtdq2ps", MSVS_SAME("vcvtdq2ps %%zmm22,%%zmm8"))
  MSVS_PROBE("vcvtps2dq", MSVS_SAME("vcvtps2dq %%zmm22,%%zmm8"))
  MSVS_PROBE("vmaxps", MSVS_SAME("vmaxps %%zmm22,%%zmm23,%%zmm8"))
  MSVS_PROBE("vpblendmb", MSVS_SAME("vpblendmb %%zmm22,%%zmm23,%%zmm8%{%%k1%}"))
  MSVS_PROBE("vmulps", MSVS_SAME("vmulps %%zmm22,%%zmm23,%%zmm8"))
  MSVS_PROBE("vpmaddwd", MSVS_SAME("vpmaddwd %%zmm22,%%zmm23,%%zmm8"))
  MSVS_PROBE("vpshufb", MSVS_SAME("vpshufb %%zmm22,%%zmm23,%%zmm8"))
  MSVS_PROBE("vpackssdw", MSVS_SAME("vpackssdw %%zmm22,%%zmm23,%%zmm8"))
  MSVS_PROBE("vmovdqa64 + vpermt2b (a fresh table)",
             MSVS_SAME("vmovdqa64 %%zmm22,%%zmm8\n vpermt2b %%zmm24,%%zmm23,%%zmm8"))
  MSVS_PROBE("vpmovb2m", MSVS_SAME("vpmovb2m %%zmm22,%%k2"))
  MSVS_PROBE("vpbroadcastd m32", MSVS_SAME("vpbroadcastd 64(%0),%%zmm8"))
  MSVS_PROBE("load, 64-byte aligned", MSVS_SAME("vmovdqu64 64(%0),%%zmm8"))
  MSVS_PROBE("load, crossing a cache line", "vmovdqu64 2(%0),%%zmm8\n", "vmovdqu64 66(%0),%%zmm9\n",
             "vmovdqu64 130(%0),%%zmm10\n", "vmovdqu64 194(%0),%%zmm11\n", "vmovdqu64 258(%0),%%zmm8\n",
             "vmovdqu64 322(%0),%%zmm9\n", "vmovdqu64 386(%0),%%zmm10\n", "vmovdqu64 450(%0),%%zmm11\n")
#else
  std::printf("pipe_probe: x86-64 only\n");
#endif
  return 0;
}
