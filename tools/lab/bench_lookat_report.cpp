// The look-at benchmark's report and figure, generated from its results.json alone.
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "msvs/drivers/sim_outcome.hpp"
#include "msvs/hal/status.hpp"
#include "plot.hpp"

namespace msvs::lab {
namespace {

using Runs = std::vector<const nlohmann::json*>;

template <typename F>
Runs select(const nlohmann::json& J, F&& keep) {
  Runs out;
  for (const auto& r : J.at("runs"))
    if (keep(r)) out.push_back(&r);
  return out;
}

int count(const Runs& rs, const char* key) {
  int k = 0;
  for (const auto* r : rs) k += r->at(key).get<bool>() ? 1 : 0;
  return k;
}

std::string rate(const Runs& rs, const char* key) {
  if (rs.empty()) return "-";
  const int k = count(rs, key), n = static_cast<int>(rs.size());
  const auto [lo, hi] = wilson_interval(k, n);
  char b[96];
  std::snprintf(b, sizeof b, "%d/%d = %.1f %% (%.1f-%.1f)", k, n, 100.0 * k / n, 100 * lo, 100 * hi);
  return b;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double x = q * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(x);
  return i + 1 < v.size() ? v[i] + (x - static_cast<double>(i)) * (v[i + 1] - v[i]) : v[i];
}

std::vector<double> values(const Runs& rs, const char* key) {
  std::vector<double> v;
  for (const auto* r : rs) v.push_back(r->at(key).get<double>());
  return v;
}

std::string label(const nlohmann::json& r) {
  const std::string p = r.at("pipeline").get<std::string>(), m = r.at("method").get<std::string>();
  return p == "full" ? m : p == "dvs" ? "msvs DVS alone (" + m + ")" : "ViSP 3.5 (grey = band mean)";
}

void header(std::ostringstream& md, const nlohmann::json& J) {
  const auto& s = J.at("setup");
  const auto& cam = s.at("camera");
  md << "# The look-at benchmark" << (s.at("quick").get<bool>() ? " (quick slice)" : "") << "\n\n"
     << "Generated from `results.json` (" << J.at("runs").size() << " runs, "
     << static_cast<int>(J.at("elapsed_s").get<double>())
     << " s of run time summed over the shards) by `msvs-lab bench report`; every run repeats with the command in "
        "its record. The protocol (docs/bench-lookat.md): the starts of Felton and Marchand's latent-space servoing "
        "benchmark (desired camera "
     << s.at("plane_distance_m").get<double>()
     << " m from the plane; starts within +-0.6, +-0.6, +-0.15 m looking "
        "at a point on one of 4 circles, rolled over the set's range), camera "
     << cam.at("width").get<int>() << "x" << cam.at("height").get<int>() << " at " << cam.at("focal_px").get<double>()
     << " px, the plane " << s.at("plane_side_m").get<double>()
     << " m square (every start's view on it), start i on "
        "family i mod 4. Clean: the run under the reference's light, no noise. Perturbed (`--perturb SEED`, drawn per "
        "start): the run's light (exposure x0.5-x2, 4000-10000 K), 1-3 occluders of another material (5-20 % of the "
        "view each) in the run only, a defocus blur of 0-2 px, the paper's noise N(0.05, 0.020) per band and frame.\n\n"
     << "Success (the one definition): the run's own stop rule fired and the ground truth ended within "
     << s.at("tolerance").at("translation_mm").get<double>() << " mm and "
     << s.at("tolerance").at("rotation_deg").get<double>() << " degree (ART-VS's); also at "
     << s.at("loose_tolerance").at("translation_mm").get<double>() << " mm / "
     << s.at("loose_tolerance").at("rotation_deg").get<double>() << " degree. At most "
     << s.at("max_iterations").get<int>() << " iterations. Rates with their 95 % Wilson interval.\n\n";
}

void success_table(std::ostringstream& md, const nlohmann::json& J) {
  const auto& s = J.at("setup");
  md << "## Success\n\n| set | condition | method | within 1 mm / 0.1° | within 1 cm / 1° | iterations median, p90 | "
        "wall s "
        "median, p90 |\n|---|---|---|---|---|---|---|\n";
  std::vector<std::string> labels;
  for (const auto& r : J.at("runs"))
    if (std::find(labels.begin(), labels.end(), label(r)) == labels.end()) labels.push_back(label(r));
  for (const int roll : s.at("rolls").get<std::vector<int>>())
    for (const std::string& cond : s.at("conditions").get<std::vector<std::string>>())
      for (const std::string& l : labels) {
        const Runs rs = select(J, [&](const auto& r) {
          return r.at("roll_max_deg").template get<int>() == roll && r.at("condition") == cond && label(r) == l;
        });
        if (rs.empty()) continue;
        const auto it = values(rs, "iterations"), wall = values(rs, "wall_s");
        char b[128];
        std::snprintf(b, sizeof b, "%.0f, %.0f | %.2f, %.2f", quantile(it, 0.5), quantile(it, 0.9), quantile(wall, 0.5),
                      quantile(wall, 0.9));
        md << "| +-" << roll << "° | " << cond << " | " << l << " | " << rate(rs, "success") << " | "
           << rate(rs, "success_1cm") << " | " << b << " |\n";
      }
  md << "\nThe published figures on this start distribution, for comparison (their own renders and scenes, on a "
        "GPU): ART-VS 95.4 % of 500 perturbed starts, ViT-VS 76.6 % (quoted).\n\n";
}

void family_table(std::ostringstream& md, const nlohmann::json& J) {
  const auto& s = J.at("setup");
  md << "## Per family (within 1 mm / 0.1°)\n\n| set | condition | method | vehicle | forest | rocks | field |\n"
        "|---|---|---|---|---|---|---|\n";
  for (const int roll : s.at("rolls").get<std::vector<int>>())
    for (const std::string& cond : s.at("conditions").get<std::vector<std::string>>())
      for (const std::string& m : s.at("methods").get<std::vector<std::string>>()) {
        md << "| +-" << roll << "° | " << cond << " | " << m << " |";
        for (const char* fam : {"vehicle", "forest", "rocks", "field"}) {
          const Runs rs = select(J, [&](const auto& r) {
            return r.at("roll_max_deg").template get<int>() == roll && r.at("condition") == cond &&
                   r.at("pipeline") == "full" && r.at("method") == m && r.at("family") == fam;
          });
          md << " "
             << (rs.empty() ? std::string("-") : std::to_string(count(rs, "success")) + "/" + std::to_string(rs.size()))
             << " |";
        }
        md << "\n";
      }
  md << "\n";
}

void stop_table(std::ostringstream& md, const nlohmann::json& J) {
  std::map<std::string, std::map<std::string, int>> n;
  std::vector<std::string> rules;
  for (const auto& r : J.at("runs")) {
    const std::string key = label(r) + " / " + r.at("condition").get<std::string>();
    const std::string rule = r.at("stop_rule").get<std::string>();
    ++n[key][rule];
    if (std::find(rules.begin(), rules.end(), rule) == rules.end()) rules.push_back(rule);
  }
  std::sort(rules.begin(), rules.end());
  md << "## How the runs stopped (both sets)\n\n| method / condition |";
  for (const auto& k : rules) md << " " << k << " |";
  md << "\n|---|";
  for (std::size_t k = 0; k < rules.size(); ++k) md << "---|";
  md << "\n";
  for (const auto& [key, per] : n) {
    md << "| " << key << " |";
    for (const auto& k : rules) md << " " << (per.count(k) ? per.at(k) : 0) << " |";
    md << "\n";
  }
  md << "\n";
}

void failures(std::ostringstream& md, const nlohmann::json& J) {
  const Runs rs = select(J, [](const auto& r) { return !r.at("success").template get<bool>(); });
  md << "## Failures (" << rs.size() << ")\n\nEach with its stop and the command that repeats it";
  if (rs.size() > 400) md << " (the first 400; every one is in results.json)";
  md << ".\n\n| run | set | condition | method | start | initial rotation | stop | final error | repeat |\n"
        "|---|---|---|---|---|---|---|---|---|\n";
  std::size_t shown = 0;
  for (const auto* r : rs) {
    if (++shown > 400) break;
    char b[256];
    std::snprintf(b, sizeof b, "| %d | +-%d° | %s | %s | %d (%s) | %.0f° | %s | %.2f mm, %.3f° |",
                  r->at("id").get<int>(), r->at("roll_max_deg").get<int>(),
                  r->at("condition").get<std::string>().c_str(), label(*r).c_str(), r->at("start_index").get<int>(),
                  r->at("family").get<std::string>().c_str(), r->at("initial_rotation_deg").get<double>(),
                  r->at("stop_rule").get<std::string>().c_str(), r->at("final_translation_error_mm").get<double>(),
                  r->at("final_rotation_error_deg").get<double>());
    md << b << " `" << r->at("command").get<std::string>() << "` |\n";
  }
  md << "\n";
}

}  // namespace

Result<std::string> lookat_report(const nlohmann::json& J) {
  try {
    std::ostringstream md;
    header(md, J);
    success_table(md, J);
    family_table(md, J);
    stop_table(md, J);
    md << "![success against the initial rotation and translation](success.png)\n\n";
    failures(md, J);
    return md.str();
  } catch (const nlohmann::json::exception& e) {
    return bad_input(std::string("results: ") + e.what());
  }
}

// Success (1 mm / 0.1 degree) per bin of the initial rotation and of the initial translation, each
// method, clean and perturbed, both sets together.
Status lookat_figure(const nlohmann::json& J, const std::string& path) {
  try {
    const std::vector<double> rot_edges{0, 30, 60, 90, 120, 150, 181};
    const std::vector<double> t_edges{0, 0.2, 0.4, 0.6, 0.8, 1.0};
    std::vector<Panel> panels;
    for (const std::string& cond : J.at("setup").at("conditions").get<std::vector<std::string>>())
      for (const bool by_rot : {true, false}) {
        const auto& edges = by_rot ? rot_edges : t_edges;
        Panel p{"success (" + cond + ") by initial " + (by_rot ? "rotation (deg)" : "translation (m)"),
                {},
                false,
                0.0,
                1.0};
        std::map<std::string, Series> per;
        for (std::size_t b = 0; b + 1 < edges.size(); ++b) {
          std::map<std::string, std::pair<int, int>> kn;
          for (const auto& r : J.at("runs")) {
            if (r.at("condition") != cond) continue;
            const double x = r.at(by_rot ? "initial_rotation_deg" : "initial_translation_m").get<double>();
            if (x < edges[b] || x >= edges[b + 1]) continue;
            auto& c = kn[label(r)];
            c.first += r.at("success").get<bool>() ? 1 : 0;
            ++c.second;
          }
          for (const auto& [l, c] : kn) {
            auto& s = per[l];
            s.label = l;
            s.y.resize(b + 1, std::nan(""));
            s.y[b] = c.second ? static_cast<double>(c.first) / c.second : std::nan("");
          }
          char t[48];
          std::snprintf(t, sizeof t, by_rot ? "%.0f-%.0f" : "%.1f-%.1f", edges[b],
                        std::min(edges[b + 1], by_rot ? 180.0 : 1.0));
          p.x_ticks.emplace_back(t);
        }
        for (auto& [l, s] : per) {
          s.y.resize(edges.size() - 1, std::nan(""));
          p.series.push_back(s);
        }
        panels.push_back(p);
      }
    return plot_panels(path, panels, "look-at benchmark: success within 1 mm / 0.1 degree", "bin");
  } catch (const nlohmann::json::exception& e) {
    return bad_input(std::string("results: ") + e.what());
  }
}

}  // namespace msvs::lab
