#include "eval.hpp"

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "eval_report.hpp"
#include "eval_results.hpp"
#include "fusion_factory.hpp"
#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/illumination.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sensor_model.hpp"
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

constexpr double kSuccessT = 0.01, kSuccessR = 1.0;  // m, deg (ground truth)
// The plane and its scene enlarged 3x around the same centre (2.4 m): from 0.4 m farther and rotated
// (and from the domain sweep's starts) a 0.8 m plane's edge enters the view, which would be another
// experiment (the reference view itself is the same).
constexpr double kPlaneExtent = 3;
// Total variation of an error curve over its range: 1 for a monotonic approach, more when it swings.
double oscillation(const std::vector<double>& e) {
  if (e.size() < 2) return 1;
  double tv = 0;
  for (std::size_t k = 1; k < e.size(); ++k) tv += std::abs(e[k] - e[k - 1]);
  const auto [mn, mx] = std::minmax_element(e.begin(), e.end());
  return *mx - *mn > 1e-12 ? tv / (*mx - *mn) : 1.0;
}

// One run of the evaluation: what differs between runs (the rest is the section's).
struct Case {
  std::string family, method;
  double noise_var = 0;
  std::optional<std::array<double, 6>> init;
  std::uint64_t seed = 1;
  std::string pipeline = "full";           // full | dvs | paper (eval_results.hpp)
  std::string keep_as;                     // kept for the convergence figures
  std::function<void(SimOptions&)> tweak;  // changes the run's options last (illumination)
};

struct Runner {
  EvalOptions o;
  int size = 128, max_iters = 300;
  std::mutex kept_m;
  std::map<std::string, SimResult> kept;  // runs whose curves are plotted

  Result<Row> run(const Case& c) {
    SimOptions s;
    s.scenario = "default";
    s.scene = c.family;
    s.fusion = c.method;
    s.noise_mean = c.noise_var > 0 ? kPaperNoiseMean : 0;
    s.noise_var = c.noise_var;
    s.seed = c.seed;
    s.init = c.init;
    s.max_iters = max_iters;
    s.width = s.height = size;
    s.threads = o.threads;
    s.plane_extent = kPlaneExtent;
    s.tol_mm = kSuccessT * 1000;
    s.tol_deg = kSuccessR;
    if (c.pipeline != "full") s.phases = "dvs";
    if (c.pipeline == "paper") s.law = "paper";
    if (c.tweak) c.tweak(s);
    auto r = run_sim(s);
    if (!r) return r.error();
    const SimResult& res = r.value();
    Row row;
    row.family = c.family;
    row.method = c.method;
    row.pipeline = c.pipeline;
    row.seed = c.seed;
    row.noise_var = c.noise_var;
    if (c.init) {
      const std::array<double, 6>& x0 = *c.init;
      row.rot_deg = std::sqrt(x0[3] * x0[3] + x0[4] * x0[4] + x0[5] * x0[5]);
      row.t_m = std::sqrt(x0[0] * x0[0] + x0[1] * x0[1] + x0[2] * x0[2]);
    } else if (!res.history.empty()) {  // the scenario's start (index 0: before the first command)
      row.rot_deg = res.history.front().rotation_error_deg;
      row.t_m = res.history.front().translation_error_m;
    }
    // The one definition (drivers/sim_outcome.hpp): the run's own stop rule fired and the truth
    // ended within 1 cm and 1 degree.
    row.converged = res.converged;
    row.truth_within = res.outcome.truth_within_tolerance;
    row.iterations = res.iterations;
    row.settle = res.outcome.settle_iteration.value_or(-1);
    for (int k = 0; k < 3; ++k) row.phase_iters[k] = res.phase_iterations[k];
    row.t_mm = res.final_translation_error_m * 1000;
    row.r_deg = res.final_rotation_error_deg;
    row.rmse = res.final_photometric_rmse;
    row.jitter_t_mm = res.outcome.jitter_t_m * 1000;
    row.jitter_r_deg = res.outcome.jitter_r_deg;
    std::vector<double> te, re;
    for (const auto& h : res.history) {
      te.push_back(h.translation_error_m);
      re.push_back(h.rotation_error_deg);
    }
    row.oscillation = std::max(oscillation(te), oscillation(re));
    row.fusion_ms = res.fusion_ms_mean;
    row.control_ms = res.control_ms_mean;
    row.stop = res.stop_reason;
    row.stop_rule = to_string(res.stop_kind);
    if (!c.keep_as.empty()) {
      std::lock_guard<std::mutex> l(kept_m);
      kept[c.keep_as] = res;
    }
    if (!o.quiet) {
      std::printf(
          "eval: %-7s %-4s %-5s noise %.3f seed %llu t %.2f m rot %5.1f deg: %s in %d it (%s), %.2f mm %.3f deg\n",
          c.family.c_str(), c.method.c_str(), c.pipeline.c_str(), c.noise_var, static_cast<unsigned long long>(c.seed),
          row.t_m, row.rot_deg, row.converged ? "converged" : "NOT converged", row.iterations, row.stop_rule.c_str(),
          row.t_mm, row.r_deg);
      std::fflush(stdout);
    }
    return row;
  }

