#include "commands.hpp"
#include "run.hpp"

#include "encoder_bench.hpp"
#include "msvs/fusion/fixed_encoder.hpp"

#include <time.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <numbers>
#include <sstream>

#include "fusion_factory.hpp"
#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/illumination.hpp"
#include "msvs/drivers/image_io.hpp"
#include "msvs/drivers/mcap.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs_version.hpp"
#include "servo_loop.hpp"
#include "sim_runner.hpp"
#include "telemetry.hpp"

namespace msvs {
namespace {

using nlohmann::json;

int fail(const Error& e) {
  std::cerr << "msvs: error: " << e.message << "\n";
  return exit_code(e);
}

std::string build_string() {
  std::string s = std::string("msvs ") + MSVS_VERSION + " (" + MSVS_GIT_REV + ") arch=" + MSVS_ARCH;
#ifdef MSVS_STATIC_BUILD
  s += " static=yes";
#else
  s += " static=no";
#endif
#if defined(__AVX512F__)
  s += " simd=avx512";
#elif defined(__AVX2__)
  s += " simd=avx2";
#elif defined(__aarch64__)
  s += " simd=neon";
#elif defined(__SSE2__)
  s += " simd=sse2";
#else
  s += " simd=scalar";
#endif
  s += std::string(" kernels=") + to_string(best_simd_level());  // chosen at run time on this CPU
  return s;
}

struct BandStats {
  double min, mean, max;
};
BandStats band_stats(const Cube& c, int b) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  double sum = 0;
  for (const float v : c.band(b)) {
    lo = std::min(lo, static_cast<double>(v));
    hi = std::max(hi, static_cast<double>(v));
    sum += static_cast<double>(v);
  }
  return {lo, sum / static_cast<double>(c.plane_size()), hi};
}

json nan_to_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

int cmd_info(const std::string& file, bool as_json) {
  auto cube = read_cube(file);
  if (!cube) return fail(cube.error());
  const Cube& c = cube.value();
  if (as_json) {
    json j;
    j["file"] = file;
    j["bands"] = c.bands();
    j["width"] = c.width();
    j["height"] = c.height();
    j["sample_type"] = to_string(c.sample_type);
    j["band_stats"] = json::array();
    for (int b = 0; b < c.bands(); ++b) {
      const auto s = band_stats(c, b);
      const auto& bi = c.band_info()[static_cast<std::size_t>(b)];
      j["band_stats"].push_back({{"band", b},
                                 {"wavelength_nm", nan_to_null(bi.wavelength_nm)},
                                 {"fwhm_nm", nan_to_null(bi.fwhm_nm)},
                                 {"min", s.min},
                                 {"mean", s.mean},
                                 {"max", s.max}});
    }
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("%s: %d bands, %d x %d (width x height), %s\n", file.c_str(), c.bands(), c.width(), c.height(),
              to_string(c.sample_type));
  std::printf("%5s %10s %8s %10s %10s %10s\n", "band", "centre_nm", "fwhm_nm", "min", "mean", "max");
  for (int b = 0; b < c.bands(); ++b) {
    const auto s = band_stats(c, b);
    const auto& bi = c.band_info()[static_cast<std::size_t>(b)];
    std::printf("%5d %10.1f %8.1f %10.6f %10.6f %10.6f\n", b, bi.wavelength_nm, bi.fwhm_nm, s.min, s.mean, s.max);
  }
  return 0;
}

struct SceneOpts {
  std::string name = "vehicle";
  std::uint64_t seed = 1;
  int size = 512;
  std::string out;
  std::string preview;
  std::string preview_mode = "natural";
  std::string illum;
};

int cmd_scene(const SceneOpts& o) {
  auto cube = generate_scene({o.name, o.seed, o.size});
  if (!cube) return fail(cube.error());
  if (!o.illum.empty()) {  // the cube seen face-on under a light (a 1 m wide target)
    auto il = parse_illumination(o.illum);
    if (!il) return fail(Error{il.error().kind, "scene: --illum: " + il.error().message});
    illuminate(cube.value(), il.value());
    float* d = cube.value().data();
    for (std::size_t i = 0; i < cube.value().size(); ++i) d[i] = std::clamp(d[i], 0.0F, 1.0F);
  }
  if (!o.out.empty()) {
    if (auto st = write_cube(o.out, cube.value()); !st) return fail(st.error());
    std::printf("wrote %s: scene %s seed %llu, %d bands, %dx%d\n", o.out.c_str(), o.name.c_str(),
                static_cast<unsigned long long>(o.seed), cube->bands(), cube->width(), cube->height());
  }
  if (!o.preview.empty()) {
    const PreviewMode mode = o.preview_mode == "cir" ? PreviewMode::kColourInfrared : PreviewMode::kNatural;
    if (auto st = write_preview_png(o.preview, cube.value(), mode); !st) return fail(st.error());
    std::printf("wrote %s (%s preview)\n", o.preview.c_str(), o.preview_mode.c_str());
  }
  return 0;
}

bool write_text_file(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  return static_cast<bool>(f);
}

Result<std::array<double, 6>> parse_init(const std::string& text) {
  std::istringstream in(text);
  std::array<double, 6> a{};
  for (auto& v : a)
    if (!(in >> v)) return bad_input("--init: expected six numbers \"tx ty tz rx ry rz\" (m, deg), got '" + text + "'");
  std::string extra;
  if (in >> extra) return bad_input("--init: more than six numbers in '" + text + "'");
  return a;
}

Result<std::pair<int, int>> parse_size(const std::string& text) {
  const auto x = text.find('x');
  if (x == std::string::npos) return bad_input("--size: expected WxH, got '" + text + "'");
  const int w = std::atoi(text.substr(0, x).c_str());
  const int h = std::atoi(text.substr(x + 1).c_str());
  if (w < 32 || h < 32 || w > 4096 || h > 4096) return bad_input("--size: " + text + " out of range [32, 4096]");
  return std::pair{w, h};
}

struct FuseOpts {
  std::string in, method = "lb", weights, out, json, engine = "auto";
  double noise_mean = 0, noise_var = 0;
  std::uint64_t seed = 1;
};

int cmd_fuse(const FuseOpts& o) {
  auto cube = read_cube(o.in);
  if (!cube) return fail(cube.error());
  if (o.noise_mean != 0 || o.noise_var > 0) {
    GaussianRng rng(o.seed);
    add_noise(cube.value(), o.noise_mean, o.noise_var, rng);
  }
  auto fusion = compose_fusion(o.method, o.weights, o.engine);
  if (!fusion) return fail(fusion.error());
  Image img;
  const auto t0 = std::chrono::steady_clock::now();
  if (auto st = fusion.value()->fit_reference(cube.value(), nullptr); !st) return fail(st.error());
  if (auto st = fusion.value()->fuse(cube.value(), img); !st) return fail(st.error());
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const std::string ext = o.out.size() >= 4 ? o.out.substr(o.out.size() - 4) : "";
  if (ext == ".png") {
    if (auto st = write_png(o.out, img.view(), 0.0F, 1.0F); !st) return fail(st.error());
  } else {
    Cube one(1, img.width(), img.height());
    std::copy(img.data(), img.data() + img.size(), one.data());
    if (auto st = write_cube(o.out, one); !st) return fail(st.error());
  }
  double lo = 1e30, hi = -1e30, sum = 0;
  for (std::size_t i = 0; i < img.size(); ++i) {
    lo = std::min(lo, static_cast<double>(img.data()[i]));
    hi = std::max(hi, static_cast<double>(img.data()[i]));
    sum += static_cast<double>(img.data()[i]);
  }
  std::printf("fused %s with %s in %.1f ms -> %s (min %.4f, mean %.4f, max %.4f)\n", o.in.c_str(), o.method.c_str(), ms,
              o.out.c_str(), lo, sum / static_cast<double>(img.size()), hi);
  if (!o.json.empty()) {
    json j = {{"in", o.in},
              {"method", o.method},
              {"width", img.width()},
              {"height", img.height()},
              {"fusion_ms", ms},
              {"min", lo},
              {"mean", sum / static_cast<double>(img.size())},
              {"max", hi}};
    if (!write_text_file(o.json, j.dump(2) + "\n")) return fail(bad_input(o.json + ": cannot write"));
  }
  return 0;
}

}  // namespace

// msvs sim --record: the telemetry channel model over simulated time (docs/telemetry.md): one
// /msvs/telemetry message per iteration, the fused image, the reference once, the camera's pose in
// the desired camera's frame on /msvs/odom, the phase switches on /msvs/log.
class SimRecording {
 public:
  Status open(const std::string& path, const SimOptions& o) {
    TelemetryOptions t;
    t.record = path;
    t.image_decimate = 1;
    t.frame_id = "camera";
    t.metadata["msvs"] = {{"version", MSVS_VERSION}, {"command", "msvs sim"}};
    t.metadata["sim"] = {{"scenario", o.scenario},
                         {"scene", o.scene},
                         {"fusion", o.fusion},
                         {"law", o.law},
                         {"camera", o.camera},
                         {"seed", std::to_string(o.seed)},
                         {"noise_var", std::to_string(o.noise_var)}};
    timespec rt{};
    ::clock_gettime(CLOCK_REALTIME, &rt);
    t0_ = static_cast<std::int64_t>(rt.tv_sec) * 1'000'000'000 + rt.tv_nsec;
    pub_ = std::make_unique<TelemetryPublisher>();
    return pub_->open(t, t0_);
  }
  void iteration(const SimIteration& it) {
    if (!pub_) return;
    const auto t = static_cast<std::int64_t>(std::llround(it.t_s * 1e9));
    TelemetryRow row{};
    row.t_ns = t;
    row.cycle = static_cast<std::uint64_t>(it.iteration);
    row.state = static_cast<int>(LoopState::kServoing);
    row.iteration = it.iteration;
    row.rmse = it.rmse;
    // The 6-DoF run on the 2-DoF schema: goal = the ground-truth error (x, y, rotation about the
    // optical axis); command = the camera twist along and about the optical axis (vz, wz).
    row.gx = it.t_err.x();
    row.gy = it.t_err.y();
    row.gyaw = it.tu_err.z() * std::numbers::pi / 180;
    row.v = it.velocity(2);
    row.w = it.velocity(5);
    row.boost = 1;
    row.dt = 0;
    row.ms[kStageCapture] = it.render_ms;
    row.ms[kStageFusion] = it.fusion_ms;
    row.ms[kStageServo] = it.control_ms;
    std::snprintf(row.phase, sizeof row.phase, "%s", it.phase);
    pub_->row(row);
    if (it.reference != nullptr && !sent_reference_) {
      pub_->image(kChReference, to_vector(*it.reference), it.reference->width(), it.reference->height(), t);
      sent_reference_ = true;
    }
    if (it.fused != nullptr) pub_->image(kChFusedImage, to_vector(*it.fused), it.fused->width(), it.fused->height(), t);
    if (std::isfinite(it.translation_error_m)) {
      const Eigen::Vector3d tu = it.tu_err * std::numbers::pi / 180;
      const double a = tu.norm();
      const Eigen::Quaterniond q(a > 0 ? Eigen::AngleAxisd(a, tu / a) : Eigen::AngleAxisd::Identity());
      pub_->pose(t, "desired_camera", it.t_err.x(), it.t_err.y(), it.t_err.z(), q.x(), q.y(), q.z(), q.w());
    }
    if (it.switched) {
      LogLine l{t, 2, {}};
      std::snprintf(l.text, sizeof l.text, "iteration %d: phase -> %s (%s)", it.iteration, it.phase, it.why);
      pub_->log(l);
    }
    last_t_ = t;
  }
  Status close(const SimResult* r) {
    if (!pub_) return ok_status();
    if (r != nullptr) {
      LogLine l{last_t_, 2, {}};
      std::snprintf(l.text, sizeof l.text, "%s after %d iterations (%s)", r->converged ? "converged" : "stopped",
                    r->iterations, r->stop_reason.c_str());
      pub_->log(l);
    }
    return pub_->close();
  }

