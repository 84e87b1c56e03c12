#include "eval_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

#include "eval_results.hpp"
#include "msvs/drivers/sim_outcome.hpp"

namespace msvs::lab {
namespace {

// The paper's iterations to converge with noise from 0.4 m + 150 degrees (quoted): about 400 for
// learned fusion, about 500 for Pixel Selection.
constexpr int kPaperItersLb = 400, kPaperItersPs = 500;
// The paper's Table I: fused-image generation 60-70 ms, whole cycle 150-160 ms, on a 14-core
// workstation; quoted, not measured by msvs.
constexpr const char* kPaperFusionMs = "60-70";
constexpr const char* kPaperCycleMs = "150-160";

using Rates = std::map<std::string, std::vector<double>>;  // method -> per sweep level

int pct(double x) { return static_cast<int>(std::lround(100 * x)); }

// What the report reads back from results.json.
struct Results {
  nlohmann::json setup;
  std::vector<Row> repro;
  std::vector<double> rotations, vars;
  std::vector<std::string> pipelines;
  std::vector<std::pair<double, double>> levels;
  std::vector<std::string> dom_families, figures;
  std::map<std::string, Rates> dom_rate;  // family -> method -> per level
  Rates noise_rate, noise_err;
  nlohmann::json timing, visp;
  int per_level = 0, noise_seeds = 0, repro_seeds = 0;
};

// A section that was not run (`msvs-lab eval --sections`) is absent from results.json: empty here.
Results read_results(const nlohmann::json& J) {
  Results R;
  R.setup = J.at("setup");
  const nlohmann::json none = nlohmann::json::array();
  const auto section = [&](const char* key) -> const nlohmann::json& { return J.contains(key) ? J.at(key) : none; };
  for (const auto& j : section("reproduce")) R.repro.push_back(row_from_json(j));
  R.rotations = R.setup.at("rotations_deg").get<std::vector<double>>();
  R.pipelines = R.setup.at("pipelines").get<std::vector<std::string>>();
  R.repro_seeds = R.setup.at("reproduction_seeds").get<int>();
  R.vars = R.setup.at("noise_variances").get<std::vector<double>>();
  for (const auto& l : R.setup.at("domain_levels")) R.levels.emplace_back(l.at(0).get<double>(), l.at(1).get<double>());
  R.dom_families = R.setup.at("domain_families").get<std::vector<std::string>>();
  R.per_level = R.setup.at("domain_poses_per_level").get<int>();
  R.noise_seeds = R.setup.at("noise_seeds").get<int>();
  R.figures = J.at("figures").get<std::vector<std::string>>();
  R.timing = section("timing");
  R.visp = section("visp_scenario");
  for (const auto& d : section("domain"))
    R.dom_rate[d.at("family").get<std::string>()][d.at("method").get<std::string>()].push_back(
        d.at("success_rate").get<double>());
  // Noise sweep: per method and level, the success rate and the median final error of the converged.
  std::map<std::string, std::map<double, std::vector<double>>> acc;
  std::map<std::string, std::map<double, int>> n;
  for (const auto& j : section("noise_sweep")) {
    const Row r = row_from_json(j);
    ++n[r.method][r.noise_var];
    if (r.converged) acc[r.method][r.noise_var].push_back(r.t_mm);
  }
  for (const auto& [m, per_var] : n)
    for (const double v : R.vars) {
      auto e = acc[m][v];
      std::sort(e.begin(), e.end());
      R.noise_rate[m].push_back(static_cast<double>(e.size()) / R.noise_seeds);
      R.noise_err[m].push_back(e.empty() ? std::nan("") : e[e.size() / 2]);
    }
  return R;
}

template <typename F>
std::vector<const Row*> select(const Results& R, F&& keep) {
  std::vector<const Row*> out;
  for (const Row& r : R.repro)
    if (keep(r)) out.push_back(&r);
  return out;
}

double median_of(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int successes(const std::vector<const Row*>& rows) {
  int k = 0;
  for (const Row* r : rows) k += r->converged ? 1 : 0;
  return k;
}

// "19/20 (75-99 %)": successes with the 95 % Wilson interval.
std::string rate_text(int k, int n) {
  const auto [lo, hi] = wilson_interval(k, n);
  char b[64];
  std::snprintf(b, sizeof b, "%s%d/%d%s (%d-%d %%)", k == n ? "" : "**", k, n, k == n ? "" : "**", pct(lo), pct(hi));
  return b;
}

// One cell of runs (one clean run, or a noisy cell's seeds): successes, median iterations to the
// stop, median final error [min-max], median jitter.
std::string cell(const std::vector<const Row*>& rows) {
  if (rows.empty()) return "-";
  std::vector<double> it, t, j;
  for (const Row* r : rows) {
    it.push_back(r->iterations);
    t.push_back(r->t_mm);
    j.push_back(r->jitter_t_mm);
  }
  const int k = successes(rows);
  const auto [tlo, thi] = std::minmax_element(t.begin(), t.end());
  char b[160];
  if (rows.size() == 1)
    std::snprintf(b, sizeof b, "%s, %d it, %.2f mm", k ? "yes" : ("**no**: " + rows[0]->stop_rule).c_str(),
                  rows[0]->iterations, rows[0]->t_mm);
  else
    std::snprintf(b, sizeof b, "%s%d/%zu%s, %.0f it, %.2f mm [%.2f-%.2f], j %.2f mm",
                  k == static_cast<int>(rows.size()) ? "" : "**", k, rows.size(),
                  k == static_cast<int>(rows.size()) ? "" : "**", median_of(it), median_of(t), *tlo, *thi,
                  median_of(j));
  return b;
}

const char* pipeline_label(const std::string& p) {
  return p == "full"  ? "msvs' full pipeline (register, track, then its DVS law)"
         : p == "dvs" ? "msvs' DVS law alone (--phases dvs)"
                      : "the paper's law alone (gains 0.1 / 0.05, --law paper --phases dvs)";
}

void header(std::ostream& md, const Results& R, double elapsed_s) {
  const auto& s = R.setup;
  const bool quick = s.at("quick").get<bool>();
  md << "# msvs evaluation" << (quick ? " (quick)" : "") << "\n\n"
     << "Generated by `" << s.at("command").get<std::string>() << "` in " << static_cast<int>(elapsed_s)
     << " s. Every number below comes from that run (`results.json`); the paper's are quoted as the paper's."
     << (quick ? " The quick plan keeps " + std::to_string(R.repro_seeds) +
                     " noise seeds per noisy cell, one rotation and short sweeps."
               : std::string())
     << "\n\n";
  // The setup of the reproduction and the sweeps (a run of other sections alone describes its own).
  if (s.contains("sections")) {
    const auto run = s.at("sections").get<std::vector<std::string>>();
    if (std::find(run.begin(), run.end(), "reproduction") == run.end()) return;
  }
  md << "Setup: the simulated camera (" << s.at("image_size").get<int>() << "x" << s.at("image_size").get<int>()
     << ", 40-degree field of view) over a planar multispectral scene 0.8 m away (the plane and its scene enlarged "
     << s.at("plane_extent").get<double>() << "x around the same centre; beyond it the camera sees a wall, never a "
     << "mask); start 0.4 m further along the optical axis and rotated about it; noise: N(0.05, 0.020) added "
     << "independently to every band of every frame (the paper's), the reference's noise and the run's drawn from "
     << "each seed (" << R.repro_seeds << " seeds per noisy cell). At most " << s.at("max_iterations").get<int>()
     << " iterations.\n\n"
     << "**Success, by the one definition:** the run's own stop rule fired (the photometric floor, no drift, or under "
     << "noise the noise floor: the law averaging frames in its steady state; never the iteration cap, a loss of the "
     << "reference or a divergence) and the ground truth ended within "
     << s.at("tolerance").at("translation_m").get<double>() * 1000 << " mm and "
     << s.at("tolerance").at("rotation_deg").get<double>() << "°. \"it\": iterations to the stop, every phase "
     << "counted; j: the steady-state jitter, the RMS distance of the true pose from its mean over the last 50 "
     << "iterations. A noisy cell: successes, median iterations, median final error [min-max], median jitter.\n\n";
}

void full_tables(std::ostream& md, const Results& R) {
  for (const double rot : R.rotations) {
    md << "### 0.4 m + " << rot << "°: " << pipeline_label("full")
       << "\n\n| scene | noise | lb | ps | mean | pca |\n|---|---|---|---|---|---|\n";
    for (const char* fam : kFamilies)
      for (const bool noisy : {false, true}) {
        md << "| " << fam << " | " << (noisy ? "paper's" : "clean") << " |";
        for (const char* m : kMethods)
          md << " " << cell(select(R, [&](const Row& r) {
            return r.pipeline == "full" && r.family == fam && r.method == m && (r.noise_var > 0) == noisy &&
                   std::abs(r.rot_deg - rot) < 1e-9;
          })) << " |";
        md << "\n";
      }
    md << "\n";
  }
}

// Successes per pipeline, rotation and noise, over the four families, with the Wilson interval.
void success_tables(std::ostream& md, const Results& R) {
  md << "### Successes over the four families\n\n| pipeline | start | noise | lb | ps | mean | pca |\n"
        "|---|---|---|---|---|---|---|\n";
  for (const std::string& p : R.pipelines)
    for (const double rot : R.rotations)
      for (const bool noisy : {false, true}) {
        md << "| " << p << " | 0.4 m + " << rot << "° | " << (noisy ? "paper's" : "clean") << " |";
        for (const char* m : kMethods) {
          const auto rows = select(R, [&](const Row& r) {
            return r.pipeline == p && r.method == m && (r.noise_var > 0) == noisy && std::abs(r.rot_deg - rot) < 1e-9;
          });
          md << " "
             << (rows.empty() ? std::string("not run") : rate_text(successes(rows), static_cast<int>(rows.size())))
             << " |";
        }
        md << "\n";
      }
  md << "\nPipelines: full = " << pipeline_label("full") << "; dvs = " << pipeline_label("dvs")
     << "; paper = " << pipeline_label("paper") << ". A pure-law pipeline runs its noisy seeds only where its clean "
     << "run succeeded (\"not run\": the law alone did not converge from that start even without noise).\n\n";
}

// The paper's quantity: iterations of the law to its stop, with noise, beside the paper's.
void paper_iterations(std::ostream& md, const Results& R) {
  md << "### Iterations to the stop under the paper's noise, beside the paper's\n\n"
     << "Median iterations to the run's own stop over the successful noisy runs (successes / runs in brackets), per "
        "pipeline; the paper counts its DVS law's iterations from 0.4 m + 150° on its own scene.\n\n"
     << "| pipeline | method |";
  for (const double rot : R.rotations) md << " 0.4 m + " << rot << "° |";
  md << " the paper (0.4 m + 150°) |\n|---|---|";
  for (std::size_t k = 0; k <= R.rotations.size(); ++k) md << "---|";
  md << "\n";
  for (const std::string& p : R.pipelines)
    for (const char* m : kMethods) {
      md << "| " << p << " | " << m << " |";
      for (const double rot : R.rotations) {
        const auto rows = select(R, [&](const Row& r) {
          return r.pipeline == p && r.method == m && r.noise_var > 0 && std::abs(r.rot_deg - rot) < 1e-9;
        });
        std::vector<double> it;
        for (const Row* r : rows)
          if (r->converged) it.push_back(r->iterations);
        char b[64];
        if (it.empty())
          std::snprintf(b, sizeof b, " - (0/%zu) |", rows.size());
        else
          std::snprintf(b, sizeof b, " %.0f (%zu/%zu) |", median_of(it), it.size(), rows.size());
        md << b;
      }
      const std::string mm(m);
      md << " "
         << (mm == "lb"   ? "about " + std::to_string(kPaperItersLb)
             : mm == "ps" ? "about " + std::to_string(kPaperItersPs)
                          : std::string("-"))
         << " |\n";
    }
  md << "\n";
}

// Steady state under noise: each method's final error and jitter (the full pipeline's noisy runs).
void steady_state(std::ostream& md, const Results& R) {
  md << "### Steady state under the paper's noise\n\n"
     << "Over the noisy runs of each pipeline that stopped by their own rule: the median final error, and the "
        "median and largest jitter of the true pose over the last 50 iterations.\n\n"
     << "| pipeline | method | runs | final error (median) | jitter t (median, max) | jitter r (median, max) |\n"
        "|---|---|---|---|---|---|\n";
  for (const std::string& p : R.pipelines)
    for (const char* m : kMethods) {
      std::vector<double> e, jt, jr;
      for (const Row* r : select(R, [&](const Row& r) { return r.pipeline == p && r.method == m && r.noise_var > 0; }))
        if (r->stop_rule == "noise floor" || r->stop_rule == "no drift" || r->stop_rule == "photometric floor") {
          e.push_back(r->t_mm);
          jt.push_back(r->jitter_t_mm);
          jr.push_back(r->jitter_r_deg);
        }
      if (e.empty()) continue;
      char b[200];
      std::snprintf(b, sizeof b, "| %s | %s | %zu | %.2f mm | %.3f, %.3f mm | %.4f, %.4f° |\n", p.c_str(), m, e.size(),
                    median_of(e), median_of(jt), *std::max_element(jt.begin(), jt.end()), median_of(jr),
                    *std::max_element(jr.begin(), jr.end()));
      md << b;
    }
  md << "\n";
}

// How the runs ended: the count of each stop rule per pipeline and method.
void stop_tally(std::ostream& md, const Results& R) {
  std::map<std::string, std::map<std::string, std::map<std::string, int>>> n;  // pipeline -> method -> rule
  std::vector<std::string> rules;
  for (const Row& r : R.repro) {
    ++n[r.pipeline][r.method][r.stop_rule];
    if (std::find(rules.begin(), rules.end(), r.stop_rule) == rules.end()) rules.push_back(r.stop_rule);
  }
  std::sort(rules.begin(), rules.end());
  md << "### How the runs stopped\n\n| pipeline | method |";
  for (const auto& k : rules) md << " " << k << " |";
  md << "\n|---|---|";
  for (std::size_t k = 0; k < rules.size(); ++k) md << "---|";
  md << "\n";
  for (const std::string& p : R.pipelines)
    for (const char* m : kMethods) {
      md << "| " << p << " | " << m << " |";
      for (const auto& k : rules) md << " " << n[p][m][k] << " |";
      md << "\n";
    }
  md << "\n";
}

// The full pipeline's failures, each with the command that repeats it.
void failures(std::ostream& md, const Results& R) {
  const int size = R.setup.at("image_size").get<int>();
  const auto rows = select(R, [](const Row& r) { return r.pipeline == "full" && !r.converged; });
  md << "### The full pipeline's failures (" << rows.size() << ")\n\n";
  if (rows.empty()) {
    md << "None.\n\n";
    return;
  }
  md << "| scene | method | start | seed | stop | final error | repeat |\n|---|---|---|---|---|---|---|\n";
  for (const Row* r : rows) {
    char b[480];
    std::snprintf(b, sizeof b,
                  "| %s | %s | 0.4 m + %.0f° | %llu | %s | %.2f mm, %.3f° | `msvs sim --scene %s --fusion %s --size "
                  "%dx%d --plane-extent %g --init \"0 0 -0.4 0 0 %.0f\"%s --seed %llu --max-iters %d --tol-mm %g "
                  "--tol-deg %g` |\n",
                  r->family.c_str(), r->method.c_str(), r->rot_deg, static_cast<unsigned long long>(r->seed),
                  r->stop.c_str(), r->t_mm, r->r_deg, r->family.c_str(), r->method.c_str(), size, size,
                  R.setup.at("plane_extent").get<double>(), r->rot_deg,
                  r->noise_var > 0 ? " --noise-mean 0.05 --noise-var 0.02" : "",
                  static_cast<unsigned long long>(r->seed), R.setup.at("max_iterations").get<int>(),
                  R.setup.at("tolerance").at("translation_m").get<double>() * 1000,
                  R.setup.at("tolerance").at("rotation_deg").get<double>());
    md << b;
  }
  md << "\n";
}

void reproduction(std::ostream& md, const Results& R) {
  md << "## Reproduction: the paper's disturbance\n\n";
  success_tables(md, R);
  paper_iterations(md, R);
  steady_state(md, R);
  full_tables(md, R);
  stop_tally(md, R);
  failures(md, R);
}

// " lb 100% and 0%; mean ...": each method's success rate at the first and the last sweep level.
std::string first_last_rates(const Rates& rates) {
  std::string out;
  const char* sep = " ";
  for (const auto& [m, v] : rates) {
    if (v.empty()) continue;
    out += sep + m + " " + std::to_string(pct(v.front())) + "% and " + std::to_string(pct(v.back())) + "%";
    sep = "; ";
  }
  return out;
}

void figures_and_timing(std::ostream& md, const Results& R) {
  if (!R.figures.empty()) md << "## Figures\n\n";
  for (const std::string& f : R.figures) md << "![" << f << "](" << f << ")\n\n";
  if (R.timing.empty()) return;
  md << "## Timing (the paper's Table I beside msvs on the evaluation's computer)\n\n| method | fused image 512x512 "
        "(ms) | control law (ms, "
        "at "
     << R.setup.at("image_size").get<int>() << " px) |\n|---|---|---|\n";
  for (const auto& t : R.timing) {
    char b[160];
    std::snprintf(b, sizeof b, "| %s | %.1f | %.2f |\n", t.at("method").get<std::string>().c_str(),
                  t.at("fusion_512_ms").get<double>(), t.at("control_ms_at_run_size").get<double>());
    md << b;
  }
  md << "\nThe paper: fused image " << kPaperFusionMs << " ms, whole cycle " << kPaperCycleMs
     << " ms (14-core workstation). Here: " << R.setup.at("threads").get<int>() << " threads.\n\n";
}

void domain_table(std::ostream& md, const Results& R) {
  md << "## Convergence domain (clean)\n\n"
     << "At " << R.setup.at("sweep_image_size").get<int>() << " px (the sweeps run hundreds of servoing runs).\n\n";
  for (const std::string& fam : R.dom_families) {
    md << "| " << fam << ": method |";
    for (const auto& [tm, rd] : R.levels) md << " " << tm << " m / " << rd << "° |";
    md << "\n|---|";
    for (std::size_t k = 0; k < R.levels.size(); ++k) md << "---|";
    md << "\n";
    if (const auto it = R.dom_rate.find(fam); it != R.dom_rate.end())
      for (const auto& [m, v] : it->second) {
        md << "| " << m << " |";
        for (const double x : v) md << " " << pct(x) << "% |";
        md << "\n";
      }
    md << "\n";
  }
  md << R.per_level << " random initial poses per level (seed " << R.setup.at("seed").get<std::uint64_t>()
     << "): the camera displaced by the level's "
     << "distance in a random direction (at least 0.45 m from the plane), aimed at the reference view's centre, "
     << "rolled about its optical axis by the level's angle (random sign) and tilted by min(angle / 4, 5°) about a "
     << "random axis; the last level is a rotation alone.\n\n";
}

void noise_table(std::ostream& md, const Results& R) {
  md << "## Noise sweep (vehicle, 0.4 m + " << R.rotations.front() << "°)\n\n"
     << R.noise_seeds << " runs per level with independent noise seeds (noise mean 0.05): success rate (the one "
     << "definition), and the median final error of the runs that succeeded.\n\n| method |";
  for (const double v : R.vars) md << " var " << v << " |";
  md << "\n|---|";
  for (std::size_t k = 0; k < R.vars.size(); ++k) md << "---|";
  md << "\n";
  for (const auto& [m, v] : R.noise_err) {
    md << "| " << m << " |";
    for (std::size_t k = 0; k < v.size(); ++k) {
      char b[48];
      if (std::isnan(v[k]))
        std::snprintf(b, sizeof b, " **0%%** |");
      else
        std::snprintf(b, sizeof b, " %d%%, %.2f mm |", pct(R.noise_rate.at(m)[k]), v[k]);
      md << b;
    }
    md << "\n";
  }
}

void visp_table(std::ostream& md, const Results& R) {
  md << "\n## ViSP's example scenario, msvs beside ViSP 3.5\n\n"
     << "Klimt on ViSP's plane, ViSP's camera (320x240, px = 870), from ViSP's own start and from large "
        "displacements (the --init convention: the start camera in the desired camera's frame). ViSP 3.5 runs its "
        "own servo (vpImageSimulator, its LM law, its SSE stop, at most 1500 iterations); msvs runs ViSP's law "
        "rebuilt on msvs' parts, its own law alone, and its full pipeline. Each cell: iterations to the stop (the "
        "stop rule), the final error; success by the one definition at 1 cm / 1°.\n\n"
     << "| start | ViSP 3.5 | msvs, ViSP's law | msvs' law alone | msvs' full pipeline |\n|---|---|---|---|---|\n";
  for (const auto& pose : R.visp) {
    const std::string init = pose.at("init").get<std::string>();
    md << "| " << (init.empty() ? std::string("ViSP's own") : "`" + init + "`") << " |";
    for (const char* k : {"visp", "msvs_visp_law", "msvs_law", "msvs_pipeline"}) {
      if (!pose.contains(k)) {
        md << " - |";
        continue;
      }
      const auto& v = pose.at(k);
      char b[160];
      std::snprintf(b, sizeof b, " %s%d it (%s), %.3f mm, %.4f°%s |",
                    v.at("converged").get<bool>() ? "" : "**no**: ", v.at("iterations").get<int>(),
                    v.at("stop_rule").get<std::string>().c_str(), v.at("final_translation_error_mm").get<double>(),
                    v.at("final_rotation_error_deg").get<double>(), "");
      md << b;
    }
    md << "\n";
  }
  md << "\nEach number repeats alone:";
  if (!R.visp.empty()) {
    const auto& last = R.visp.back();
    for (const char* k : {"visp", "msvs_visp_law", "msvs_law", "msvs_pipeline"})
      if (last.contains(k)) md << " `" << last.at(k).at("command").get<std::string>() << "`;";
  }
  md << " (the last start's commands; the others differ by `--init`).\n";
}

void sweeps(std::ostream& md, const Results& R) {
  if (!R.dom_rate.empty()) domain_table(md, R);
  if (!R.noise_err.empty()) noise_table(md, R);
  if (!R.visp.empty()) visp_table(md, R);
}

// Discussion of the reproduction: every sentence is chosen by the counts.
void discuss_reproduction(std::ostream& md, const Results& R) {
  int k[2][4] = {}, n[2][4] = {};  // [noisy][method], the full pipeline
  for (const Row& r : R.repro)
    for (int mi = 0; mi < 4; ++mi)
      if (r.pipeline == "full" && r.method == kMethods[mi]) {
        ++n[r.noise_var > 0][mi];
        k[r.noise_var > 0][mi] += r.converged ? 1 : 0;
      }
  md << "- The full pipeline, by the one definition: clean lb " << k[0][0] << "/" << n[0][0] << ", ps " << k[0][1]
     << "/" << n[0][1] << ", mean " << k[0][2] << "/" << n[0][2] << ", pca " << k[0][3] << "/" << n[0][3]
     << "; with the paper's noise lb " << k[1][0] << "/" << n[1][0] << ", ps " << k[1][1] << "/" << n[1][1] << ", mean "
     << k[1][2] << "/" << n[1][2] << ", pca " << k[1][3] << "/" << n[1][3] << ". ";
  if (k[1][0] > k[1][1])
    md << "Against the paper's baseline learned fusion wins where noise matters: Pixel Selection picks, per pixel, "
          "the band with the strongest gradient, and with noise that is the noisiest band.";
  else if (k[1][0] == k[1][1])
    md << "Against Pixel Selection it is a tie on success; compare final errors and jitter above.";
  else
    md << "Here Pixel Selection did better than learned fusion; see the per-run tables for where.";
  const int best_simple = std::max(k[1][2], k[1][3]);
  if (best_simple >= k[1][0])
    md << " The band mean or PCA did as well (" << best_simple
       << "): averaging 10 bands with independent noise is itself a strong denoiser, so the encoder's margin is "
          "over Pixel Selection, not over every fusion.";
  md << "\n- The iteration counts of the full pipeline are not the paper's quantity: its registration and tracking "
        "phases bring the camera within the DVS law's basin in a number of iterations set by the rotation, and its "
        "noisy runs end by the noise-floor rule about 50 iterations after they settle. The pure-law rows (dvs, "
        "paper) are the paper's quantity: its law alone from the start.\n";
}

// Discussion of the sweeps: does the success rate fall with the displacement, with the noise?
void discuss_domain(std::ostream& md, const Results& R) {
  for (const std::string& fam : R.dom_families) {
    const auto it = R.dom_rate.find(fam);
    md << "- Convergence domain (" << fam << ", clean), success at the smallest and the largest displacement:"
       << (it == R.dom_rate.end() ? std::string() : first_last_rates(it->second)) << ".\n";
  }
  const auto rate_of = [&](const std::string& fam) -> const std::vector<double>* {
    const auto f = R.dom_rate.find(fam);
    if (f == R.dom_rate.end()) return nullptr;
    const auto m = f->second.find("lb");
    return m == f->second.end() || m->second.empty() ? nullptr : &m->second;
  };
  if (rate_of("forest") != nullptr && rate_of("vehicle") != nullptr) {
    const double f0 = rate_of("forest")->front(), v0 = rate_of("vehicle")->front();
    md << "  Forest against vehicle at the smallest displacement, learned fusion: " << pct(f0) << "% vs " << pct(v0)
       << "%. "
       << (f0 + 1e-9 < v0 ? "Forest's basin is smaller. Its texture is mostly vertical trunks of similar width (nearly "
                            "invariant along y, repeating along x); plausibly its cost has neighbouring minima about "
                            "a trunk spacing apart, which the paper's 0.4 m (a 1.5x scale change) starts beyond. "
                          : "Forest's failures from the paper's disturbance are then its size, not a lost basin. ")
       << "\n";
  }
  double worst = 1;
  for (const auto& [fam, rates] : R.dom_rate)
    if (rates.count("lb") != 0)
      for (const double v : rates.at("lb")) worst = std::min(worst, v);
  if (worst >= 0.95)
    md << "  Learned fusion succeeds in at least " << pct(worst)
       << "% of the runs at every level: the global registration and the tracking phase carry the camera into "
          "the photometric law's basin from every start where the reference is in view.\n";
  else
    md << "  Learned fusion's worst level: " << pct(worst)
       << "% (the per-run results in results.json say where the registration or the tracking lost the "
          "reference).\n";
}

void discuss_noise(std::ostream& md, const Results& R) {
  md << "- Noise sweep (vehicle, " << R.noise_seeds << " noise seeds per level), success at variance " << R.vars.front()
     << " and " << R.vars.back() << ":" << first_last_rates(R.noise_rate) << ".";
  if (R.noise_rate.count("lb") != 0 && R.noise_rate.count("ps") != 0) {
    double lb = 0, ps = 0;
    for (const double v : R.noise_rate.at("lb")) lb += v;
    for (const double v : R.noise_rate.at("ps")) ps += v;
    const double nv = static_cast<double>(R.vars.size());
    md << (lb > ps   ? " Over the sweep learned fusion succeeds more often than Pixel Selection"
           : lb < ps ? " Over the sweep Pixel Selection succeeds more often than learned fusion"
                     : " Over the sweep learned fusion and Pixel Selection succeed equally often")
       << " (" << pct(lb / nv) << "% vs " << pct(ps / nv) << "% of the runs).";
  }
  md << "\n";
}

void discuss_sweeps(std::ostream& md, const Results& R) {
  if (!R.dom_rate.empty()) discuss_domain(md, R);
  if (!R.noise_rate.empty()) discuss_noise(md, R);
}

}  // namespace

// The illumination section (absent from results written before it existed).
struct IllumCell {
  int ok = 0, n = 0;
  std::vector<double> t_mm;
};

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

void illumination(std::ostream& md, const nlohmann::json& J) {
  if (!J.contains("illumination")) return;
  const auto& s = J.at("setup").at("illumination");
  const auto comps = s.at("photometric").get<std::vector<std::string>>();
  const auto methods = s.at("methods").get<std::vector<std::string>>();
  const auto noises = s.at("noises").get<std::vector<std::string>>();
  const auto families = s.at("families").get<std::vector<std::string>>();
  md << "## Illumination (the reference under " << s.at("reference").get<std::string>()
     << ", the run under another light)\n\n"
     << "From the default scenario's start (its plane: the shadow covers 30 % of it), at "
     << J.at("setup").at("sweep_image_size").get<int>() << " px, on " << families.size() << " scene famil"
     << (families.size() == 1 ? "y" : "ies") << ". Noise: `clean`, `paper` (N(0.05, 0.020) per band "
     << "and frame) or `sensor` (the photon-counting sensor `" << s.at("sensor").get<std::string>()
     << "`: per-band sensitivity, shot and read noise). Compensation of the photometric law: `none` (brightness "
     << "constancy), `normalised` (a gain and bias per frame), `local` (a gain and bias field). A cell: runs within "
     << "1 cm and 1 degree of the goal (ground truth) out of the families, and the median final error.\n\n";
  // light -> noise -> method -> comp
  std::map<std::string, std::map<std::string, std::map<std::string, std::map<std::string, IllumCell>>>> cells;
  std::map<std::string, std::map<std::string, IllumCell>> total;  // method -> comp
  std::vector<std::string> lights;
  for (const auto& l : s.at("lights")) lights.push_back(l.at("name").get<std::string>());
  for (const auto& j : J.at("illumination")) {
    const Row r = row_from_json(j);
    IllumCell& c = cells[j.at("light").get<std::string>()][j.at("noise").get<std::string>()][r.method]
                        [j.at("photometric").get<std::string>()];
    IllumCell& t = total[r.method][j.at("photometric").get<std::string>()];
    for (IllumCell* x : {&c, &t}) {
      x->ok += r.converged ? 1 : 0;
      ++x->n;
      x->t_mm.push_back(r.t_mm);
    }
  }
  md << "| method |";
  for (const auto& c : comps) md << " " << c << " |";
  md << "\n|---|";
  for (std::size_t k = 0; k < comps.size(); ++k) md << "---|";
  md << "\n";
  for (const auto& m : methods) {
    md << "| " << m << " |";
    for (const auto& c : comps) {
      const IllumCell& x = total[m][c];
      md << " " << x.ok << "/" << x.n << " |";
    }
    md << "\n";
  }
  md << "\nEvery case:\n\n| run light | noise | method |";
  for (const auto& c : comps) md << " " << c << " |";
  md << "\n|---|---|---|";
  for (std::size_t k = 0; k < comps.size(); ++k) md << "---|";
  md << "\n";
  for (const auto& l : lights)
    for (const auto& nz : noises)
      for (const auto& m : methods) {
        md << "| " << l << " | " << nz << " | " << m << " |";
        for (const auto& c : comps) {
          const IllumCell& x = cells[l][nz][m][c];
          char b[64];
          std::snprintf(b, sizeof b, " %s%d/%d, %.1f mm%s |", x.ok == x.n ? "" : "**", x.ok, x.n, median(x.t_mm),
                        x.ok == x.n ? "" : "**");
          md << b;
        }
        md << "\n";
      }
  // Which method and compensation converge in every case.
  std::vector<std::string> all;
  for (const auto& m : methods)
    for (const auto& c : comps)
      if (total[m][c].n > 0 && total[m][c].ok == total[m][c].n) all.push_back(m + " + " + c);
  md << "\nConverged in every illumination case: ";
  if (all.empty()) md << "no method and compensation";
  for (std::size_t k = 0; k < all.size(); ++k) md << (k ? ", " : "") << all[k];
  md << ".\n\n";
}

Result<std::string> format_report(const nlohmann::json& J) {
  try {
    const Results R = read_results(J);
    if (R.rotations.empty() || R.vars.empty()) return bad_input("results: empty rotations_deg or noise_variances");
    std::ostringstream md;
    header(md, R, J.at("elapsed_s").get<double>());
    const bool repro = J.contains("reproduce"), domain = J.contains("domain"), noise = J.contains("noise_sweep");
    if (repro) reproduction(md, R);
    figures_and_timing(md, R);
    sweeps(md, R);
    illumination(md, J);
    if (repro || domain || noise) md << "\n## Discussion\n\n";
    if (repro) discuss_reproduction(md, R);
    if (domain || noise) discuss_sweeps(md, R);
    return md.str();
  } catch (const nlohmann::json::exception& e) {
    return bad_input(std::string("results: ") + e.what());
  }
}

int run_report(const std::string& dir) {
  const std::string in = dir + "/results.json";
  std::ifstream f(in);
  if (!f) {
    std::fprintf(stderr, "msvs-lab report: cannot open '%s'\n", in.c_str());
    return 3;
  }
  const nlohmann::json J = nlohmann::json::parse(f, nullptr, false);
  if (J.is_discarded()) {
    std::fprintf(stderr, "msvs-lab report: '%s' is not JSON\n", in.c_str());
    return 2;
  }
  auto md = format_report(J);
  if (!md) {
    std::fprintf(stderr, "msvs-lab report: %s: %s\n", in.c_str(), md.error().message.c_str());
    return exit_code(md.error());
  }
  const std::string out = dir + "/report.md";
  std::ofstream o(out);
  o << md.value();
  if (!o) {
    std::fprintf(stderr, "msvs-lab report: cannot write '%s'\n", out.c_str());
    return 3;
  }
  std::printf("report: wrote %s from %s\n", out.c_str(), in.c_str());
  return 0;
}

}  // namespace msvs::lab