  // The cases' runs, `o.jobs` at a time (each run owns its camera, noise generator and fusion, so
  // the results do not depend on the order); the rows in the cases' order.
  Result<std::vector<Row>> run_all(const std::vector<Case>& cases) {
    std::vector<std::optional<Result<Row>>> rows(cases.size());
    std::atomic<std::size_t> next{0};
    auto work = [&] {
      for (std::size_t k = next++; k < cases.size(); k = next++) rows[k] = run(cases[k]);
    };
    {
      std::vector<std::jthread> workers;
      for (int w = 1; w < std::max(1, o.jobs); ++w) workers.emplace_back(work);
      work();
    }
    std::vector<Row> out;
    for (auto& r : rows) {
      if (!r->ok()) return r->error();
      out.push_back(std::move(r->value()));
    }
    return out;
  }
};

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

// What the evaluation runs: its sizes and sweep levels, from the options.
struct Plan {
  int size = 0, sweep_size = 0, max_iters = 0;
  std::vector<double> rotations;                  // reproduction: 0.4 m + each rotation (deg)
  std::vector<std::string> pipelines;             // reproduction: full, dvs, paper (eval_results.hpp)
  int repro_seeds = 0;                            // reproduction: noise seeds per noisy cell
  std::vector<std::pair<double, double>> levels;  // domain: (m, deg)
  int per_level = 0;
  std::vector<std::string> dom_methods, dom_families;
  std::vector<double> vars;  // noise sweep variances
  int noise_seeds = 0;
  // Illumination: indices into kLights; noise models (clean, paper, sensor); compensations.
  std::vector<int> lights;
  std::vector<std::string> il_noises, il_photometric, il_methods, il_families;
};

Plan make_plan(const EvalOptions& o) {
  Plan p;
  p.size = o.size > 0 ? o.size : (o.quick ? 128 : 512);
  p.sweep_size = o.sweep_size > 0 ? o.sweep_size : 128;
  p.max_iters = o.quick ? 300 : 800;
  p.rotations = o.quick ? std::vector<double>{15} : std::vector<double>{15, 45, 90, 150};
  p.pipelines = o.quick ? std::vector<std::string>{"full", "dvs"} : std::vector<std::string>{"full", "dvs", "paper"};
  p.repro_seeds = o.quick ? 2 : 5;
  p.levels = o.quick ? std::vector<std::pair<double, double>>{{0.05, 5}, {0.2, 20}}
                     : std::vector<std::pair<double, double>>{{0.05, 5}, {0.1, 10}, {0.2, 20}, {0.3, 30},
                                                              {0.4, 40}, {0.6, 90}, {0.0, 180}};
  p.per_level = o.quick ? 2 : 10;
  p.dom_methods = o.quick ? std::vector<std::string>{"lb", "ps"} : std::vector<std::string>{"lb", "ps", "mean", "pca"};
  p.dom_families = o.quick ? std::vector<std::string>{"vehicle"} : std::vector<std::string>{"vehicle", "forest"};
  p.vars = o.quick ? std::vector<double>{0.005, 0.04} : std::vector<double>{0.005, 0.01, 0.02, 0.04, 0.08};
  p.noise_seeds = o.quick ? 2 : 5;
  p.lights = o.quick ? std::vector<int>{0} : std::vector<int>{0, 1, 2, 3, 4};
  p.il_noises = !o.illum_noises.empty() ? o.illum_noises
                : o.quick               ? std::vector<std::string>{"paper"}
                                        : std::vector<std::string>{"clean", "paper", "sensor"};
  p.il_photometric = o.quick ? std::vector<std::string>{"none", "normalised"}
                             : std::vector<std::string>{"none", "normalised", "local"};
  p.il_methods = o.quick ? std::vector<std::string>{"lb", "ps"} : std::vector<std::string>{"lb", "ps", "mean", "pca"};
  p.il_families =
      o.quick ? std::vector<std::string>{"vehicle"} : std::vector<std::string>{"vehicle", "forest", "rocks", "field"};
  return p;
}

