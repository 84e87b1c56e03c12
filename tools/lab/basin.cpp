#include "basin.hpp"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "msvs/drivers/sim_camera.hpp"  // GaussianRng
#include "sim_runner.hpp"

namespace msvs::lab {

namespace {
Eigen::Vector3d random_unit(GaussianRng& g) {
  Eigen::Vector3d v(g.normal(), g.normal(), g.normal());
  return v / v.norm();
}
}  // namespace

int run_basin(const BasinOptions& o) {
  std::filesystem::create_directories(o.out);
  nlohmann::json J;
  J["setup"] = {{"size", o.size}, {"per_cell", o.per_cell}, {"max_iterations", o.max_iters},
                {"seed", o.seed}, {"phases", "dvs"},        {"success", "converged on ground truth (5 mm, 0.5 deg)"}};
  J["runs"] = nlohmann::json::array();
  std::ofstream md(o.out + "/basin.md");
  md << "# DVS basin of convergence\n\n"
     << "The photometric law alone (`--phases dvs`, law esm, fusion lb for the families, ps for visp) from "
     << o.per_cell << " seeded random directions of translation and rotation axis per cell; success = converged "
     << "within 5 mm and 0.5 deg of ground truth in at most " << o.max_iters << " iterations. Made by `msvs-lab basin "
     << "--size " << o.size << " --per-cell " << o.per_cell << " --out " << o.out << "`.\n";
  for (const std::string& scene : o.scenes) {
    md << "\n## "
       << (scene == "visp" ? "visp (Klimt, 320 x 240)"
                           : scene + " (default scenario, " + std::to_string(o.size) + " px)")
       << "\n\n| translation \\ rotation |";
    for (double r : o.r_deg) md << " " << r << " deg |";
    md << "\n|---|";
    for (std::size_t k = 0; k < o.r_deg.size(); ++k) md << "---|";
    md << "\n";
    for (double t : o.t_cm) {
      md << "| " << t << " cm |";
      for (double r : o.r_deg) {
        GaussianRng g(o.seed * 1000003 + static_cast<std::uint64_t>(t * 100) * 1009 +
                      static_cast<std::uint64_t>(r * 100));
        int ok = 0;
        for (int k = 0; k < o.per_cell; ++k) {
          const Eigen::Vector3d tv = random_unit(g) * t / 100, w = random_unit(g) * r;
          SimOptions so;
          so.scenario = scene == "visp" ? "visp" : "default";
          if (scene != "visp") {
            so.scene = scene;
            so.width = so.height = o.size;
          } else {
            so.fusion = "ps";
          }
          so.phases = "dvs";
          so.max_iters = o.max_iters;
          so.threads = o.threads;
          so.init = std::array<double, 6>{tv.x(), tv.y(), tv.z(), w.x(), w.y(), w.z()};
          auto res = run_sim(so);
          if (!res) {
            std::fprintf(stderr, "msvs-lab basin: %s\n", res.error().message.c_str());
            return exit_code(res.error());
          }
          ok += res->converged ? 1 : 0;
          J["runs"].push_back({{"scene", scene},
                               {"translation_cm", t},
                               {"rotation_deg", r},
                               {"init", {tv.x(), tv.y(), tv.z(), w.x(), w.y(), w.z()}},
                               {"converged", res->converged},
                               {"iterations", res->iterations}});
        }
        md << " " << (100 * ok / o.per_cell) << " % |";
        std::fprintf(stderr, "basin %s %g cm %g deg: %d/%d\n", scene.c_str(), t, r, ok, o.per_cell);
      }
      md << "\n";
    }
  }
  std::ofstream(o.out + "/basin.json") << J.dump(1) << "\n";
  std::printf("basin: wrote %s/basin.md and basin.json\n", o.out.c_str());
  return 0;
}

}  // namespace msvs::lab
