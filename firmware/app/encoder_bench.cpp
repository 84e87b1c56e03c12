#include "encoder_bench.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include "bench_timing.hpp"
#include "fusion_factory.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/thread_pool.hpp"
#include "msvs/fusion/encoder.hpp"
#include "msvs/fusion/fixed_encoder.hpp"
#include "msvs/fusion/gradient.hpp"
#include "msvs/fusion/metrics.hpp"

namespace msvs {
namespace {}  // namespace

int run_encoder_bench(const EncoderBenchOptions& o, const TorchEncoderTimer& torch) {
  if (o.size < 16 || o.size > 4096 || o.threads < 1 || o.threads > 64 || o.reps < 1) {
    std::fprintf(stderr, "bench encoder: --size must be 16..4096, --threads 1..64, --reps >= 1\n");
    return 2;
  }
  auto w = embedded_weights(EncoderKind::kImage);
  if (!w) {
    std::fprintf(stderr, "bench encoder: %s\n", w.error().message.c_str());
    return exit_code(w.error());
  }
  SceneSpec spec = default_scene();
  spec.size = o.size;
  auto cube = generate_scene(spec);
  if (!cube) {
    std::fprintf(stderr, "bench encoder: %s\n", cube.error().message.c_str());
    return exit_code(cube.error());
  }
  ThreadPool pool(o.threads);
  FloatEncoder fe;
  FixedEncoder qe;
  if (auto st = fe.load(*w); !st) return exit_code(st.error());
  if (auto st = qe.load(*w); !st) {
    std::fprintf(stderr, "bench encoder: %s\n", st.error().message.c_str());
    return exit_code(st.error());
  }
  fe.set_parallel(&pool);
  qe.set_parallel(&pool);
  Image f_out, q_out, q_base_out, t_out;
  const double float_ms = median_ms(o.reps, [&] { (void)fe.run(*cube, f_out); });
  const SimdLevel best = qe.level();
  const double fixed_ms = median_ms(o.reps, [&] { (void)qe.run(*cube, q_out); });
  qe.set_level(SimdLevel::kAvx2);  // the build's baseline (AVX2 on x86-64, NEON on aarch64)
  const SimdLevel base_level = qe.level();
  const double fixed_base_ms = median_ms(o.reps, [&] { (void)qe.run(*cube, q_base_out); });
  // Between them on x86-64: AVX2 with the VEX-encoded VNNI dot products, when the CPU has it.
  qe.set_level(SimdLevel::kAvxVnni);
  const bool vnni = qe.level() == SimdLevel::kAvxVnni && best != SimdLevel::kAvxVnni;
  Image q_vnni_out;
  const double fixed_vnni_ms = vnni ? median_ms(o.reps, [&] { (void)qe.run(*cube, q_vnni_out); }) : 0.0;
  qe.set_level(best);
  const double psnr = psnr_range(f_out, q_out);
  const double psnr_base = psnr_range(f_out, q_base_out);
  // The rest of the fused-image stage: gradients of the fused image (the controller's default) on
  // the same pool's thread, as msvs sim does.
  Image gu, gv;
  gu.resize(q_out.width(), q_out.height());
  gv.resize(q_out.width(), q_out.height());
  const Image& fused = q_out;
  const double grad_ms = median_ms(o.reps, [&] {
    derivative_x(fused.view(), gu.view());
    derivative_y(fused.view(), gv.view());
  });
  double torch_ms = -1;
  double psnr_torch = 0;
  if (torch) {
    // LibTorch sees the same normalised input (its module has no input normalisation).
    Cube x = *cube;
    const std::size_t n = static_cast<std::size_t>(x.width()) * static_cast<std::size_t>(x.height());
    for (int c = 0; c < x.bands(); ++c)
      for (std::size_t i = 0; i < n; ++i) {
        float& v = x.data()[static_cast<std::size_t>(c) * n + i];
        v = (v - w->in_mean[static_cast<std::size_t>(c)]) * w->in_scale[static_cast<std::size_t>(c)];
      }
    auto r = torch(*w, x.data(), x.bands(), x.width(), x.height(), o.threads, o.reps, t_out);
    if (!r) {
      std::fprintf(stderr, "bench encoder: LibTorch: %s\n", r.error().message.c_str());
      return 3;
    }
    torch_ms = *r;
    psnr_torch = psnr_range(t_out, f_out);
  }
  const long long macs = static_cast<long long>(o.size) * o.size *
                         (90LL * w->width + 4LL * (49LL * w->width + 8LL * w->width * w->width) + w->width);
  std::printf("encoder %dx%dx%d -> 1, W=%d, %d threads, median of %d (%.2f GMAC per frame)\n", o.size, o.size,
              w->channels, w->width, o.threads, o.reps, static_cast<double>(macs) * 1e-9);
  std::printf("  %-28s %9.2f ms  %6.1f GMAC/s\n", "float engine", float_ms,
              static_cast<double>(macs) * 1e-6 / float_ms);
  auto print_fixed = [&](SimdLevel l, double ms, double db) {
    std::printf("  %-28s %9.2f ms  %6.1f GMAC/s  PSNR vs float %.1f dB\n",
                (std::string("fixed-point, ") + to_string(l)).c_str(), ms, static_cast<double>(macs) * 1e-6 / ms, db);
  };
  print_fixed(best, fixed_ms, psnr);
  print_fixed(base_level, fixed_base_ms, psnr_base);
  if (vnni) print_fixed(SimdLevel::kAvxVnni, fixed_vnni_ms, psnr_range(f_out, q_vnni_out));
  if (torch_ms >= 0) {
    std::printf("  %-28s %9.2f ms  (float engine vs LibTorch PSNR %.1f dB)\n", "LibTorch", torch_ms, psnr_torch);
    std::printf("  ratios: LibTorch / float %.1fx, LibTorch / fixed %.1fx (%s), LibTorch / fixed %.1fx (%s)",
                torch_ms / float_ms, torch_ms / fixed_ms, to_string(best), torch_ms / fixed_base_ms,
                to_string(base_level));
    if (vnni) std::printf(", LibTorch / fixed %.1fx (%s)", torch_ms / fixed_vnni_ms, to_string(SimdLevel::kAvxVnni));
    std::printf("\n");
  } else {
    std::printf("  LibTorch: not linked into this binary (msvs-bench encoder fills it)\n");
  }
  std::printf("  fused-image stage (fixed encoder + gradients of the fused image): %.2f ms of a 33.3 ms cycle\n",
              fixed_ms + grad_ms);
  if (!o.json.empty()) {
    std::ofstream js(o.json);
    char buf[1024];
    std::snprintf(
        buf, sizeof buf,
        "{\"size\": %d, \"channels\": %d, \"width\": %d, \"threads\": %d, \"float_ms\": %.4f, \"fixed_ms\": %.4f, "
        "\"libtorch_ms\": %s, \"psnr_fixed_vs_float_db\": %.3f, \"fixed_level\": \"%s\", "
        "\"fixed_baseline_ms\": %.4f, \"fixed_baseline_level\": \"%s\", \"gradients_ms\": %.4f, "
        "\"gmac_per_frame\": %.4f}\n",
        o.size, w->channels, w->width, o.threads, float_ms, fixed_ms,
        torch_ms >= 0 ? std::to_string(torch_ms).c_str() : "null", psnr, to_string(best), fixed_base_ms,
        to_string(base_level), grad_ms, static_cast<double>(macs) * 1e-9);
    js << buf;
    if (!js) {
      std::fprintf(stderr, "bench encoder: cannot write %s\n", o.json.c_str());
      return 3;
    }
  }
  return 0;
}

}  // namespace msvs