std::string joined(const std::vector<std::string>& v) {
  std::string out;
  for (const std::string& x : v) out += (out.empty() ? "" : ",") + x;
  return out;
}

nlohmann::json setup_json(const EvalOptions& o, const Plan& p) {
  const std::string command =
      std::string("msvs-lab eval") + (o.quick ? " --quick" : "") +
      (o.size > 0 ? " --size " + std::to_string(o.size) : std::string()) +
      (o.sweep_size > 0 ? " --sweep-size " + std::to_string(o.sweep_size) : std::string()) +
      (o.sections.empty() ? std::string() : " --sections " + joined(o.sections)) +
      (o.illum_noises.empty() ? std::string() : " --illum-noises " + joined(o.illum_noises)) +
      (o.jobs > 1 ? " --jobs " + std::to_string(o.jobs) : std::string()) +
      (o.threads != EvalOptions{}.threads ? " --threads " + std::to_string(o.threads) : std::string()) + " --out " +
      o.out;
  nlohmann::json levels = nlohmann::json::array();
  for (const auto& [tm, rd] : p.levels) levels.push_back({tm, rd});
  nlohmann::json lights = nlohmann::json::array();
  for (const int k : p.lights) lights.push_back({{"name", kLights[k].name}, {"spec", kLights[k].spec}});
  return {{"quick", o.quick},
          {"command", command},
          {"sections",
           o.sections.empty() ? std::vector<std::string>(std::begin(kSections), std::end(kSections)) : o.sections},
          {"seed", o.seed},
          {"threads", o.threads},
          {"image_size", p.size},
          {"sweep_image_size", p.sweep_size},
          {"max_iterations", p.max_iters},
          {"plane_extent", kPlaneExtent},
          {"noise", {{"mean", kPaperNoiseMean}, {"variance", kPaperNoiseVar}}},
          {"tolerance", {{"translation_m", kSuccessT}, {"rotation_deg", kSuccessR}}},
          {"pipelines", p.pipelines},
          {"reproduction_seeds", p.repro_seeds},
          {"disturbance", "0.4 m along the optical axis (away from the plane) + rotation about it"},
          {"law", "esm (L from the mean of current and desired gradients, LM); paper: per-DoF gains 0.1 / 0.05"},
          {"rotations_deg", p.rotations},
          {"domain_levels", levels},
          {"domain_poses_per_level", p.per_level},
          {"domain_families", p.dom_families},
          {"domain_methods", p.dom_methods},
          {"noise_variances", p.vars},
          {"noise_seeds", p.noise_seeds},
          {"illumination",
           {{"reference", kIllumReference},
            {"max_iterations", std::max(p.max_iters, 500)},
            {"lights", lights},
            {"noises", p.il_noises},
            {"sensor", to_string(parse_sensor(kSensorSpec).value())},
            {"photometric", p.il_photometric},
            {"methods", p.il_methods},
            {"families", p.il_families}}}};
}

// A noisy cell's k-th seed (the reference's noise and the run's are drawn from it).
std::uint64_t noise_seed(std::uint64_t base, int k) { return base + 1000 * static_cast<std::uint64_t>(k); }