 private:
  const std::vector<float>& to_vector(const Image& im) {
    px_.assign(im.data(), im.data() + im.size());
    return px_;
  }
  std::unique_ptr<TelemetryPublisher> pub_;
  std::vector<float> px_;
  std::int64_t t0_ = 0, last_t_ = 0;
  bool sent_reference_ = false;
};

int cmd_mcap_recover(const std::string& in, const std::string& out) {
  auto r = mcap::recover(in, out);
  if (!r) {
    std::cerr << "msvs mcap recover: " << r.error().message << "\n";
    return exit_code(r.error());
  }
  const mcap::RecoverReport& p = r.value();
  std::printf("msvs mcap recover: %s: %llu messages in %llu chunks, %llu channels; %s; %llu bytes dropped -> %s\n",
              in.c_str(), static_cast<unsigned long long>(p.messages), static_cast<unsigned long long>(p.chunks),
              static_cast<unsigned long long>(p.channels),
              p.had_data_end ? "the file was complete" : ("stopped: " + p.stop_reason).c_str(),
              static_cast<unsigned long long>(p.dropped_bytes), out.c_str());
  return 0;
}

int cmd_sim(const SimCli& c, const CliExtensions& ext) {
  SimOptions o = c.options;
  // The visp scenario's texture has one band: the 10-band model does not apply to it.
  if (o.scenario == "visp" && (c.fusion_opt == nullptr || c.fusion_opt->count() == 0)) o.fusion = "ps";
  if (!c.init.empty()) {
    auto a = parse_init(c.init);
    if (!a) return fail(a.error());
    o.init = a.value();
  }
  if (!c.size.empty()) {
    auto sz = parse_size(c.size);
    if (!sz) return fail(sz.error());
    o.width = sz->first;
    o.height = sz->second;
  }
  if (!c.plot.empty() && !ext.plot_sim) {
    std::cerr << ext.program << ": --plot draws figures: use msvs-lab sim --plot (msvs draws no plots)\n";
    return 2;
  }
  SimRecording rec;
  if (!c.record.empty()) {
    if (auto st = rec.open(c.record, o); !st) return fail(st.error());
  }
  const SimProgress progress = [&](const SimIteration& it) {
    rec.iteration(it);
    if (c.quiet) return;
    if (it.switched)
      std::printf("iter %4d  phase -> %s (%s)%s  |t| %.6f m  |r| %.5f deg\n", it.iteration, it.phase, it.why,
                  it.zncc > -1 ? (" zncc " + std::to_string(it.zncc).substr(0, 5)).c_str() : "", it.translation_error_m,
                  it.rotation_error_deg);
    if (it.iteration % c.progress_every == 0)
      std::printf("iter %4d  sse %.4g  rmse %.5f  |t| %.6f m  |r| %.5f deg  fuse %.2f ms  ctrl %.2f ms\n", it.iteration,
                  it.sse_255, it.rmse, it.translation_error_m, it.rotation_error_deg, it.fusion_ms, it.control_ms);
  };
  auto r = run_sim(o, progress);
  if (Status st = rec.close(r ? &r.value() : nullptr); !st) return fail(st.error());
  if (!r) return fail(r.error());
  const SimResult& res = r.value();
  if (!c.json.empty() && !write_text_file(c.json, sim_json(res) + "\n"))
    return fail(bad_input(c.json + ": cannot write"));
  if (!c.csv.empty() && !write_text_file(c.csv, sim_csv(res))) return fail(bad_input(c.csv + ": cannot write"));
  if (!c.plot.empty()) {
    if (auto st = ext.plot_sim(res, c.plot); !st) return fail(st.error());
  }
  std::printf(
      "%s: scenario %s, fusion %s, law %s, %dx%d: %s after %d iterations (%s); final error %.4f mm, %.5f deg, "
      "rmse %.5f; fusion %.2f ms, control %.2f ms per iteration\n",
      res.open_loop   ? "REPLAYED"
      : res.converged ? "CONVERGED"
                      : "NOT CONVERGED",
      res.scenario.c_str(), res.fusion.c_str(), res.law.c_str(), res.width, res.height,
      res.converged && !res.open_loop ? "converged" : "stopped", res.iterations, res.stop_reason.c_str(),
      res.final_translation_error_m * 1000, res.final_rotation_error_deg, res.final_photometric_rmse,
      res.fusion_ms_mean, res.control_ms_mean);
  if (!res.camera_report.empty()) std::printf("%s\n", res.camera_report.c_str());
  if (!res.perturbation.empty()) std::printf("perturbed: %s\n", res.perturbation.c_str());
  // A replay is open loop: it succeeds when every recorded frame went through the controller.
  if (res.open_loop) return res.stop_kind == StopKind::kReplayEnded ? 0 : 1;
  return res.converged ? 0 : 1;
}

void add_sim_command(CLI::App& app, SimCli& c) {
  auto* sim = app.add_subcommand("sim", "One simulated servoing run");
  sim->add_option("--scenario", c.options.scenario, "default | visp")->check(CLI::IsMember({"default", "visp"}));
  sim->add_option("--scene", c.options.scene, "Scene family (vehicle, forest, rocks, field) or cube file");
  c.fusion_opt = sim->add_option("--fusion", c.options.fusion,
                                 "ps | mean | snr | pca | lb (default lb; ps for the one-band visp scenario)")
                     ->check(CLI::IsMember({"ps", "mean", "snr", "pca", "lb"}));
  sim->add_option("--weights", c.options.weights, "Weights file for --fusion lb (default: the embedded model)");
  sim->add_option("--camera", c.options.camera,
                  "direct (rendered cube) | toucan (simulated TOUCAN transport: raw mosaic -> camera service) | "
                  "replay (recorded cubes, open loop)")
      ->check(CLI::IsMember({"direct", "toucan", "replay"}));
  sim->add_option("--replay", c.options.replay_files,
                  "--camera replay: cube files (TIFF/ENVI) in order; the first is the reference view");
  sim->add_option("--replay-rate", c.options.replay_rate_hz, "--camera replay: the recorded frame rate (Hz)")
      ->check(CLI::Range(0.5, 1000.0));
  sim->add_option("--engine", c.options.engine, "lb encoder engine: auto (fixed-point when calibrated), float, fixed")
      ->check(CLI::IsMember({"auto", "float", "fixed"}));
  sim->add_option("--gradients", c.options.gradients, "computed (from the fused image) | ae (gradient encoders)")
      ->check(CLI::IsMember({"computed", "ae"}));
  sim->add_option("--noise-mean", c.options.noise_mean,
                  "Gaussian noise mean on [0,1] intensities, every band of every frame");
  sim->add_option("--noise-var", c.options.noise_var, "Gaussian noise variance")->check(CLI::NonNegativeNumber);
  sim->add_option("--seed", c.options.seed, "Noise seed");
  sim->add_option("--init", c.init, "Initial pose relative to the desired one: \"tx ty tz rx ry rz\" (m, deg theta-u)");
  sim->add_option("--max-iters", c.options.max_iters, "Maximum iterations")->check(CLI::PositiveNumber);
  sim->add_option("--size", c.size, "Camera resolution WxH (same field of view)");
  sim->add_option("--law", c.options.law, "visp (L at desired, ViSP gains) | paper (0.1/0.05) | esm (mean L)")
      ->check(CLI::IsMember({"visp", "paper", "esm"}));
  sim->add_option("--background", c.options.background,
                  "What the camera sees beyond the plane: wall (grey plaster around it) | dark")
      ->check(CLI::IsMember({"wall", "dark"}));
  sim->add_option("--tol-mm", c.options.tol_mm, "Success tolerance on the true translation error (mm)")
      ->check(CLI::NonNegativeNumber);
  sim->add_option("--tol-deg", c.options.tol_deg, "Success tolerance on the true rotation error (deg)")
      ->check(CLI::NonNegativeNumber);
  sim->add_option("--focal-px", c.options.focal_px,
                  "Focal length in pixels (square pixels, principal point at the centre; default: the scenario's)");
  sim->add_option("--plane-distance", c.options.plane_distance,
                  "The desired camera's distance to the plane's centre (m; default scenario)");
  sim->add_flag("--keypoints", c.options.keypoints,
                "Global registration: the homography of matched keypoints where the similarity hypotheses fail "
                "(oblique, partly overlapping views)");
  sim->add_option("--search-deg", c.options.search_deg,
                  "Where the registration refuses the view, turn the camera along a spiral of pan and tilt up to "
                  "this angle, registering every frame (0: hold still)")
      ->check(CLI::Range(0.0, 90.0));
  sim->add_option("--chromatic", c.options.chromatic,
                  "Adapt the bands' ratios to the reference's before fusion (a change of the light's colour): on | "
                  "off (default off; on under --perturb)")
      ->check(CLI::IsMember({"on", "off"}));
  sim->add_option("--robust", c.options.robust,
                  "Robust weights in the DVS law (Tukey's biweight on each pixel's error): what the reference does "
                  "not show (occluders) leaves the law: on | off (default off; on under --perturb)")
      ->check(CLI::IsMember({"on", "off"}));
  sim->add_option("--perturb", c.options.perturb,
                  "The look-at benchmark's perturbed condition drawn from this seed: the run's light, occluders, "
                  "defocus and the paper's noise (docs/bench-lookat.md)");
  sim->add_option("--noise-gain", c.options.noise_gain,
                  "on: the law averages frames at the image noise floor (measured on a second reference capture) | "
                  "off: it follows every frame")
      ->check(CLI::IsMember({"on", "off"}));
  sim->add_option("--sse-threshold", c.options.sse_threshold, "Stop when the SSE (8-bit grey levels) is at most this");
  sim->add_option("--blur", c.options.blur_sigma, "Gaussian blur sigma (pixels) of the fused image before the law");
  sim->add_option("--supersampling", c.options.supersampling,
                  "Samples per pixel axis of the simulated camera (1 = point)")
      ->check(CLI::Range(1, 8));
  sim->add_option("--threads", c.options.threads, "Fusion worker threads")->check(CLI::Range(1, 64));
  sim->add_option("--mu-final", c.options.mu_final, "LM damping after the switch iteration");
  sim->add_option(
         "--phases", c.options.phases,
         "auto (register globally, track, then DVS inside its basin) | dvs (the photometric law alone); default: auto, "
         "dvs with --law visp")
      ->check(CLI::IsMember({"auto", "dvs"}));
  sim->add_option("--handover-t", c.options.handover_t_m, "Hand-over to DVS below this tracked translation error (m)")
      ->check(CLI::NonNegativeNumber);
  sim->add_option("--handover-r", c.options.handover_r_deg, "... and below this tracked rotation error (deg)")
      ->check(CLI::NonNegativeNumber);
  sim->add_option("--track-zncc", c.options.track_min_zncc, "Register again when the tracked ZNCC falls below this")
      ->check(CLI::Range(-1.0, 1.0));
  sim->add_option("--max-image-motion", c.options.max_image_motion_px,
                  "Bound on the image motion per frame while tracking (pixels)")
      ->check(CLI::PositiveNumber);
  sim->add_option("--pbvs-gain", c.options.pbvs_gain, "Fraction of the tracked pose error commanded per iteration")
      ->check(CLI::Range(0.001, 1.0));
  sim->add_option("--plane-extent", c.options.plane_extent,
                  "default scenario: the plane (0.8 m) and its scene enlarged by this factor around the same centre")
      ->check(CLI::Range(1.0, 8.0));
  sim->add_option("--illum-ref", c.options.illum_ref,
                  "Light of the reference capture, e.g. 6500K, overcast, cct=4000,exposure=0.5,shadow=0.3@0 "
                  "(docs/illumination.md; default: equal energy)");
  sim->add_option("--illum", c.options.illum, "Light of the run (default: the reference's)");
  sim->add_option("--sensor", c.options.sensor,
                  "Photon-counting sensor: none, toucan[,electrons=N,read=N] (shot + read noise, per-band "
                  "sensitivity; docs/illumination.md)");
  sim->add_option("--photometric", c.options.photometric,
                  "The law's photometric compensation: none (brightness constancy), normalised (a gain and bias per "
                  "frame) or local (a gain and bias field: shadows)")
      ->check(CLI::IsMember({"none", "normalised", "local"}));
  sim->add_option("--photometric-window", c.options.photometric_window,
                  "local: the half size r of the (2 r + 1)^2 window of the gain and bias field (default 16)")
      ->check(CLI::Range(1, 256));
  sim->add_option("--json", c.json, "Write the result as JSON");
  sim->add_option("--csv", c.csv, "Write one row per iteration");
  sim->add_option("--record", c.record, "Record the run to an MCAP file (docs/telemetry.md)");
  sim->add_option("--plot", c.plot, "Convergence figure (msvs-lab only)");
  sim->add_option("--progress-every", c.progress_every, "Print progress every N iterations")
      ->check(CLI::PositiveNumber);
  sim->add_flag("--quiet", c.quiet, "No progress lines");
}

int run_cli(int argc, char** argv, const CliExtensions& ext) {
  CLI::App app{"msvs: multispectral visual servoing controller", ext.program};
  app.require_subcommand(0, 1);
  app.set_version_flag("--version", build_string());

  std::string info_file;
  bool info_json = false;
  auto* info = app.add_subcommand("info", "Print bands, size, sample type and per-band statistics of a cube file");
  info->add_option("file", info_file, "TIFF (.tif) or ENVI (.hdr/.img) cube")->required();
  info->add_flag("--json", info_json, "Print JSON");

  SceneOpts so;
  auto* scene = app.add_subcommand("scene", "Write a synthetic TOUCAN-like 10-band cube");
  scene->add_option("--name", so.name, "Scene family: vehicle, forest, rocks, field")
      ->check(CLI::IsMember({"vehicle", "forest", "rocks", "field"}));
  scene->add_option("--seed", so.seed, "Seed (any seed gives a new scene)");
  scene->add_option("--size", so.size, "Side in pixels")->check(CLI::Range(16, 4096));
  scene->add_option("--out", so.out, "Output cube (.tif or .hdr/.img)");
  scene->add_option("--preview", so.preview, "False-colour PNG preview");
  scene->add_option("--preview-mode", so.preview_mode, "natural (620/520/470 nm) or cir (820/660/560 nm)")
      ->check(CLI::IsMember({"natural", "cir"}));
  scene->add_option("--illum", so.illum,
                    "Render under a light, seen face-on (docs/illumination.md spec; default: the reflectance)");

  FuseOpts fo;
  auto* fuse = app.add_subcommand("fuse", "Fuse one cube to one image");
  fuse->add_option("--in", fo.in, "Input cube")->required();
  fuse->add_option("--method", fo.method, "ps | lb | mean | snr | pca")
      ->check(CLI::IsMember({"ps", "lb", "mean", "snr", "pca"}));
  fuse->add_option("--weights", fo.weights, "Weights file for lb (default: the embedded model)");
  fuse->add_option("--engine", fo.engine, "lb encoder engine: auto (fixed-point when calibrated), float, fixed")
      ->check(CLI::IsMember({"auto", "float", "fixed"}));
  fuse->add_option("--noise-mean", fo.noise_mean, "Gaussian noise mean added to every band first");
  fuse->add_option("--noise-var", fo.noise_var, "Gaussian noise variance")->check(CLI::NonNegativeNumber);
  fuse->add_option("--seed", fo.seed, "Noise seed");
  fuse->add_option("--out", fo.out, "Output .png (8-bit, [0,1]) or .tif (float)")->required();
  fuse->add_option("--json", fo.json, "Write statistics as JSON");

  EncoderBenchOptions bo;
  RunCli run_cli_opts;
  auto* run = app.add_subcommand("run", "The robot service: fixed-rate loop on real or simulated hardware");
  run->add_option("--config", run_cli_opts.config, "TOML config file (see --check-config for every key)")->required();
  run->add_flag("--check-config", run_cli_opts.check_config, "Validate the config, print every key resolved, exit");
  run->add_option("--json", run_cli_opts.json, "Write a summary of the run as JSON");
  run->add_option("--record", run_cli_opts.record, "Record every telemetry channel to an MCAP file (telemetry.record)");
  std::string mcap_in, mcap_out;
  auto* mcap = app.add_subcommand("mcap", "MCAP recordings");
  auto* mcap_recover = mcap->add_subcommand(
      "recover", "Read a cut recording (killed process, full disk) up to its last complete chunk; write a whole file");
  mcap->require_subcommand(1, 1);
  mcap_recover->add_option("in", mcap_in, "The cut .mcap file")->required();
  mcap_recover->add_option("out", mcap_out, "The complete .mcap to write")->required();
  auto* bench = app.add_subcommand("bench", "Benchmarks on the computer msvs runs on");
  auto* bench_enc = bench->add_subcommand("encoder", "Time the fusion encoder (float and fixed-point)");
  bench->require_subcommand(1, 1);
  bench_enc->add_option("--size", bo.size, "Frame size S (S x S x 10)");
  bench_enc->add_option("--threads", bo.threads, "Worker threads");
  bench_enc->add_option("--reps", bo.reps, "Repetitions (median)");
  bench_enc->add_option("--json", bo.json, "Write the numbers as JSON");

  SimCli sim_cli;
  add_sim_command(app, sim_cli);
  if (ext.add_commands) ext.add_commands(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  if (*info) return cmd_info(info_file, info_json);
  if (*fuse) return cmd_fuse(fo);
  if (*bench_enc) return run_encoder_bench(bo, ext.torch_encoder);
  if (*scene) {
    if (so.out.empty() && so.preview.empty()) {
      std::cerr << "msvs scene: give --out FILE and/or --preview FILE.png\n";
      return 2;
    }
    return cmd_scene(so);
  }
  if (app.got_subcommand("sim")) return cmd_sim(sim_cli, ext);
  if (app.got_subcommand("run")) return cmd_run(run_cli_opts);
  if (*mcap_recover) return cmd_mcap_recover(mcap_in, mcap_out);
  if (ext.run_commands) {
    if (const int rc = ext.run_commands(app); rc >= 0) return rc;
  }
  // No subcommand: the main job, the default simulated servoing run.
  if (app.get_subcommands().empty()) return cmd_sim(sim_cli, ext);
  std::cout << app.help();
  return 0;
}

}  // namespace msvs
