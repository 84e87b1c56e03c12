#include "bench_lookat.hpp"

#include <unistd.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "lookat_starts.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/drivers/sim_outcome.hpp"
#include "plot.hpp"
#include "sim_runner.hpp"
#ifdef MSVS_HAVE_VISP
#include "visp_shim.hpp"
#endif

namespace msvs::lab {
namespace {

using Clock = std::chrono::steady_clock;

// The plane and its scene enlarged around the same centre so that every start's view lands on it
// (lookat_plane_half_size, `msvs-lab bench starts`: every corner ray of the +-120 set meets the plane
// within 1.57 m of its centre, of the +-180 set within 1.86 m): 5 x 0.8 m = 4 m square.
constexpr double kPlaneExtent = 5;
constexpr double kTolMm = 1, kTolDeg = 0.1;           // ART-VS's success
constexpr double kLooseTolMm = 10, kLooseTolDeg = 1;  // also reported
// Where the registration refuses a start (the reference out of its view), the camera searches up
// to this pan / tilt: the looked-at points lie within 0.32 m of the centre, 28 degrees at 0.6 m.
constexpr double kSearchDeg = 40;
constexpr int kQuickStride = 21;  // coprime with the 4 families: the slice covers each

struct LookatCase {
  int id = 0;
  int roll = 120;
  std::string condition, method, pipeline;  // pipeline: full | dvs | visp
  LookatStart start;
};

std::vector<LookatCase> plan(const LookatOptions& o) {
  std::vector<LookatCase> out;
  for (const int roll : o.rolls) {
    std::vector<LookatStart> all = lookat_starts(roll), starts;
    for (std::size_t i = 0; i < all.size(); ++i)
      if (!o.quick || i % kQuickStride == 0) starts.push_back(all[i]);
    if (o.starts > 0 && static_cast<int>(starts.size()) > o.starts) starts.resize(static_cast<std::size_t>(o.starts));
    for (const std::string& cond : o.conditions) {
      for (const std::string& m : o.methods)
        for (const auto& s : starts) out.push_back({0, roll, cond, m, "full", s});
      if (o.peers && roll == 120 && cond == "clean") {
        for (const auto& s : starts) out.push_back({0, roll, cond, "mean", "dvs", s});
        for (const auto& s : starts) out.push_back({0, roll, cond, "mean", "visp", s});
      }
    }
  }
  for (std::size_t i = 0; i < out.size(); ++i) out[i].id = static_cast<int>(i);
  return out;
}

std::uint64_t perturb_seed(const LookatStart& s) { return 10000 + static_cast<std::uint64_t>(s.index); }

std::string init_text(const LookatStart& s) {
  char b[160];
  std::snprintf(b, sizeof b, "%.9g %.9g %.9g %.9g %.9g %.9g", s.init[0], s.init[1], s.init[2], s.init[3], s.init[4],
                s.init[5]);
  return b;
}

// The command that repeats a run.
std::string command(const LookatCase& c, int max_iters, bool quick) {
  if (c.pipeline == "visp")  // ViSP's run repeats through the bench: the one run of this id
    return "msvs-lab bench lookat" + std::string(quick ? " --quick" : "") + " --only " + std::to_string(c.id) +
           " --out out/lookat-one";
  std::string s =
      "msvs sim --size 234x234 --focal-px 570 --plane-distance 0.6 --plane-extent 5 --keypoints --search-deg 40 "
      "--scene " +
      c.start.family + " --fusion " + c.method + " --init \"" + init_text(c.start) + "\"";
  if (c.condition == "perturbed") s += " --perturb " + std::to_string(perturb_seed(c.start));
  if (c.pipeline == "dvs") s += " --phases dvs";
  s += " --max-iters " + std::to_string(max_iters) + " --tol-mm 1 --tol-deg 0.1";
  return s;
}

SimOptions sim_options(const LookatCase& c, const LookatOptions& o) {
  SimOptions s;
  s.scene = c.start.family;
  s.fusion = c.method;
  s.width = s.height = kLookatSize;
  s.focal_px = kLookatFocal;
  s.plane_distance = kLookatDistance;
  s.plane_extent = kPlaneExtent;
  s.keypoints = true;
  s.search_deg = kSearchDeg;
  s.init = c.start.init;
  s.max_iters = o.max_iters;
  s.tol_mm = kTolMm;
  s.tol_deg = kTolDeg;
  s.threads = o.threads;
  if (c.condition == "perturbed") s.perturb = perturb_seed(c.start);
  if (c.pipeline == "dvs") s.phases = "dvs";
  return s;
}

nlohmann::json record(const LookatCase& c, const LookatOptions& o) {
  return {{"id", c.id},
          {"start_index", c.start.index},
          {"family", c.start.family},
          {"method", c.method},
          {"pipeline", c.pipeline},
          {"condition", c.condition},
          {"roll_max_deg", c.roll},
          {"initial_rotation_deg", c.start.rotation_deg},
          {"initial_translation_m", c.start.translation_m},
          {"roll_deg", c.start.roll_deg},
          {"circle_m", c.start.circle_m},
          {"command", command(c, o.max_iters, o.quick)}};
}

void outcome(nlohmann::json& j, bool own_stop, const std::string& rule, const std::string& reason, int iterations,
             double t_mm, double r_deg, double wall_s) {
  const bool fin = std::isfinite(t_mm) && std::isfinite(r_deg);
  j["stop_rule"] = rule;
  j["stop_reason"] = reason;
  j["iterations"] = iterations;
  j["final_translation_error_mm"] = t_mm;
  j["final_rotation_error_deg"] = r_deg;
  j["success"] = own_stop && fin && t_mm <= kTolMm && r_deg <= kTolDeg;
  j["success_1cm"] = own_stop && fin && t_mm <= kLooseTolMm && r_deg <= kLooseTolDeg;
  j["wall_s"] = wall_s;
}

#ifdef MSVS_HAVE_VISP
// ViSP 3.5's photometric servo on the renders msvs' simulated camera makes (grey = the band mean).
Result<nlohmann::json> run_visp(const LookatCase& c, const LookatOptions& o) {
  auto cube = generate_scene({c.start.family, 1, std::min(4096, static_cast<int>(512 * kPlaneExtent)), kPlaneExtent});
  if (!cube) return cube.error();
  PlanarTarget target{std::move(cube.value()), 0.8 * kPlaneExtent, 0.8 * kPlaneExtent};
  const Intrinsics cam{kLookatFocal, kLookatFocal, kLookatSize / 2.0, kLookatSize / 2.0, kLookatSize, kLookatSize};
  SimCamera sc(cam, &target);
  Cube frame;
  Mask valid;
  auto render = [&](const double m[16], unsigned char* out) {
    Pose p = Pose::Identity();
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 4; ++k) p.matrix()(r, k) = m[4 * r + k];
    sc.set_pose(p);
    sc.render(frame, valid);
    const std::size_t n = frame.plane_size();
    for (std::size_t i = 0; i < n; ++i) {
      float s = 0;
      for (int b = 0; b < frame.bands(); ++b) s += frame.band(b)[i];
      out[i] =
          static_cast<unsigned char>(std::lround(std::clamp(s / static_cast<float>(frame.bands()), 0.0F, 1.0F) * 255));
    }
  };
  const Pose cdMo = make_pose({0, 0, kLookatDistance}, {0, 0, 0});
  const Pose cdMc = make_pose({c.start.init[0], c.start.init[1], c.start.init[2]},
                              {deg2rad(c.start.init[3]), deg2rad(c.start.init[4]), deg2rad(c.start.init[5])});
  const Pose cMo = cdMc.inverse() * cdMo;
  double a[16], b[16];
  for (int r = 0; r < 4; ++r)
    for (int k = 0; k < 4; ++k) {
      a[4 * r + k] = cdMo.matrix()(r, k);
      b[4 * r + k] = cMo.matrix()(r, k);
    }
  bench::VispRenderedServo cfg;
  cfg.width = cfg.height = kLookatSize;
  cfg.px = cfg.py = kLookatFocal;
  cfg.u0 = cfg.v0 = kLookatSize / 2.0;
  // ViSP's example stops at an SSE of 1e4 over its 300 x 220 pixels inside the border: the same
  // mean square error over this image's.
  cfg.sse_stop = 1e4 * (kLookatSize - 20.0) * (kLookatSize - 20.0) / (300.0 * 220.0);
  cfg.max_iters = o.max_iters;
  const auto t0 = Clock::now();
  const bench::VispServoResult vr = bench::visp_servo_rendered(cfg, a, b, render);
  nlohmann::json j = record(c, o);
  outcome(j, vr.stopped, vr.stopped ? "photometric floor" : "iteration cap",
          vr.stopped ? "ViSP's SSE stop" : "iteration cap", vr.iterations, vr.t_mm, vr.r_deg,
          std::chrono::duration<double>(Clock::now() - t0).count());
  return j;
}
#endif

Result<nlohmann::json> run_case(const LookatCase& c, const LookatOptions& o) {
  if (c.pipeline == "visp") {
#ifdef MSVS_HAVE_VISP
    return run_visp(c, o);
#else
    return bad_input("bench lookat: the ViSP peer needs msvs-lab built with ViSP (libvisp-dev)");
#endif
  }
  const auto t0 = Clock::now();
  auto r = run_sim(sim_options(c, o));
  if (!r) return r.error();
  nlohmann::json j = record(c, o);
  outcome(j, stop_rule_fired(r->stop_kind), to_string(r->stop_kind), r->stop_reason, r->iterations,
          r->final_translation_error_m * 1000, r->final_rotation_error_deg,
          std::chrono::duration<double>(Clock::now() - t0).count());
  j["phase_iterations"] = {
      {"register", r->phase_iterations[0]}, {"track", r->phase_iterations[1]}, {"dvs", r->phase_iterations[2]}};
  if (!r->perturbation.empty()) j["perturbation"] = r->perturbation;
  return j;
}

// Done / total, rate and time left on one terminal line (nothing when quiet or not a terminal).
class Progress {
 public:
  Progress(std::size_t total, bool on) : total_(total), on_(on && isatty(STDERR_FILENO) != 0), t0_(Clock::now()) {}
  void tick() {
    const std::size_t d = ++done_;
    if (!on_) return;
    std::lock_guard<std::mutex> l(m_);
    const double s = std::chrono::duration<double>(Clock::now() - t0_).count();
    const double rate = static_cast<double>(d) / std::max(s, 1e-9);
    std::fprintf(stderr, "\rbench lookat: %zu / %zu runs, %.2f runs/s, %.0f s left   ", d, total_, rate,
                 static_cast<double>(total_ - d) / std::max(rate, 1e-9));
    if (d == total_) std::fprintf(stderr, "\n");
  }

