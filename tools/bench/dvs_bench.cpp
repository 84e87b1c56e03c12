#include "dvs_bench.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <vector>

#include "bench_timing.hpp"
#include "msvs/control/dvs.hpp"
#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/fusion/gradient.hpp"

#ifdef MSVS_HAVE_VISP
#include "visp_shim.hpp"
#endif

namespace msvs::bench {
namespace {

struct Views {
  Intrinsics cam;
  Image desired, current;
  Mask dvalid, cvalid;
};

// Klimt on ViSP's plane, desired and a displaced current view, at W x H (ViSP's field of view).
Views make_views(const Cube& tex, int W, int H) {
  PlanarTarget target{tex, 0.60, 0.43};
  const double k = W / 320.0;
  Views v;
  v.cam = {870 * k, 870 * k, W / 2.0, H / 2.0, W, H};
  SimCamera sc(v.cam, &target);
  sc.set_bit_depth(8);
  Cube c;
  auto grab = [&](const Pose& cMo, Image& out, Mask& m) {
    sc.set_pose(cMo);
    sc.render(c, m);
    out = Image(W, H);
    std::copy(c.band(0).begin(), c.band(0).end(), out.data());
  };
  grab(make_pose({0, 0, 1}, {0, 0, 0}), v.desired, v.dvalid);
  grab(make_pose({0.01, -0.01, 1.02}, {deg2rad(1), deg2rad(-1), deg2rad(2)}), v.current, v.cvalid);
  return v;
}

struct MsvsTimes {
  double esm_ms, visp_law_ms;
  double blur_ms, grad_ms, mask_ms, law_ms;  // parts of esm_ms
};

MsvsTimes time_msvs(const Views& v, int reps) {
  MsvsTimes out{};
  for (int mode = 0; mode < 2; ++mode) {
    DvsConfig cfg;
    cfg.cam = v.cam;
    cfg.border = 10;
    cfg.interaction = mode == 0 ? InteractionAt::kMean : InteractionAt::kDesired;
    const float blur = mode == 0 ? 1.0F : 0.0F;
    Dvs dvs;
    (void)dvs.configure(cfg);
    Image sm;
    Image tmp;
    Image gu;
    Image gv;
    std::vector<std::uint8_t> scratch;
    Mask m = v.dvalid;
    auto prepare = [&](const Image& img) -> ConstImageView {
      if (blur <= 0) return img.view();
      gaussian_blur(img.view(), blur, sm, tmp);
      return sm.view();
    };
    ConstImageView ref = prepare(v.desired);
    gradients(ref, gu, gv);
    erode_mask(m, filter_support(blur), scratch);
    (void)dvs.set_reference(ref, gu.view(), gv.view(), &m);
    Mask cm;
    DvsStep step;
    // Features (smoothing, gradients, valid mask) and law, as one control iteration.
    const double t = median_ms(reps, [&] {
      ConstImageView cur = prepare(v.current);
      if (mode == 0) gradients(cur, gu, gv);
      cm = v.cvalid;
      erode_mask(cm, filter_support(blur), scratch);
      (void)dvs.step(cur, gu.view(), gv.view(), &cm, 20, 0.04, step);
    });
    (mode == 0 ? out.esm_ms : out.visp_law_ms) = t;
    if (mode == 0) {
      ConstImageView cur = prepare(v.current);
      out.blur_ms = median_ms(reps, [&] { (void)prepare(v.current); });
      out.grad_ms = median_ms(reps, [&] { gradients(cur, gu, gv); });
      out.mask_ms = median_ms(reps, [&] {
        cm = v.cvalid;
        erode_mask(cm, filter_support(blur), scratch);
      });
      out.law_ms = median_ms(reps, [&] { (void)dvs.step(cur, gu.view(), gv.view(), &cm, 20, 0.04, step); });
    }
  }
  return out;
}

#ifdef MSVS_HAVE_VISP
std::vector<unsigned char> to_u8(const Image& img) {
  std::vector<unsigned char> out(img.size());
  for (std::size_t i = 0; i < img.size(); ++i)
    out[i] = static_cast<unsigned char>(std::clamp(std::lround(img.data()[i] * 255.0F), 0L, 255L));
  return out;
}
double time_visp(const Views& v, int reps) {
  const auto Id = to_u8(v.desired);
  const auto I = to_u8(v.current);
  return visp_time_feature_law(Id.data(), I.data(), v.cam.width, v.cam.height, v.cam.px, v.cam.py, v.cam.u0, v.cam.v0,
                               reps);
}
VispServoResult run_visp_servo(const std::string& klimt, const CdMc* start, int max_iters) {
  const auto tex = read_cube(klimt);
  if (!tex) return {};
  std::vector<unsigned char> t(tex->plane_size());
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = static_cast<unsigned char>(std::lround(tex->band(0)[i] * 255.0F));
  return visp_run_servo(t.data(), tex->width(), tex->height(), start, max_iters);
}
#endif

// The per-iteration timings at two sizes, msvs beside ViSP (printed and into j["sizes"]).
void time_all(const Cube& tex, const DvsBenchOptions& o, nlohmann::json& j) {
  std::printf("%-9s %16s %16s %14s %14s %12s\n", "size", "msvs esm+blur ms", "msvs visp-law ms", "visp ms", "ratio esm",
              "ratio law");
  for (const auto& [W, H] : {std::pair{320, 240}, std::pair{512, 512}}) {
    const Views v = make_views(tex, W, H);
    const int reps = o.reps > 0 ? o.reps : (W * H > 100000 ? 60 : 200);
    const MsvsTimes m = time_msvs(v, reps);
    double visp = -1;
#ifdef MSVS_HAVE_VISP
    visp = time_visp(v, reps);
#endif
    std::printf("%4dx%-4d %16.3f %16.3f %14.3f %14.1f %12.1f\n", W, H, m.esm_ms, m.visp_law_ms, visp,
                visp > 0 ? visp / m.esm_ms : 0.0, visp > 0 ? visp / m.visp_law_ms : 0.0);
    std::printf("          esm parts: blur %.3f, gradients %.3f, mask %.3f, interaction + H + solve %.3f ms\n",
                m.blur_ms, m.grad_ms, m.mask_ms, m.law_ms);
    j["sizes"].push_back(
        {{"esm_parts_ms", {{"blur", m.blur_ms}, {"gradients", m.grad_ms}, {"mask", m.mask_ms}, {"law", m.law_ms}}},
         {"width", W},
         {"height", H},
         {"msvs_esm_ms", m.esm_ms},
         {"msvs_visp_law_ms", m.visp_law_ms},
         {"visp_ms", visp > 0 ? nlohmann::json(visp) : nlohmann::json(nullptr)},
         {"ratio_visp_over_msvs_esm", visp > 0 ? nlohmann::json(visp / m.esm_ms) : nlohmann::json(nullptr)}});
  }
}

}  // namespace

int run_dvs_bench(const DvsBenchOptions& o) {
  const std::string klimt = o.klimt.empty() ? "/usr/share/visp-images-data/ViSP-images/Klimt/Klimt.pgm" : o.klimt;
  auto tex = read_cube(klimt);
  if (!tex) {
    std::fprintf(stderr, "msvs-bench: %s\n", tex.error().message.c_str());
    return 2;
  }
  nlohmann::json j;
  double a[6] = {0, 0, 0, 0, 0, 0};
  if (!o.init.empty()) {
    std::istringstream is(o.init);
    for (double& x : a) is >> x;
    std::string rest;
    if (!is || (is >> rest)) {
      std::fprintf(stderr, "msvs-bench dvs: --init: expected six numbers \"tx ty tz rx ry rz\", got '%s'\n",
                   o.init.c_str());
      return 2;
    }
  }
  j["sizes"] = nlohmann::json::array();
  if (!o.servo_only) time_all(tex.value(), o, j);
#ifdef MSVS_HAVE_VISP
  const CdMc start{a[0], a[1], a[2], a[3], a[4], a[5]};
  const VispServoResult r = run_visp_servo(klimt, o.init.empty() ? nullptr : &start, o.max_iters);
  std::printf("ViSP 3.5 servo on its Klimt example from %s: %d iterations (%s), final %.3f mm, %.4f deg, SSE %.0f\n",
              o.init.empty() ? "its own start" : ("--init \"" + o.init + "\"").c_str(), r.iterations,
              r.stopped ? "its SSE stop" : "the iteration cap", r.t_mm, r.r_deg, r.sse);
  j["visp_servo"] = {{"init", o.init},
                     {"iterations", r.iterations},
                     {"stopped", r.stopped},
                     {"final_translation_error_mm", r.t_mm},
                     {"final_rotation_error_deg", r.r_deg},
                     {"final_sse", r.sse}};
#else
  std::printf("ViSP not found at build time: install libvisp-dev for the side-by-side numbers\n");
#endif
  if (!o.json.empty()) std::ofstream(o.json) << j.dump(2) << "\n";
  return 0;
}

}  // namespace msvs::bench
