#include "fusion_eval.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "fusion_factory.hpp"
#include "msvs/drivers/image_io.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/fusion/gradient.hpp"
#include "msvs/fusion/metrics.hpp"

namespace msvs::lab {
namespace {

double rmse(const Image& a, const Image& b, int border) {
  double s = 0;
  std::size_t n = 0;
  for (int y = border; y < a.height() - border; ++y)
    for (int x = border; x < a.width() - border; ++x) {
      const double d = static_cast<double>(a(y, x) - b(y, x));
      s += d * d;
      ++n;
    }
  return std::sqrt(s / static_cast<double>(n));
}

}  // namespace

int run_fusion_eval(const FusionEvalOptions& o) {
  std::filesystem::create_directories(o.out);
  const auto split = dataset_split(o.size);
  nlohmann::json j;
  j["noise"] = {{"mean", o.noise_mean}, {"variance", o.noise_var}};
  j["scenes"] = nlohmann::json::array();
  const char* methods[] = {"lb", "ps", "mean", "pca"};
  std::map<std::string, double> psnr_sum;
  std::map<std::string, double> ms_sum;
  double gx_rmse = 0;
  double gy_rmse = 0;
  double ae_ms = 0;
  double computed_ms = 0;
  auto genc = compose_gradient_encoders("");
  std::printf("%-12s %8s %8s %8s %8s   (PSNR of fused(noisy) vs fused(clean), dB)\n", "scene", "lb", "ps", "mean",
              "pca");
  for (const auto& spec : split.test) {
    auto clean = generate_scene(spec);
    if (!clean) return 2;
    Cube noisy = clean.value();
    GaussianRng rng(o.seed + spec.seed);
    add_noise(noisy, o.noise_mean, o.noise_var, rng);
    nlohmann::json sj = {{"scene", spec.family + "-" + std::to_string(spec.seed)}};
    std::printf("%-12s", (spec.family + "-" + std::to_string(spec.seed)).c_str());
    for (const char* m : methods) {
      auto f = compose_fusion(m, std::string(m) == "lb" ? o.weights : std::string());
      if (!f) {
        std::fprintf(stderr, "%s\n", f.error().message.c_str());
        return 2;
      }
      Image fc;
      Image fn;
      (void)f.value()->fit_reference(clean.value(), nullptr);
      (void)f.value()->fuse(clean.value(), fc);
      (void)f.value()->fuse(noisy, fn);  // warm
      const auto t0 = std::chrono::steady_clock::now();
      (void)f.value()->fuse(noisy, fn);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      const double p = psnr_range(fc, fn);
      psnr_sum[m] += p;
      ms_sum[m] += ms;
      sj[std::string(m) + "_psnr_db"] = p;
      sj[std::string(m) + "_ms"] = ms;
      std::printf(" %8.2f", p);
      const std::string stem = o.out + "/" + spec.family + "-" + std::to_string(spec.seed) + "-" + m;
      (void)write_png(stem + "-clean.png", fc.view(), 0.0F, 0.0F);
      (void)write_png(stem + "-noisy.png", fn.view(), 0.0F, 0.0F);
      if (std::string(m) == "lb" && genc) {
        // Gradient encoders against the 7-tap derivative of the fused image (clean input).
        Image gu;
        Image gv;
        Image cu;
        Image cv;
        auto t1 = std::chrono::steady_clock::now();
        (void)genc.value()->gradients(clean.value(), gu, gv);
        ae_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
        t1 = std::chrono::steady_clock::now();
        gradients(fc.view(), cu, cv);
        computed_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
        const double rx = rmse(gu, cu, 10);
        const double ry = rmse(gv, cv, 10);
        gx_rmse += rx;
        gy_rmse += ry;
        sj["gradient_rmse_x"] = rx;
        sj["gradient_rmse_y"] = ry;
      }
    }
    std::printf("\n");
    j["scenes"].push_back(sj);
  }
  const auto n = static_cast<double>(split.test.size());
  std::printf("%-12s", "mean");
  for (const char* m : methods) {
    std::printf(" %8.2f", psnr_sum[m] / n);
    j["mean_psnr_db"][m] = psnr_sum[m] / n;
    j["mean_fusion_ms"][m] = ms_sum[m] / n;
  }
  std::printf("\nfusion ms per %dx%d frame:", o.size, o.size);
  for (const char* m : methods) std::printf(" %s %.1f", m, ms_sum[m] / n);
  std::printf("\n");
  if (genc) {
    j["gradient_rmse"] = {{"x", gx_rmse / n}, {"y", gy_rmse / n}};
    j["gradient_ms"] = {{"autoencoders", ae_ms / n}, {"computed", computed_ms / n}};
    std::printf(
        "gradient encoders vs computed gradients of the fused image: RMSE x %.4f, y %.4f (paper 0.039, 0.064); "
        "time %.1f ms vs %.2f ms\n",
        gx_rmse / n, gy_rmse / n, ae_ms / n, computed_ms / n);
  } else {
    std::printf("gradient encoders: %s\n", genc.error().message.c_str());
  }
  std::ofstream(o.out + "/fusion-eval.json") << j.dump(2) << "\n";
  std::printf("wrote %s/fusion-eval.json and the fused images\n", o.out.c_str());
  return 0;
}

}  // namespace msvs::lab