// 1. Reproduce: rotations x families x pipelines x methods, clean once and noisy with each seed;
// the full pipeline's first noisy seed at the first rotation is kept for the convergence figures.
// A pure-law pipeline runs its noisy seeds only where its clean run succeeded (where the law alone
// can converge from that start at all); the report says which cells were left out.
Status run_reproduction(Runner& R, const Plan& p, nlohmann::json& J) {
  R.size = p.size;
  std::vector<Case> clean, noisy;
  for (const double rot : p.rotations)
    for (const char* fam : kFamilies)
      for (const std::string& pipe : p.pipelines)
        for (const char* m : kMethods)
          clean.push_back({fam, m, 0.0, std::array<double, 6>{0, 0, -0.4, 0, 0, rot}, R.o.seed, pipe, "", {}});
  auto first = R.run_all(clean);
  if (!first) return first.error();
  std::vector<std::size_t> owner;  // the clean case each noisy case belongs to
  for (std::size_t c = 0; c < clean.size(); ++c) {
    const Case& k = clean[c];
    if (k.pipeline != "full" && !first.value()[c].converged) continue;
    for (int s = 0; s < p.repro_seeds; ++s) {
      const bool keep = k.init->at(5) == p.rotations.front() && k.pipeline == "full" && s == 0;
      noisy.push_back({k.family,
                       k.method,
                       kPaperNoiseVar,
                       k.init,
                       noise_seed(R.o.seed, s),
                       k.pipeline,
                       keep ? k.family + "/" + k.method : "",
                       {}});
      owner.push_back(c);
    }
  }
  auto second = R.run_all(noisy);
  if (!second) return second.error();
  // In the plan's order: each clean run followed by its noisy seeds.
  J["reproduce"] = nlohmann::json::array();
  std::size_t n = 0;
  for (std::size_t c = 0; c < clean.size(); ++c) {
    J["reproduce"].push_back(to_json(first.value()[c]));
    for (; n < noisy.size() && owner[n] == c; ++n) J["reproduce"].push_back(to_json(second.value()[n]));
  }
  return ok_status();
}

// Figures: fused images (the paper's Fig. 7/10), convergence with noise (Fig. 9/12).
Status reproduction_figures(const Runner& R, const Plan& p, std::vector<std::string>& figures) {
  for (const char* fam : kFamilies) {
    const std::string fp = std::string("fused_") + fam + ".png";
    if (auto st = fused_figure(fam, R.o.quick ? 256 : 512, R.o.out + "/" + fp, R.o.seed); !st) return st;
    figures.push_back(fp);
    Panel t{"translation error (mm, log)", {}, true}, rr{"rotation error (deg, log)", {}, true},
        ph{"photometric RMSE (fused-image intensity, log)", {}, true};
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
                  p.rotations.front());
    if (auto st = plot_panels(R.o.out + "/" + cp, {t, rr, ph}, title); !st) return st;
    figures.push_back(cp);
  }
  return ok_status();
}

