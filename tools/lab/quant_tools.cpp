// msvs-lab calibrate / quant-report: activation ranges for the fixed-point encoder from the training
// split, and the per-stage agreement (SQNR) of the fixed engine with the float engine on the test split.
#include "quant_tools.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>

#include "fusion_factory.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/fusion/encoder.hpp"
#include "msvs/fusion/fixed_encoder.hpp"
#include "msvs/fusion/gradient.hpp"
#include "msvs/fusion/metrics.hpp"

namespace msvs::lab {
namespace {

struct StageStore {
  std::map<int, std::vector<float>> t;
  static void fn(void* ctx, int stage, std::size_t first, const float* d, int per, std::size_t np) {
    auto& v = static_cast<StageStore*>(ctx)->t[stage];
    const std::size_t need = (first + np) * static_cast<std::size_t>(per);
    if (v.size() < need) v.resize(need);
    std::copy(d, d + np * static_cast<std::size_t>(per),
              v.begin() + static_cast<std::ptrdiff_t>(first * static_cast<std::size_t>(per)));
  }
};

}  // namespace

int run_calibrate(const CalibrateOptions& o) {
  auto w = load_weights_file(o.weights);
  if (!w) {
    std::fprintf(stderr, "msvs-lab calibrate: %s\n", w.error().message.c_str());
    return exit_code(w.error());
  }
  FloatEncoder f;
  if (auto st = f.load(*w); !st) {
    std::fprintf(stderr, "msvs-lab calibrate: %s\n", st.error().message.c_str());
    return 2;
  }
  QuantCalibrator cal(w->blocks);
  f.set_probe(cal.probe());
  const auto split = dataset_split(o.size);
  Image out;
  int n = 0;
  // Clean and with the paper's noise (mean 0.05, variance 0.02): the ranges must cover both.
  for (const SceneSpec& s : split.train) {
    auto cube = generate_scene(s);
    if (!cube) return exit_code(cube.error());
    for (int noisy = 0; noisy < 2; ++noisy) {
      Cube c = *cube;
      if (noisy != 0) {
        GaussianRng rng(s.seed * 7 + 1);
        add_noise(c, 0.05, 0.02, rng);
      }
      Cube deriv;
      if (w->kind != EncoderKind::kImage) band_derivatives(c, w->kind == EncoderKind::kGradX, deriv);
      const Cube& in = w->kind == EncoderKind::kImage ? c : deriv;
      if (auto st = f.run(in, out); !st) return 3;
      ++n;
    }
  }
  cal.store(*w);
  std::printf("calibrated on %d frames (%zu training scenes, clean and noisy) at %dx%d:", n, split.train.size(), o.size,
              o.size);
  for (float v : cal.absmax()) std::printf(" %.4g", static_cast<double>(v));
  std::printf("\n");
  const auto bytes = serialize_weights(*w);
  std::ofstream os(o.out, std::ios::binary);
  os.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!os) {
    std::fprintf(stderr, "msvs-lab calibrate: cannot write %s\n", o.out.c_str());
    return 3;
  }
  std::printf("wrote %s\n", o.out.c_str());
  return 0;
}

int run_quant_report(const QuantReportOptions& o) {
  auto w = load_weights_file(o.weights);
  if (!w) {
    std::fprintf(stderr, "msvs-lab quant-report: %s\n", w.error().message.c_str());
    return exit_code(w.error());
  }
  FloatEncoder f;
  FixedEncoder q;
  if (auto st = f.load(*w); !st) return 2;
  if (auto st = q.load(*w); !st) {
    std::fprintf(stderr, "msvs-lab quant-report: %s\n", st.error().message.c_str());
    return 2;
  }
  const auto split = dataset_split(o.size);
  const int stages = probe_stage_count(w->blocks);
  std::vector<double> sig(static_cast<std::size_t>(stages), 0), err(static_cast<std::size_t>(stages), 0);
  std::vector<double> dot(static_cast<std::size_t>(stages), 0), qq(static_cast<std::size_t>(stages), 0);
  nlohmann::json j;
  j["weights"] = o.weights;
  j["size"] = o.size;
  j["scenes"] = nlohmann::json::array();
  double psnr_min = 1e9, psnr_sum = 0;
  for (const SceneSpec& s : split.test) {
    auto cube = generate_scene(s);
    if (!cube) return exit_code(cube.error());
    for (int noisy = 0; noisy < 2; ++noisy) {
      Cube c = *cube;
      if (noisy != 0) {
        GaussianRng rng(s.seed * 7 + 3);
        add_noise(c, 0.05, 0.02, rng);
      }
      Cube deriv;
      if (w->kind != EncoderKind::kImage) band_derivatives(c, w->kind == EncoderKind::kGradX, deriv);
      const Cube& in = w->kind == EncoderKind::kImage ? c : deriv;
      StageStore fs, qs;
      f.set_probe(Probe{&StageStore::fn, &fs});
      q.set_probe(Probe{&StageStore::fn, &qs});
      Image fo, qo;
      if (!f.run(in, fo) || !q.run(in, qo)) return 3;
      for (int st = 0; st < stages; ++st) {
        const auto& a = fs.t[st];
        const auto& b = qs.t[st];
        for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
          const double x = a[i], y = b[i];
          sig[static_cast<std::size_t>(st)] += x * x;
          err[static_cast<std::size_t>(st)] += (x - y) * (x - y);
          dot[static_cast<std::size_t>(st)] += x * y;
          qq[static_cast<std::size_t>(st)] += y * y;
        }
      }
      const double p = psnr_range(fo, qo);
      psnr_min = std::min(psnr_min, p);
      psnr_sum += p;
      j["scenes"].push_back({{"family", s.family}, {"seed", s.seed}, {"noisy", noisy != 0}, {"psnr_db", p}});
    }
  }
  std::printf("%-18s %10s %10s\n", "stage", "SQNR dB", "cosine");
  j["stages"] = nlohmann::json::array();
  for (int st = 0; st < stages; ++st) {
    const auto u = static_cast<std::size_t>(st);
    const double sqnr = 10.0 * std::log10(sig[u] / std::max(err[u], 1e-30));
    const double cosv = dot[u] / std::sqrt(sig[u] * qq[u]);
    std::printf("%-18s %10.1f %10.6f\n", probe_stage_name(st).c_str(), sqnr, cosv);
    j["stages"].push_back({{"stage", probe_stage_name(st)}, {"sqnr_db", sqnr}, {"cosine", cosv}});
  }
  const double mean = psnr_sum / static_cast<double>(2 * split.test.size());
  std::printf("fused image, fixed vs float, %zu test scenes clean+noisy at %d: PSNR mean %.1f dB, min %.1f dB\n",
              split.test.size(), o.size, mean, psnr_min);
  j["psnr_mean_db"] = mean;
  j["psnr_min_db"] = psnr_min;
  if (!o.json.empty()) std::ofstream(o.json) << j.dump(2) << "\n";
  return psnr_min >= 40.0 ? 0 : 1;
}

}  // namespace msvs::lab
