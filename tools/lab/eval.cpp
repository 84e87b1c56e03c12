#include "eval.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "fusion_factory.hpp"
#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/drivers/thread_pool.hpp"
#include "plot.hpp"
#include "sim_runner.hpp"
#ifdef MSVS_HAVE_VISP
#include "visp_shim.hpp"
#endif

namespace msvs::lab {
namespace {

using Clock = std::chrono::steady_clock;

const char* const kFamilies[] = {"vehicle", "forest", "rocks", "field"};
const char* const kMethods[] = {"lb", "ps", "mean", "pca"};
constexpr double kPaperNoiseMean = 0.05, kPaperNoiseVar = 0.020;  // paper-hl-msvs.md, noisy experiments
constexpr double kSuccessT = 0.01, kSuccessR = 1.0;               // m, deg (ground truth)
// The plane and its scene enlarged 3x around the same centre (2.4 m): from 0.4 m farther and rotated
// (and from the domain sweep's starts) a 0.8 m plane's edge enters the view, which would be another
// experiment (the reference view itself is the same).
constexpr double kPlaneExtent = 3;
// The paper's iterations to converge with noise from 0.4 m + 150 degrees (quoted): about 400 for
// learned fusion, about 500 for Pixel Selection.
constexpr int kPaperItersLb = 400, kPaperItersPs = 500;
// The paper's Table I (paper-hl-msvs.md): fused-image generation 60-70 ms, whole cycle 150-160 ms, on
// a 14-core workstation; quoted, not measured here.
constexpr const char* kPaperFusionMs = "60-70";
constexpr const char* kPaperCycleMs = "150-160";

struct Row {
  std::string family, method;
  double noise_var = 0;
  double rot_deg = 0;
  double t_m = 0;  // initial translation (m)
  bool converged = false;
  int iterations = 0;
  double t_mm = 0, r_deg = 0, rmse = 0;
  double oscillation = 1;
  double fusion_ms = 0, control_ms = 0;
  std::string stop;
};

// Total variation of an error curve over its range: 1 for a monotonic approach, more when it swings.
double oscillation(const std::vector<double>& e) {
  if (e.size() < 2) return 1;
  double tv = 0;
  for (std::size_t k = 1; k < e.size(); ++k) tv += std::abs(e[k] - e[k - 1]);
  const auto [mn, mx] = std::minmax_element(e.begin(), e.end());
  return *mx - *mn > 1e-12 ? tv / (*mx - *mn) : 1.0;
}

struct Runner {
  EvalOptions o;
  int size = 128, max_iters = 300;
  std::map<std::string, SimResult> kept;  // runs whose curves are plotted