 private:
  std::size_t total_;
  bool on_;
  Clock::time_point t0_;
  std::atomic<std::size_t> done_{0};
  std::mutex m_;
};

nlohmann::json setup(const LookatOptions& o) {
  return {{"camera", {{"width", kLookatSize}, {"height", kLookatSize}, {"focal_px", kLookatFocal}}},
          {"plane_distance_m", kLookatDistance},
          {"plane_extent", kPlaneExtent},
          {"plane_side_m", 0.8 * kPlaneExtent},
          {"starts_seed", kLookatSeed},
          {"quick", o.quick},
          {"starts_per_set", o.starts},
          {"rolls", o.rolls},
          {"conditions", o.conditions},
          {"methods", o.methods},
          {"peers", o.peers},
          {"max_iterations", o.max_iters},
          {"tolerance", {{"translation_mm", kTolMm}, {"rotation_deg", kTolDeg}}},
          {"loose_tolerance", {{"translation_mm", kLooseTolMm}, {"rotation_deg", kLooseTolDeg}}}};
}

Result<std::pair<int, int>> parse_shard(const std::string& s) {
  int k = 0, n = 0;
  char extra = 0;
  if (std::sscanf(s.c_str(), "%d/%d%c", &k, &n, &extra) != 2 || n < 1 || k < 1 || k > n)
    return bad_input("bench lookat: --shard '" + s + "': expected K/N with 1 <= K <= N");
  return std::make_pair(k, n);
}

Status write_file(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  return f ? ok_status() : bad_input(path + ": cannot write");
}

}  // namespace