// Timing (the paper's Table I): one fused image of each method at 512 x 512, median of 5, and the
// law's mean time in the reproduction runs.
Status run_timing(const EvalOptions& o, nlohmann::json& J) {
  auto cube = generate_scene({"vehicle", 1, 512});
  if (!cube) return cube.error();
  ThreadPool pool(o.threads);
  J["timing"] = nlohmann::json::array();
  for (const char* m : kMethods) {
    auto f = compose_fusion(m, "", "auto");
    if (!f) return f.error();
    f.value()->set_parallel(&pool);
    if (auto st = f.value()->fit_reference(cube.value(), nullptr); !st) return st;
    Image out;
    std::vector<double> ms;
    for (int k = 0; k < 6; ++k) {
      const auto t0 = Clock::now();
      if (auto st = f.value()->fuse(cube.value(), out); !st) return st;
      if (k > 0) ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    std::sort(ms.begin(), ms.end());
    double control = 0;
    int n = 0;
    for (const auto& r : J["reproduce"])
      if (r["method"] == m) {
        control += r["control_ms_mean"].get<double>();
        ++n;
      }
    J["timing"].push_back({{"method", m},
                           {"fusion_512_ms", ms[ms.size() / 2]},
                           {"control_ms_at_run_size", n ? control / n : 0.0},
                           {"threads", o.threads}});
  }
  return ok_status();
}

// x tick labels of the domain sweep: "5 cm / 5°".
std::vector<std::string> level_labels(const Plan& p) {
  std::vector<std::string> out;
  for (const auto& [tm, rd] : p.levels)
    out.push_back(std::to_string(static_cast<int>(std::lround(tm * 100))) + " cm/" +
                  std::to_string(static_cast<int>(rd)) + " deg");
  return out;
}

// 2. Convergence domain: random poses per displacement size (seeded). The sweeps run hundreds of
// servoing runs, so at their own (smaller) image size.
Status run_domain(Runner& R, const Plan& p, nlohmann::json& J, std::vector<std::string>& figures) {
  R.size = p.sweep_size;
  GaussianRng g(R.o.seed * 7919 + 11);
  std::vector<std::array<double, 6>> poses;
  for (const auto& [tm, rd] : p.levels)
    for (int k = 0; k < p.per_level; ++k) poses.push_back(domain_start(g, tm, rd));
  std::vector<Case> cases;
  for (const std::string& fam : p.dom_families)
    for (const std::string& m : p.dom_methods)
      for (const auto& pose : poses) cases.push_back({fam, m, 0.0, pose, R.o.seed, "full", "", {}});
  auto rows = R.run_all(cases);
  if (!rows) return rows.error();
  J["domain"] = nlohmann::json::array();
  std::map<std::string, std::map<std::string, std::vector<double>>> rate;  // family -> method -> per level
  std::size_t ri = 0;
  for (const std::string& fam : p.dom_families)
    for (const std::string& m : p.dom_methods)
      for (const auto& [tm, rd] : p.levels) {
        int ok = 0;
        double it_sum = 0;
        for (int k = 0; k < p.per_level; ++k, ++ri) {
          const Row& r = rows.value()[ri];
          ok += r.converged ? 1 : 0;
          it_sum += r.converged ? r.iterations : 0;
        }
        const double success = static_cast<double>(ok) / p.per_level;
        rate[fam][m].push_back(success);
        J["domain"].push_back({{"family", fam},
                               {"method", m},
                               {"translation_m", tm},
                               {"rotation_deg", rd},
                               {"poses", p.per_level},
                               {"successes", ok},
                               {"success_rate", success},
                               {"mean_iterations_converged", ok ? it_sum / ok : 0.0}});
      }
  std::vector<Panel> panels;
  for (const std::string& fam : p.dom_families) {
    Panel pn{"success rate (fraction of starts, clean, " + fam + ")", {}, false, 0.0, 1.0};
    for (const auto& [m, v] : rate[fam]) pn.series.push_back({m, v});
    pn.x_ticks = level_labels(p);
    panels.push_back(pn);
  }
  if (auto st = plot_panels(R.o.out + "/domain.png", panels,
                            "convergence domain: " + std::to_string(p.per_level) + " random starts per level",
                            "displacement level (translation / rotation)");
      !st)
    return st;
  figures.push_back("domain.png");
  return ok_status();
}

// 3. Noise sweep (vehicle, the reproduction's disturbance): per level, runs with independent noise
// seeds; success rate and the median final error of the runs that converged.
Status run_noise_sweep(Runner& R, const Plan& p, nlohmann::json& J, std::vector<std::string>& figures) {
  std::vector<Case> cases;
  for (const std::string& m : p.dom_methods)
    for (const double v : p.vars)
      for (int k = 0; k < p.noise_seeds; ++k)
        cases.push_back({"vehicle",
                         m,
                         v,
                         std::array<double, 6>{0, 0, -0.4, 0, 0, p.rotations.front()},
                         noise_seed(R.o.seed, k),
                         "full",
                         "",
                         {}});
  auto rows = R.run_all(cases);
  if (!rows) return rows.error();
  J["noise_sweep"] = nlohmann::json::array();
  std::map<std::string, std::vector<double>> err, rate;
  std::size_t ri = 0;
  for (const std::string& m : p.dom_methods)
    for (std::size_t vi = 0; vi < p.vars.size(); ++vi) {
      int ok = 0;
      std::vector<double> e;
      for (int k = 0; k < p.noise_seeds; ++k, ++ri) {
        const Row& r = rows.value()[ri];
        J["noise_sweep"].push_back(to_json(r));
        if (r.converged) {
          ++ok;
          e.push_back(r.t_mm);
        }
      }
      std::sort(e.begin(), e.end());
      rate[m].push_back(static_cast<double>(ok) / p.noise_seeds);
      err[m].push_back(e.empty() ? std::nan("") : e[e.size() / 2]);
    }
  Panel pr{"success rate (fraction of runs, vehicle, 0.4 m + " + std::to_string(static_cast<int>(p.rotations.front())) +
               " deg)",
           {},
           false,
           0.0,
           1.0};
  Panel pe{"median final error of the converged runs (mm, log)", {}, true};
  for (const auto& [m, v] : rate) pr.series.push_back({m, v});
  for (const auto& [m, v] : err) pe.series.push_back({m, v});
  for (const double v : p.vars) {
    char b[24];
    std::snprintf(b, sizeof b, "%g", v);
    pr.x_ticks.emplace_back(b);
  }
  pe.x_ticks = pr.x_ticks;
  if (auto st = plot_panels(R.o.out + "/noise.png", {pr, pe},
                            "noise sweep (mean 0.05), " + std::to_string(p.noise_seeds) + " noise seeds per level",
                            "noise variance");
      !st)
    return st;
  figures.push_back("noise.png");
  return ok_status();
}

// 4. The ViSP scenario from ViSP's own start and the large-displacement starts: ViSP 3.5's own servo
// (vpImageSimulator, its LM law), msvs with ViSP's law alone, msvs' law alone, and msvs' full
// pipeline, each judged by the one definition at 1 cm / 1 degree.
constexpr const char* kVispStarts[] = {"",
                                       "0 0 -0.4 0 0 -150",
                                       "0 0 -0.3 0 0 -40",
                                       "0 0 -0.4 0 0 90",
                                       "0 0 0.4 0 0 150",
                                       "0.1732 0.1456 -0.1281 10 -6 -20"};

std::optional<std::array<double, 6>> parse_six(const std::string& text) {
  if (text.empty()) return std::nullopt;
  std::array<double, 6> a{};
  std::istringstream is(text);
  for (double& x : a) is >> x;
  return a;
}

Status run_visp_scenario(const EvalOptions& o, nlohmann::json& J) {
  J["visp_scenario"] = nlohmann::json::array();
#ifdef MSVS_HAVE_VISP
  auto tex = read_cube("/usr/share/visp-images-data/ViSP-images/Klimt/Klimt.pgm");
  if (!tex) return tex.error();
  std::vector<unsigned char> px(tex->plane_size());
  for (std::size_t i = 0; i < px.size(); ++i)
    px[i] = static_cast<unsigned char>(std::lround(std::clamp(tex->band(0)[i], 0.0F, 1.0F) * 255.0F));
#endif
  for (const char* start : kVispStarts) {
    nlohmann::json pose = {{"init", start}};
    struct Variant {
      const char* key;
      const char* law;
      const char* phases;
    };
    for (const Variant v : {Variant{"msvs_visp_law", "visp", "dvs"}, Variant{"msvs_law", "esm", "dvs"},
                            Variant{"msvs_pipeline", "esm", "auto"}}) {
      SimOptions s;
      s.scenario = "visp";
      s.fusion = "ps";
      s.threads = o.threads;
      s.law = v.law;
      s.phases = v.phases;
      s.init = parse_six(start);
      s.tol_mm = kSuccessT * 1000;
      s.tol_deg = kSuccessR;
      auto r = run_sim(s);
      if (!r) return r.error();
      std::string cmd = std::string("msvs sim --scenario visp") +
                        (*start ? std::string(" --init \"") + start + "\"" : "") +
                        (std::string(v.law) == "visp" ? " --law visp" : "") +
                        (std::string(v.phases) == "dvs" && std::string(v.law) != "visp" ? " --phases dvs" : "");
      pose[v.key] = {{"command", cmd},
                     {"converged", r->converged},
                     {"stop_rule", to_string(r->stop_kind)},
                     {"iterations", r->iterations},
                     {"final_translation_error_mm", r->final_translation_error_m * 1000},
                     {"final_rotation_error_deg", r->final_rotation_error_deg}};
    }
#ifdef MSVS_HAVE_VISP
    bench::CdMc c;
    const auto a = parse_six(start);
    if (a) c = {(*a)[0], (*a)[1], (*a)[2], (*a)[3], (*a)[4], (*a)[5]};
    const bench::VispServoResult vr =
        bench::visp_run_servo(px.data(), tex->width(), tex->height(), a ? &c : nullptr, 1500);
    const bool within = vr.t_mm <= kSuccessT * 1000 && vr.r_deg <= kSuccessR;
    pose["visp"] = {{"command", std::string("msvs-bench dvs --servo-only") +
                                    (*start ? std::string(" --init \"") + start + "\"" : "")},
                    {"converged", vr.stopped && within},
                    {"stop_rule", vr.stopped ? "photometric floor" : "iteration cap"},
                    {"iterations", vr.iterations},
                    {"final_translation_error_mm", vr.t_mm},
                    {"final_rotation_error_deg", vr.r_deg}};
#endif
    J["visp_scenario"].push_back(pose);
  }
  return ok_status();
}

// 5. Illumination: the reference under 6500 K, the run under another light, from the default
// scenario's start (and its plane: the shadow covers 30 % of it, most of the view), each fusion with
// each photometric compensation, clean, under the paper's noise and under the photon-counting sensor.
Status run_illumination(Runner& R, const Plan& p, nlohmann::json& J) {
  R.size = p.sweep_size;
  struct Tag {
    int light;
    std::string noise, comp;
  };
  std::vector<Case> cases;
  std::vector<Tag> tags;
  for (const int li : p.lights)
    for (const std::string& noise : p.il_noises)
      for (const std::string& fam : p.il_families)
        for (const std::string& m : p.il_methods)
          for (const std::string& comp : p.il_photometric) {
            auto tweak = [&p, li, noise, comp](SimOptions& s) {
              s.plane_extent = 1;
              s.max_iters = std::max(p.max_iters, 500);  // the local field converges slowly under the shadow
              s.illum_ref = kIllumReference;
              s.illum = kLights[li].spec;
              s.photometric = comp;
              if (noise == "sensor") s.sensor = kSensorSpec;
            };
            cases.push_back(
                {fam, m, noise == "paper" ? kPaperNoiseVar : 0.0, std::nullopt, R.o.seed, "full", "", tweak});
            tags.push_back({li, noise, comp});
          }
  auto rows = R.run_all(cases);
  if (!rows) return rows.error();
  J["illumination"] = nlohmann::json::array();
  for (std::size_t k = 0; k < cases.size(); ++k) {
    nlohmann::json j = to_json(rows.value()[k]);
    j["light"] = kLights[tags[k].light].name;
    j["noise"] = tags[k].noise;
    j["photometric"] = tags[k].comp;
    J["illumination"].push_back(j);
  }
  return ok_status();
}

// The figure: one scene (a face-on cube) under the reference light and each run light, in natural
// colour, and each method's fused image (fitted on the reference, as at run time). Every tile of a
// column shares the reference's display range, so a change of level shows.
Status illumination_figure(const Plan& p, int size, const std::string& path, std::uint64_t seed) {
  auto scene = generate_scene({"vehicle", 1, size});
  if (!scene) return scene.error();
  std::vector<std::pair<std::string, std::string>> rows{{"reference 6500 K", kIllumReference}};
  for (const int k : p.lights) rows.emplace_back(kLights[k].name, kLights[k].spec);
  const int tile = 160, pad = 20, label = 130;
  const auto& methods = p.il_methods;
  cv::Mat fig(pad + static_cast<int>(rows.size()) * (tile + pad),
              label + (1 + static_cast<int>(methods.size())) * (tile + pad), CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(fig, "vehicle under each light: colour (clean) | fused by each method (paper's noise)", {pad, 14},
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  std::vector<Cube> lit, seen;  // clean (the colour column), with the paper's noise (fused)
  for (const auto& [name, spec] : rows) {
    Cube c = scene.value();
    illuminate(c, parse_illumination(spec).value());
    lit.push_back(c);
    GaussianRng rng(seed);
    add_noise(c, kPaperNoiseMean, kPaperNoiseVar, rng);
    seen.push_back(std::move(c));
  }
  // Natural colour from the 620 / 520 / 470 nm bands, one gain for every row.
  const int rgb[3] = {4, 2, 1};
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const int y0 = pad + static_cast<int>(r) * (tile + pad);
    cv::putText(fig, rows[r].first, {6, y0 + tile / 2}, cv::FONT_HERSHEY_SIMPLEX, 0.42, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    cv::Mat col(size, size, CV_8UC3);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x)
        for (int k = 0; k < 3; ++k)
          col.at<cv::Vec3b>(y, x)[2 - k] = static_cast<unsigned char>(
              std::clamp(lit[r].band(rgb[k])[static_cast<std::size_t>(y * size + x)] * 1.2F * 255.0F, 0.0F, 255.0F));
    cv::Mat t;
    cv::resize(col, t, {tile, tile}, 0, 0, cv::INTER_AREA);
    t.copyTo(fig(cv::Rect(label, y0, tile, tile)));
  }
  for (std::size_t m = 0; m < methods.size(); ++m) {
    auto f = compose_fusion(methods[m], "", "auto");
    if (!f) return f.error();
    if (auto st = f.value()->fit_reference(seen.front(), nullptr); !st) return st;
    float lo = 0, hi = 1;
    const int x0 = label + static_cast<int>(m + 1) * (tile + pad);
    cv::putText(fig, methods[m], {x0 + tile / 2 - 10, pad + static_cast<int>(rows.size()) * (tile + pad) - 4},
                cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    for (std::size_t r = 0; r < rows.size(); ++r) {
      Image im;
      if (auto st = f.value()->fuse(seen[r], im); !st) return st;
      if (r == 0) {  // the reference's 1st..99th percentile sets the column's range
        std::vector<float> v(im.data(), im.data() + im.size());
        std::sort(v.begin(), v.end());
        lo = v[v.size() / 100];
        hi = v[v.size() * 99 / 100];
      }
      cv::Mat g(size, size, CV_8UC1);
      for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x)
          g.at<unsigned char>(y, x) =
              static_cast<unsigned char>(std::clamp((im(y, x) - lo) / std::max(hi - lo, 1e-6F) * 255.0F, 0.0F, 255.0F));
      cv::Mat t, t3;
      cv::resize(g, t, {tile, tile}, 0, 0, cv::INTER_AREA);
      cv::cvtColor(t, t3, cv::COLOR_GRAY2BGR);
      t3.copyTo(fig(cv::Rect(x0, pad + static_cast<int>(r) * (tile + pad), tile, tile)));
    }
  }
  if (!cv::imwrite(path, fig)) return bad_input(path + ": cannot write PNG");
  return ok_status();
}

Status run_all(Runner& R, const Plan& p, nlohmann::json& J) {
  std::vector<std::string> figures;
  auto wanted = [&](const char* name) {
    return R.o.sections.empty() || std::find(R.o.sections.begin(), R.o.sections.end(), name) != R.o.sections.end();
  };
  if (wanted("reproduction")) {
    if (auto st = run_reproduction(R, p, J); !st) return st;
    if (auto st = reproduction_figures(R, p, figures); !st) return st;
  }
  if (wanted("timing"))
    if (auto st = run_timing(R.o, J); !st) return st;
  if (wanted("domain"))
    if (auto st = run_domain(R, p, J, figures); !st) return st;
  if (wanted("noise"))
    if (auto st = run_noise_sweep(R, p, J, figures); !st) return st;
  if (wanted("visp"))
    if (auto st = run_visp_scenario(R.o, J); !st) return st;
  if (wanted("illumination")) {
    if (auto st = run_illumination(R, p, J); !st) return st;
    if (auto st = illumination_figure(p, R.o.quick ? 128 : 256, R.o.out + "/illumination.png", R.o.seed); !st)
      return st;
    figures.push_back("illumination.png");
  }
  J["figures"] = figures;
  return ok_status();
}

Status write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  return f ? ok_status() : bad_input(path + ": cannot write");
}

}  // namespace