  Result<Row> run(const std::string& family, const std::string& method, double noise_var,
                  const std::array<double, 6>& init, std::uint64_t seed, const std::string& keep_as = "") {
    SimOptions s;
    s.scenario = "default";
    s.scene = family;
    s.fusion = method;
    s.noise_mean = noise_var > 0 ? kPaperNoiseMean : 0;
    s.noise_var = noise_var;
    s.seed = seed;
    s.init = init;
    s.max_iters = max_iters;
    s.width = s.height = size;
    s.threads = o.threads;
    s.plane_extent = kPlaneExtent;
    auto r = run_sim(s);
    if (!r) return r.error();
    const SimResult& res = r.value();
    Row row;
    row.family = family;
    row.method = method;
    row.noise_var = noise_var;
    row.rot_deg = std::sqrt(init[3] * init[3] + init[4] * init[4] + init[5] * init[5]);
    row.t_m = std::sqrt(init[0] * init[0] + init[1] * init[1] + init[2] * init[2]);
    // Success is judged on ground truth, as the paper's figures do: the run ends within 1 cm and
    // 1 degree; its iterations are those to settle there (the first after which it stays inside).
    // The simulator's own stopping rule (photometric floor or drift) is kept as stop_reason.
    row.converged = res.final_translation_error_m < kSuccessT && res.final_rotation_error_deg < kSuccessR;
    row.iterations = res.iterations;
    if (row.converged) {
      int settle = static_cast<int>(res.history.size()) - 1;
      while (settle > 0 && res.history[static_cast<std::size_t>(settle - 1)].translation_error_m < kSuccessT &&
             res.history[static_cast<std::size_t>(settle - 1)].rotation_error_deg < kSuccessR)
        --settle;
      row.iterations = settle;
    }
    row.t_mm = res.final_translation_error_m * 1000;
    row.r_deg = res.final_rotation_error_deg;
    row.rmse = res.final_photometric_rmse;
    std::vector<double> te, re;
    for (const auto& h : res.history) {
      te.push_back(h.translation_error_m);
      re.push_back(h.rotation_error_deg);
    }
    row.oscillation = std::max(oscillation(te), oscillation(re));
    row.fusion_ms = res.fusion_ms_mean;
    row.control_ms = res.control_ms_mean;
    row.stop = res.stop_reason;
    if (!keep_as.empty()) kept[keep_as] = res;
    std::printf("eval: %-7s %-4s noise %.3f t %.2f m rot %5.1f deg: %s in %d it, %.2f mm %.3f deg, osc %.2f\n",
                family.c_str(), method.c_str(), noise_var, row.t_m, row.rot_deg,
                row.converged ? "converged" : "NOT converged", row.iterations, row.t_mm, row.r_deg, row.oscillation);
    std::fflush(stdout);
    return row;
  }
};

nlohmann::json to_json(const Row& r) {
  return {{"family", r.family},
          {"method", r.method},
          {"noise_var", r.noise_var},
          {"rotation_deg", r.rot_deg},
          {"translation_m", r.t_m},
          {"converged", r.converged},
          {"iterations", r.iterations},
          {"final_translation_error_mm", r.t_mm},
          {"final_rotation_error_deg", r.r_deg},
          {"final_photometric_rmse", r.rmse},
          {"oscillation", r.oscillation},
          {"fusion_ms_mean", r.fusion_ms},
          {"control_ms_mean", r.control_ms},
          {"stop_reason", r.stop}};
}

// Min-max to 8 bits for display.
cv::Mat to_gray8(const Image& im, int tile) {
  float mn = 1e30F, mx = -1e30F;
  for (int y = 0; y < im.height(); ++y)
    for (int x = 0; x < im.width(); ++x) {
      mn = std::min(mn, im(y, x));
      mx = std::max(mx, im(y, x));
    }
  cv::Mat m(im.height(), im.width(), CV_8UC1);
  const float k = mx > mn ? 255.0F / (mx - mn) : 0.0F;
  for (int y = 0; y < im.height(); ++y)
    for (int x = 0; x < im.width(); ++x)
      m.at<unsigned char>(y, x) = static_cast<unsigned char>(std::clamp((im(y, x) - mn) * k, 0.0F, 255.0F));
  cv::Mat out;
  cv::resize(m, out, {tile, tile}, 0, 0, cv::INTER_AREA);
  return out;
}

// The paper's Fig. 7/10: each method's fused image of the reference view, clean and noisy.
Status fused_figure(const std::string& family, int size, const std::string& path, std::uint64_t seed) {
  auto cube = generate_scene({family, 1, size});
  if (!cube) return cube.error();
  Cube noisy = cube.value();
  GaussianRng rng(seed);
  add_noise(noisy, kPaperNoiseMean, kPaperNoiseVar, rng);
  const int tile = 192, pad = 24;
  cv::Mat fig(pad + 4 * (tile + pad), 2 * tile + 3 * pad + 60, CV_8UC1, cv::Scalar(255));
  cv::putText(fig, family + ": clean | noise 0.05/0.020", {pad, 17}, cv::FONT_HERSHEY_SIMPLEX, 0.5, 0, 1, cv::LINE_AA);
  int row = 0;
  for (const char* m : kMethods) {
    auto f = compose_fusion(m, "", "auto");
    if (!f) return f.error();
    Image a, b;
    if (auto st = f.value()->fit_reference(cube.value(), nullptr); !st) return st;
    if (auto st = f.value()->fuse(cube.value(), a); !st) return st;
    if (auto st = f.value()->fuse(noisy, b); !st) return st;
    const int y0 = pad + row * (tile + pad);
    to_gray8(a, tile).copyTo(fig(cv::Rect(60 + pad, y0, tile, tile)));
    to_gray8(b, tile).copyTo(fig(cv::Rect(60 + 2 * pad + tile, y0, tile, tile)));
    cv::putText(fig, m, {8, y0 + tile / 2}, cv::FONT_HERSHEY_SIMPLEX, 0.6, 0, 1, cv::LINE_AA);
    ++row;
  }
  if (!cv::imwrite(path, fig)) return bad_input(path + ": cannot write PNG");
  return ok_status();
}

// " lb 100% and 0%; mean ...": each method's success rate at the first and the last sweep level.
std::string first_last_rates(const std::map<std::string, std::vector<double>>& rates) {
  std::string out;
  const char* sep = " ";
  for (const auto& [m, v] : rates) {
    if (v.empty()) continue;
    out += sep + m + " " + std::to_string(std::lround(100 * v.front())) + "% and " +
           std::to_string(std::lround(100 * v.back())) + "%";
    sep = "; ";
  }
  return out;
}

std::string cell(const Row& r) {
  char b[96];
  if (r.converged)
    std::snprintf(b, sizeof b, "yes, %d it, %.2f mm, %.3f°", r.iterations, r.t_mm, r.r_deg);
  else
    std::snprintf(b, sizeof b, "**no** (%.0f mm, %.1f°)", r.t_mm, r.r_deg);
  return b;
}

// Random unit vector (seeded).
Eigen::Vector3d unit(GaussianRng& g) {
  Eigen::Vector3d v(g.normal(), g.normal(), g.normal());
  return v / v.norm();
}

// A start of the convergence-domain sweep, from wherever the reference is in view (the issue's
// definition of the large-displacement domain): the camera displaced by `tm` in a random direction
// (at least 0.45 m from the plane), aimed at the reference view's centre, rolled about its optical
// axis by `rd` degrees (random sign) and tilted by a random min(rd / 4, 5) degrees.
std::array<double, 6> domain_start(GaussianRng& g, double tm, double rd) {
  constexpr double kDepth = 0.8;  // the default scenario's plane distance
  Eigen::Vector3d t;
  do {
    t = unit(g) * tm;
  } while (kDepth - t.z() < 0.45);
  const Eigen::Vector3d z = (Eigen::Vector3d(0, 0, kDepth) - t).normalized();
  const Eigen::Vector3d x = (Eigen::Vector3d::UnitX() - z.x() * z).normalized();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  const double roll = deg2rad(rd) * (g.uniform() < 0.5 ? -1 : 1);
  R = R * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const double a = 2 * std::numbers::pi * g.uniform();
  const Eigen::Vector3d tilt_axis(std::cos(a), std::sin(a), 0);
  R = R * Eigen::AngleAxisd(deg2rad(std::min(rd / 4, 5.0)), tilt_axis).toRotationMatrix();
  const Eigen::Vector3d tu = theta_u(R) * (180.0 / std::numbers::pi);
  return {t.x(), t.y(), t.z(), tu.x(), tu.y(), tu.z()};
}

}  // namespace

int run_eval(const EvalOptions& o) {
  const auto t_start = Clock::now();
  std::filesystem::create_directories(o.out);
  Runner R;
  R.o = o;
  R.size = o.size > 0 ? o.size : (o.quick ? 128 : 512);
  const int repro_size = R.size, sweep_size = o.sweep_size > 0 ? o.sweep_size : 128;
  R.max_iters = o.quick ? 300 : 800;
  const std::vector<double> rotations = o.quick ? std::vector<double>{15} : std::vector<double>{15, 45, 90, 150};
  nlohmann::json J;
  J["setup"] = {{"quick", o.quick},
                {"image_size", R.size},
                {"sweep_image_size", sweep_size},
                {"max_iterations", R.max_iters},
                {"noise", {{"mean", kPaperNoiseMean}, {"variance", kPaperNoiseVar}}},
                {"disturbance", "0.4 m along the optical axis (away from the plane) + rotation about it"},
                {"law", "esm (L from the mean of current and desired gradients, LM)"}};
  std::vector<Row> repro;
  auto fail = [](const Error& e) {
    std::fprintf(stderr, "msvs-lab eval: %s\n", e.message.c_str());
    return exit_code(e);
  };

  // 1. Reproduce: families x methods x clean/noisy x rotations.
  for (const double rot : rotations)
    for (const char* fam : kFamilies)
      for (const double nv : {0.0, kPaperNoiseVar})
        for (const char* m : kMethods) {
          const std::string keep = rot == rotations.front() && nv > 0 ? std::string(fam) + "/" + m : "";
          auto r = R.run(fam, m, nv, {0, 0, -0.4, 0, 0, rot}, o.seed, keep);
          if (!r) return fail(r.error());
          repro.push_back(r.value());
        }
  J["reproduce"] = nlohmann::json::array();
  for (const Row& r : repro) J["reproduce"].push_back(to_json(r));

  // Figures: fused images (Fig. 7/10), convergence with noise (Fig. 9/12).
  std::vector<std::string> figures;
  for (const char* fam : kFamilies) {
    const std::string p = std::string("fused_") + fam + ".png";
    if (auto st = fused_figure(fam, o.quick ? 256 : 512, o.out + "/" + p, o.seed); !st) return fail(st.error());
    figures.push_back(p);
    Panel t{"translation error (mm, log)", {}, true}, rr{"rotation error (deg, log)", {}, true},
        ph{"photometric RMSE (log)", {}, true};
    for (const char* m : kMethods) {
      const auto it = R.kept.find(std::string(fam) + "/" + m);
      if (it == R.kept.end()) continue;
      Series a{m, {}}, b{m, {}}, c{m, {}};
      for (const auto& h : it->second.history) {
        a.y.push_back(h.translation_error_m * 1000);
        b.y.push_back(h.rotation_error_deg);
        c.y.push_back(h.rmse);
      }
      t.series.push_back(a);
      rr.series.push_back(b);
      ph.series.push_back(c);
    }
    const std::string cp = std::string("convergence_noisy_") + fam + ".png";
    char title[160];
    std::snprintf(title, sizeof title, "%s, noise 0.05/0.020, 0.4 m + %.0f deg: each fusion method", fam,
                  rotations.front());
    if (auto st = plot_panels(o.out + "/" + cp, {t, rr, ph}, title); !st) return fail(st.error());
    figures.push_back(cp);
  }

  // Timing (Table I): one fused image of each method at 512 x 512 and the law, median of 5.
  nlohmann::json timing = nlohmann::json::array();
  {
    auto cube = generate_scene({"vehicle", 1, 512});
    if (!cube) return fail(cube.error());
    ThreadPool pool(o.threads);
    for (const char* m : kMethods) {
      auto f = compose_fusion(m, "", "auto");
      if (!f) return fail(f.error());
      f.value()->set_parallel(&pool);
      if (auto st = f.value()->fit_reference(cube.value(), nullptr); !st) return fail(st.error());
      Image out;
      std::vector<double> ms;
      for (int k = 0; k < 6; ++k) {
        const auto t0 = Clock::now();
        if (auto st = f.value()->fuse(cube.value(), out); !st) return fail(st.error());
        if (k > 0) ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      }
      std::sort(ms.begin(), ms.end());
      double control = 0;
      int n = 0;
      for (const Row& r : repro)
        if (r.method == m) {
          control += r.control_ms;
          ++n;
        }
      timing.push_back({{"method", m},
                        {"fusion_512_ms", ms[ms.size() / 2]},
                        {"control_ms_at_run_size", n ? control / n : 0.0},
                        {"threads", o.threads}});
    }
  }
  J["timing"] = timing;

  // 2. Convergence domain: random poses per displacement size (seeded). The sweeps run hundreds of
  // servoing runs, so at their own (smaller) image size.
  R.size = sweep_size;
  const std::vector<std::pair<double, double>> levels =
      o.quick ? std::vector<std::pair<double, double>>{{0.05, 5}, {0.2, 20}}
              : std::vector<std::pair<double, double>>{{0.05, 5}, {0.1, 10}, {0.2, 20}, {0.3, 30},
                                                       {0.4, 40}, {0.6, 90}, {0.0, 180}};
  const int per_level = o.quick ? 2 : 10;
  const std::vector<std::string> dom_methods =
      o.quick ? std::vector<std::string>{"lb", "ps"} : std::vector<std::string>{"lb", "ps", "mean", "pca"};
  J["domain"] = nlohmann::json::array();
  const std::vector<std::string> dom_families =
      o.quick ? std::vector<std::string>{"vehicle"} : std::vector<std::string>{"vehicle", "forest"};
  std::map<std::string, std::map<std::string, std::vector<double>>> dom_rate;  // family -> method -> per level
  GaussianRng g(o.seed * 7919 + 11);
  std::vector<std::array<double, 6>> poses;
  for (const auto& [tm, rd] : levels)
    for (int k = 0; k < per_level; ++k) poses.push_back(domain_start(g, tm, rd));
  for (const std::string& fam : dom_families)
    for (const std::string& m : dom_methods) {
      std::size_t p = 0;
      for (const auto& [tm, rd] : levels) {
        int ok = 0;
        double it_sum = 0;
        for (int k = 0; k < per_level; ++k, ++p) {
          auto r = R.run(fam, m, 0, poses[p], o.seed);
          if (!r) return fail(r.error());
          ok += r->converged ? 1 : 0;
          it_sum += r->converged ? r->iterations : 0;
        }
        const double rate = static_cast<double>(ok) / per_level;
        dom_rate[fam][m].push_back(rate);
        J["domain"].push_back({{"family", fam},
                               {"method", m},
                               {"translation_m", tm},
                               {"rotation_deg", rd},
                               {"poses", per_level},
                               {"success_rate", rate},
                               {"mean_iterations_converged", ok ? it_sum / ok : 0.0}});
      }
    }
  {
    std::vector<Panel> panels;
    for (const std::string& fam : dom_families) {
      Panel p{"success rate (clean, " + fam + "); x = displacement level", {}, false, 0.0, 1.0};
      for (const auto& [m, v] : dom_rate[fam]) p.series.push_back({m, v});
      panels.push_back(p);
    }
    std::string levels_txt;
    for (const auto& [tm, rd] : levels)
      levels_txt +=
          " " + std::to_string(static_cast<int>(tm * 100)) + "cm/" + std::to_string(static_cast<int>(rd)) + "deg";
    if (auto st = plot_panels(o.out + "/domain.png", panels, "convergence domain:" + levels_txt, "displacement level");
        !st)
      return fail(st.error());
    figures.push_back("domain.png");
  }

  // 3. Noise sweep (vehicle, the reproduction's disturbance): per level, runs with independent
  // noise seeds; success rate and the mean final error of the runs that converged.
  const std::vector<double> vars =
      o.quick ? std::vector<double>{0.005, 0.04} : std::vector<double>{0.005, 0.01, 0.02, 0.04, 0.08};
  const int noise_seeds = o.quick ? 1 : 5;
  J["noise_sweep"] = nlohmann::json::array();
  std::map<std::string, std::vector<double>> noise_err, noise_rate;
  for (const std::string& m : dom_methods)
    for (const double v : vars) {
      int ok = 0;
      double e = 0;
      for (int k = 0; k < noise_seeds; ++k) {
        const std::uint64_t seed = o.seed + 1000 * static_cast<std::uint64_t>(k);
        auto r = R.run("vehicle", m, v, {0, 0, -0.4, 0, 0, rotations.front()}, seed);
        if (!r) return fail(r.error());
        nlohmann::json jr = to_json(r.value());
        jr["noise_seed"] = seed;
        J["noise_sweep"].push_back(jr);
        if (r->converged) {
          ++ok;
          e += r->t_mm;
        }
      }
      noise_rate[m].push_back(static_cast<double>(ok) / noise_seeds);
      noise_err[m].push_back(ok > 0 ? e / ok : std::nan(""));
    }
  {
    Panel pr{"success rate (vehicle, 0.4 m + " + std::to_string(static_cast<int>(rotations.front())) +
                 " deg); x = noise level",
             {},
             false,
             0.0,
             1.0};
    Panel pe{"mean final error of the converged runs (mm, log)", {}, true};
    for (const auto& [m, v] : noise_rate) pr.series.push_back({m, v});
    for (const auto& [m, v] : noise_err) pe.series.push_back({m, v});
    std::string levels_txt;
    for (const double v : vars) {
      char b[24];
      std::snprintf(b, sizeof b, " %g", v);
      levels_txt += b;
    }
    if (auto st = plot_panels(o.out + "/noise.png", {pr, pe},
                              "noise sweep, variance" + levels_txt + " (mean 0.05), " + std::to_string(noise_seeds) +
                                  " noise seeds per level",
                              "noise level");
        !st)
      return fail(st.error());
    figures.push_back("noise.png");
  }

  // 4. The ViSP scenario beside ViSP itself.
  {
    SimOptions s;
    s.scenario = "visp";
    s.fusion = "ps";
    s.threads = o.threads;
    nlohmann::json v;
    for (const std::string law : {"esm", "visp"}) {
      s.law = law;
      auto r = run_sim(s);
      if (!r) return fail(r.error());
      v["msvs_" + law] = {{"converged", r->converged},
                          {"iterations", r->iterations},
                          {"final_translation_error_mm", r->final_translation_error_m * 1000},
                          {"final_rotation_error_deg", r->final_rotation_error_deg}};
    }
#ifdef MSVS_HAVE_VISP
    auto tex = read_cube("/usr/share/visp-images-data/ViSP-images/Klimt/Klimt.pgm");
    if (tex) {
      std::vector<unsigned char> px(tex->plane_size());
      for (std::size_t i = 0; i < px.size(); ++i)
        px[i] = static_cast<unsigned char>(std::lround(std::clamp(tex->band(0)[i], 0.0F, 1.0F) * 255.0F));
      const bench::VispServoResult vr = bench::visp_run_servo(px.data(), tex->width(), tex->height());
      v["visp"] = {{"iterations", vr.iterations},
                   {"final_translation_error_mm", vr.t_mm},
                   {"final_rotation_error_deg", vr.r_deg}};
    }
#endif
    J["visp_scenario"] = v;
  }
  J["figures"] = figures;
  J["elapsed_s"] = std::chrono::duration<double>(Clock::now() - t_start).count();
  {
    std::ofstream f(o.out + "/results.json");
    f << J.dump(2) << "\n";
  }

  // report.md: tables and a discussion computed from the numbers above.
  std::ostringstream md;
  R.size = repro_size;
  md << "# msvs evaluation" << (o.quick ? " (quick)" : "") << "\n\n"
     << "Generated by `msvs-lab eval" << (o.quick ? " --quick" : "")
     << (o.size > 0 ? " --size " + std::to_string(o.size) : std::string())
     << (o.sweep_size > 0 ? " --sweep-size " + std::to_string(o.sweep_size) : std::string()) << " --out " << o.out
     << "` in " << static_cast<int>(J["elapsed_s"].get<double>()) << " s. Every number below comes from that run ("
     << "`results.json`); the paper's are quoted as the paper's.\n\n"
     << "Setup: the simulated camera (" << R.size << "x" << R.size << ", 40-degree field of view) over a planar "
     << "multispectral scene 0.8 m away (the plane and its scene enlarged " << kPlaneExtent << "x around the same "
     << "centre, so that no start sees its edge); msvs' servo in phases: global registration of the fused image "
     << "against the reference, tracking under position-based servoing, then msvs' DVS law (ESM-style interaction, "
     << "Levenberg-Marquardt) for the last centimetre; start 0.4 m "
     << "further along the optical axis and rotated about it; noise: N(0.05, 0.020) added independently to every "
     << "band of every frame (the paper's). Stop: photometric error at its floor, or " << R.max_iters
     << " iterations. Success: the final ground-truth error is within 1 cm and 1°; \"it\" is the iterations to "
     << "settle there (stay inside from then on).\n\n";
  int conv_total[2][4] = {}, runs_total[2][4] = {};
  for (const double rot : rotations) {
    md << "## Reproduction: 0.4 m + " << rot
       << "°\n\n| scene | noise | lb | ps | mean | pca |\n|---|---|---|---|---|---|\n";
    for (const char* fam : kFamilies)
      for (const double nv : {0.0, kPaperNoiseVar}) {
        md << "| " << fam << " | " << (nv > 0 ? "noisy" : "clean") << " |";
        for (int mi = 0; mi < 4; ++mi)
          for (const Row& r : repro)
            if (r.family == fam && r.method == kMethods[mi] && r.noise_var == nv && std::abs(r.rot_deg - rot) < 1e-9) {
              md << " " << cell(r) << " |";
              ++runs_total[nv > 0][mi];
              conv_total[nv > 0][mi] += r.converged ? 1 : 0;
            }
        md << "\n";
      }
    md << "\n";
  }
  md << "Converged runs out of " << runs_total[0][0]
     << " per method:\n\n| | lb | ps | mean | pca |\n|---|---|---|---|---|\n";
  for (int n = 0; n < 2; ++n) {
    md << "| " << (n ? "noisy" : "clean") << " |";
    for (int mi = 0; mi < 4; ++mi) md << " " << conv_total[n][mi] << " |";
    md << "\n";
  }
  {
    // The paper's headline: iterations to converge with noise from 0.4 m + its largest rotation.
    const double rot = rotations.back();
    md << "\nWith the paper's noise from 0.4 m + " << rot
       << "°: iterations to settle within 1 cm / 1°, per family, beside the paper's (quoted; its own scene).\n\n"
       << "| method | vehicle | forest | rocks | field | the paper |\n|---|---|---|---|---|---|\n";
    for (const char* m : kMethods) {
      md << "| " << m << " |";
      for (const char* fam : kFamilies)
        for (const Row& r : repro)
          if (r.family == fam && r.method == m && r.noise_var > 0 && std::abs(r.rot_deg - rot) < 1e-9)
            md << " " << (r.converged ? std::to_string(r.iterations) : std::string("no")) << " |";
      md << " "
         << (std::string(m) == "lb"   ? "about " + std::to_string(kPaperItersLb)
             : std::string(m) == "ps" ? "about " + std::to_string(kPaperItersPs)
                                      : std::string("-"))
         << " |\n";
    }
  }
  md << "\nOscillation (total variation of the error curves over their range; 1 = monotonic), mean over the noisy "
        "runs that converged:";
  for (const char* m : kMethods) {
    double s = 0;
    int n = 0;
    for (const Row& r : repro)
      if (r.method == m && r.noise_var > 0 && r.converged) {
        s += r.oscillation;
        ++n;
      }
    md << " " << m << " " << (n ? std::to_string(s / n).substr(0, 4) : std::string("-"));
  }
  md << ".\n\n## Figures\n\n";
  for (const std::string& f : figures) md << "![" << f << "](" << f << ")\n\n";
  md << "## Timing (the paper's Table I beside this machine)\n\n| method | fused image 512x512 (ms) | control law (ms, "
        "at "
     << R.size << " px) |\n|---|---|---|\n";
  for (const auto& t : timing) {
    char b[160];
    std::snprintf(b, sizeof b, "| %s | %.1f | %.2f |\n", t["method"].get<std::string>().c_str(),
                  t["fusion_512_ms"].get<double>(), t["control_ms_at_run_size"].get<double>());
    md << b;
  }
  md << "\nThe paper: fused image " << kPaperFusionMs << " ms, whole cycle " << kPaperCycleMs
     << " ms (14-core workstation). Here: " << o.threads << " threads.\n\n## Convergence domain (clean)\n\n"
     << "At " << sweep_size << " px (the sweeps run hundreds of servoing runs).\n\n";
  for (const std::string& fam : dom_families) {
    md << "| " << fam << ": method |";
    for (const auto& [tm, rd] : levels) md << " " << tm << " m / " << rd << "° |";
    md << "\n|---|";
    for (std::size_t k = 0; k < levels.size(); ++k) md << "---|";
    md << "\n";
    for (const auto& [m, v] : dom_rate[fam]) {
      md << "| " << m << " |";
      for (const double x : v) md << " " << static_cast<int>(std::lround(100 * x)) << "% |";
      md << "\n";
    }
    md << "\n";
  }
  md << per_level << " random initial poses per level (seed " << o.seed << "): the camera displaced by the level's "
     << "distance in a random direction (at least 0.45 m from the plane), aimed at the reference view's centre, "
     << "rolled about its optical axis by the level's angle (random sign) and tilted by min(angle / 4, 5°) about a "
     << "random axis; the last level is a rotation alone.\n\n## Noise sweep (vehicle, 0.4 m + " << rotations.front()
     << "°)\n\n"
     << noise_seeds << " runs per level with independent noise seeds (noise mean 0.05): success rate, and the mean "
     << "final error of the runs that converged.\n\n| method |";
  for (const double v : vars) md << " var " << v << " |";
  md << "\n|---|";
  for (std::size_t k = 0; k < vars.size(); ++k) md << "---|";
  md << "\n";
  for (const auto& [m, v] : noise_err) {
    md << "| " << m << " |";
    for (std::size_t k = 0; k < v.size(); ++k) {
      char b[48];
      const int pct = static_cast<int>(std::lround(100 * noise_rate[m][k]));
      if (std::isnan(v[k]))
        std::snprintf(b, sizeof b, " **0%%** |");
      else
        std::snprintf(b, sizeof b, " %d%%, %.2f mm |", pct, v[k]);
      md << b;
    }
    md << "\n";
  }
  const auto& vs = J["visp_scenario"];
  md << "\n## ViSP's example scenario\n\n| | iterations | final error |\n|---|---|---|\n";
  for (const std::string k : {"msvs_esm", "msvs_visp", "visp"}) {
    if (!vs.contains(k)) continue;
    char b[128];
    std::snprintf(b, sizeof b, "| %s | %d | %.3f mm, %.4f° |\n",
                  k == "visp"       ? "ViSP 3.5 (its own servo)"
                  : k == "msvs_esm" ? "msvs, esm law"
                                    : "msvs, ViSP's law",
                  vs[k]["iterations"].get<int>(), vs[k]["final_translation_error_mm"].get<double>(),
                  vs[k]["final_rotation_error_deg"].get<double>());
    md << b;
  }
  // Discussion from the counts: every sentence is chosen by the numbers of this run.
  md << "\n## Discussion\n\n";
  const int lb_noisy = conv_total[1][0], ps_noisy = conv_total[1][1], runs = runs_total[1][0];
  md << "- With the paper's noise, learned fusion converged in " << lb_noisy << " of " << runs << " runs, Pixel "
     << "Selection in " << ps_noisy << ", the band mean in " << conv_total[1][2] << ", PCA in " << conv_total[1][3]
     << ". ";
  if (lb_noisy > ps_noisy)
    md << "Against the paper's baseline learned fusion wins where noise matters: Pixel Selection picks, per pixel, "
          "the band with the strongest gradient, and with noise that is the noisiest band, so its image keeps (and "
          "its gradients amplify) the noise that the denoising encoder was trained to remove.";
  else if (lb_noisy == ps_noisy)
    md << "Against Pixel Selection it is a tie on convergence; compare final errors and oscillation above.";
  else
    md << "Here Pixel Selection did better than learned fusion; see the per-run table for where.";
  const int best_simple = std::max(conv_total[1][2], conv_total[1][3]);
  if (best_simple > lb_noisy)
    md << " The simple fusions did better than the encoder here (" << best_simple << " vs " << lb_noisy
       << "): with noise independent per band, the mean of 10 bands already divides its variance by 10, and "
          "the encoder's denoising buys no more than that on these scenes; its margin is over Pixel Selection only.";
  else if (best_simple == lb_noisy)
    md << " The band mean or PCA matched it (" << best_simple
       << "): averaging 10 bands with independent noise is itself a strong denoiser, so the encoder's win is over "
          "Pixel Selection, not over every fusion.";
  else
    md << " It also beat the band mean and PCA (" << conv_total[1][2] << ", " << conv_total[1][3] << ").";
  md << "\n";
  // Per family: where learned fusion converged and Pixel Selection did not, and the reverse.
  std::string lb_only, ps_only, none;
  for (const Row& a : repro) {
    if (a.method != "lb") continue;
    for (const Row& b : repro)
      if (b.method == "ps" && b.family == a.family && b.noise_var == a.noise_var &&
          std::abs(b.rot_deg - a.rot_deg) < 1e-9) {
        char tag[96];
        std::snprintf(tag, sizeof tag, " %s/%s/%.0f°", a.family.c_str(), a.noise_var > 0 ? "noisy" : "clean",
                      a.rot_deg);
        if (a.converged && !b.converged) lb_only += tag;
        if (!a.converged && b.converged) ps_only += tag;
        if (!a.converged && !b.converged) none += tag;
      }
  }
  md << "- Learned fusion converged and Pixel Selection did not:" << (lb_only.empty() ? " none" : lb_only)
     << ". The reverse:" << (ps_only.empty() ? " none" : ps_only)
     << ". Neither of the two:" << (none.empty() ? " none" : none) << ".\n";
  if (conv_total[0][1] < conv_total[0][0])
    md << "- The gap to Pixel Selection is not only noise: clean, it converged in " << conv_total[0][1] << " of "
       << runs_total[0][1] << " runs against learned fusion's " << conv_total[0][0]
       << ". Its one-band-per-pixel image switches band (and brightness) wherever the strongest gradient "
          "changes with the viewpoint, so the image does not move with the scene as the law assumes; from a "
          "large scale change (0.4 m at 0.8 m) most of its pixels switch.\n";
  md << "- Clean, converged runs: lb " << conv_total[0][0] << ", ps " << conv_total[0][1] << ", mean "
     << conv_total[0][2] << ", pca " << conv_total[0][3] << " of " << runs_total[0][0] << ". ";
  {
    double e[4] = {}, n[4] = {};
    for (const Row& r : repro)
      for (int mi = 0; mi < 4; ++mi)
        if (r.method == kMethods[mi] && r.converged) {
          e[mi] += r.t_mm;
          n[mi] += 1;
        }
    md << "Mean final error of the converged runs (clean and noisy):";
    for (int mi = 0; mi < 4; ++mi) {
      char b[64];
      if (n[mi] > 0)
        std::snprintf(b, sizeof b, " %s %.2f mm", kMethods[mi], e[mi] / n[mi]);
      else
        std::snprintf(b, sizeof b, " %s -", kMethods[mi]);
      md << b;
    }
    md << ". The encoder's image is smoother than a single band's, which widens the basin but flattens the "
          "minimum; it also costs the most time per frame (timing table).\n";
  }
  // Domain: does the success rate fall with the displacement?
  for (const std::string& fam : dom_families) {
    md << "- Convergence domain (" << fam
       << ", clean), success at the smallest and the largest displacement:" << first_last_rates(dom_rate[fam]) << ".\n";
  }
  if (dom_rate.count("forest") != 0 && !dom_rate["forest"]["lb"].empty() && !dom_rate["vehicle"]["lb"].empty()) {
    const double f0 = dom_rate["forest"]["lb"].front(), v0 = dom_rate["vehicle"]["lb"].front();
    md << "  Forest against vehicle at the smallest displacement, learned fusion: "
       << static_cast<int>(std::lround(100 * f0)) << "% vs " << static_cast<int>(std::lround(100 * v0)) << "%. "
       << (f0 + 1e-9 < v0 ? "Forest's basin is smaller. Its texture is mostly vertical trunks of similar width (nearly "
                            "invariant along y, repeating along x); plausibly its cost has neighbouring minima about "
                            "a trunk spacing apart, which the paper's 0.4 m (a 1.5x scale change) starts beyond. "
                          : "Forest's failures from the paper's disturbance are then its size, not a lost basin. ")
       << "\n";
  }
  {
    double worst = 1;
    for (const auto& [fam, rates] : dom_rate)
      if (rates.count("lb") != 0)
        for (const double v : rates.at("lb")) worst = std::min(worst, v);
    if (worst >= 0.95)
      md << "  Learned fusion succeeds in at least " << static_cast<int>(std::lround(100 * worst))
         << "% of the runs at every level: the global registration and the tracking phase carry the camera into "
            "the photometric law's basin from every start where the reference is in view.\n";
    else
      md << "  Learned fusion's worst level: " << static_cast<int>(std::lround(100 * worst))
         << "% (the per-run results in results.json say where the registration or the tracking lost the "
            "reference).\n";
  }
  // Noise: which method holds up as the variance grows?
  md << "- Noise sweep (vehicle, " << noise_seeds << " noise seeds per level), success at variance " << vars.front()
     << " and " << vars.back() << ":";
  {
    md << first_last_rates(noise_rate) << ".";
    if (noise_rate.count("lb") != 0 && noise_rate.count("ps") != 0) {
      double lb = 0, ps = 0;
      for (const double v : noise_rate["lb"]) lb += v;
      for (const double v : noise_rate["ps"]) ps += v;
      md << (lb > ps   ? " Over the sweep learned fusion succeeds more often than Pixel Selection"
             : lb < ps ? " Over the sweep Pixel Selection succeeds more often than learned fusion"
                       : " Over the sweep learned fusion and Pixel Selection succeed equally often")
         << " (" << static_cast<int>(std::lround(100 * lb / static_cast<double>(vars.size()))) << "% vs "
         << static_cast<int>(std::lround(100 * ps / static_cast<double>(vars.size()))) << "% of the runs).";
    }
    md << "\n";
  }
  {
    std::ofstream f(o.out + "/report.md");
    f << md.str();
  }
  std::printf("eval: wrote %s/results.json, %s/report.md and %zu figures in %.0f s\n", o.out.c_str(), o.out.c_str(),
              figures.size(), J["elapsed_s"].get<double>());
  return 0;
}

}  // namespace msvs::lab