Result<std::string> lookat_report(const nlohmann::json& J);
Status lookat_figure(const nlohmann::json& J, const std::string& path);

int run_lookat(const LookatOptions& o) {
  auto shard = parse_shard(o.shard);
  if (!shard) {
    std::fprintf(stderr, "msvs-lab %s\n", shard.error().message.c_str());
    return 2;
  }
  const auto [k, n] = shard.value();
  const auto t0 = Clock::now();
  std::vector<LookatCase> cases;
  for (const auto& c : plan(o))
    if (o.only >= 0 ? c.id == o.only : c.id % n == k - 1) cases.push_back(c);
  std::vector<std::optional<Result<nlohmann::json>>> rows(cases.size());
  Progress progress(cases.size(), !o.quiet);
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t i = next++; i < cases.size(); i = next++) {
      rows[i] = run_case(cases[i], o);
      progress.tick();
    }
  };
  {
    std::vector<std::jthread> workers;
    for (int w = 1; w < std::max(1, o.jobs); ++w) workers.emplace_back(work);
    work();
  }
  nlohmann::json J;
  J["setup"] = setup(o);
  J["runs"] = nlohmann::json::array();
  for (auto& r : rows) {
    if (!r->ok()) {
      std::fprintf(stderr, "msvs-lab bench lookat: %s\n", r->error().message.c_str());
      return exit_code(r->error());
    }
    J["runs"].push_back(std::move(r->value()));
  }
  J["elapsed_s"] = std::chrono::duration<double>(Clock::now() - t0).count();
  std::filesystem::create_directories(o.out);
  if (auto st = write_file(o.out + "/results.json", J.dump(1) + "\n"); !st) {
    std::fprintf(stderr, "msvs-lab bench lookat: %s\n", st.error().message.c_str());
    return 3;
  }
  std::printf("bench lookat: shard %d/%d: %zu runs in %.0f s -> %s/results.json\n", k, n, cases.size(),
              J["elapsed_s"].get<double>(), o.out.c_str());
  return n == 1 && o.only < 0 ? run_lookat_report(o.out) : 0;
}