std::string check_options(const EvalOptions& o) {
  for (const std::string& s : o.sections)
    if (std::find_if(std::begin(kSections), std::end(kSections), [&](const char* k) { return s == k; }) ==
        std::end(kSections))
      return "unknown section '" + s + "' (reproduction, timing, domain, noise, visp, illumination)";
  for (const std::string& n : o.illum_noises)
    if (n != "clean" && n != "paper" && n != "sensor")
      return "unknown illumination noise model '" + n + "' (clean, paper, sensor)";
  if (o.jobs < 1) return "--jobs " + std::to_string(o.jobs) + ": at least 1";
  return {};
}

int run_eval(const EvalOptions& o) {
  if (const std::string why = check_options(o); !why.empty()) {
    std::fprintf(stderr, "msvs-lab eval: %s\n", why.c_str());
    return 2;
  }
  const auto t_start = Clock::now();
  std::filesystem::create_directories(o.out);
  const Plan p = make_plan(o);
  Runner R;
  R.o = o;
  R.max_iters = p.max_iters;
  nlohmann::json J;
  J["setup"] = setup_json(o, p);
  auto fail = [](const Error& e) {
    std::fprintf(stderr, "msvs-lab eval: %s\n", e.message.c_str());
    return exit_code(e);
  };
  if (auto st = run_all(R, p, J); !st) return fail(st.error());
  J["elapsed_s"] = std::chrono::duration<double>(Clock::now() - t_start).count();
  if (auto st = write_text(o.out + "/results.json", J.dump(2) + "\n"); !st) return fail(st.error());
  // The report is generated from the results alone (msvs-lab report DIR regenerates it).
  auto md = format_report(J);
  if (!md) return fail(md.error());
  if (auto st = write_text(o.out + "/report.md", md.value()); !st) return fail(st.error());
  std::printf("eval: wrote %s/results.json, %s/report.md and %zu figures in %.0f s\n", o.out.c_str(), o.out.c_str(),
              J["figures"].size(), J["elapsed_s"].get<double>());
  return 0;
}

}  // namespace msvs::lab