int run_lookat_merge(const std::vector<std::string>& dirs, const std::string& out) {
  nlohmann::json M;
  M["runs"] = nlohmann::json::array();
  double elapsed = 0;
  for (const std::string& d : dirs) {
    std::ifstream f(d + "/results.json");
    const nlohmann::json J = nlohmann::json::parse(f, nullptr, false);
    if (!f || J.is_discarded() || !J.contains("setup") || !J.contains("runs")) {
      std::fprintf(stderr, "msvs-lab bench merge: %s/results.json: missing or not a shard's results\n", d.c_str());
      return 2;
    }
    if (!M.contains("setup")) M["setup"] = J["setup"];
    if (M["setup"] != J["setup"]) {
      std::fprintf(stderr, "msvs-lab bench merge: %s: another plan than the first shard's\n", d.c_str());
      return 2;
    }
    for (const auto& r : J["runs"]) M["runs"].push_back(r);
    elapsed += J.value("elapsed_s", 0.0);
  }
  auto& runs = M["runs"];
  std::sort(runs.begin(), runs.end(), [](const auto& a, const auto& b) { return a["id"] < b["id"]; });
  for (std::size_t i = 0; i < runs.size(); ++i)
    if (runs[i]["id"].get<std::size_t>() != i) {
      std::fprintf(stderr, "msvs-lab bench merge: run %zu is %s: the shards do not make the whole plan\n", i,
                   i > 0 && runs[i]["id"] == runs[i - 1]["id"] ? "twice" : "missing");
      return 2;
    }
  M["elapsed_s"] = elapsed;
  std::filesystem::create_directories(out);
  if (!write_file(out + "/results.json", M.dump(1) + "\n").ok()) return 3;
  std::printf("bench merge: %zu runs from %zu shards -> %s/results.json\n", runs.size(), dirs.size(), out.c_str());
  return run_lookat_report(out);
}

int run_lookat_report(const std::string& dir) {
  std::ifstream f(dir + "/results.json");
  const nlohmann::json J = nlohmann::json::parse(f, nullptr, false);
  if (!f || J.is_discarded()) {
    std::fprintf(stderr, "msvs-lab bench report: %s/results.json: missing or not JSON\n", dir.c_str());
    return 2;
  }
  auto md = lookat_report(J);
  if (!md) {
    std::fprintf(stderr, "msvs-lab bench report: %s\n", md.error().message.c_str());
    return 2;
  }
  if (!write_file(dir + "/report.md", md.value()).ok()) return 3;
  if (auto st = lookat_figure(J, dir + "/success.png"); !st) {
    std::fprintf(stderr, "msvs-lab bench report: %s\n", st.error().message.c_str());
    return 3;
  }
  std::printf("bench lookat: wrote %s/report.md and %s/success.png\n", dir.c_str(), dir.c_str());
  return 0;
}

int write_lookat_starts(const std::string& dir) {
  std::filesystem::create_directories(dir);
  for (const int roll : {120, 180}) {
    const auto s = lookat_starts(roll);
    const std::string path = dir + "/starts-" + std::to_string(roll) + ".csv";
    if (!write_file(path, lookat_csv(s)).ok()) return 3;
    std::printf("wrote %s: %zu starts; every view inside +-%.3f m of the plane's centre\n", path.c_str(), s.size(),
                lookat_plane_half_size(s));
  }
  return 0;
}

}  // namespace msvs::lab
