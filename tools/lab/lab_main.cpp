// msvs-lab: the desk companion. The same command line as msvs (same code), plus what draws.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>

#include "msvs/drivers/silios_xml.hpp"

#include "basin.hpp"
#include "bench_lookat.hpp"
#include "commands.hpp"
#include "eval.hpp"
#include "eval_report.hpp"
#include "fusion_eval.hpp"
#include "plot.hpp"
#include "quant_tools.hpp"

namespace {

// `msvs-lab eval` and its options.
CLI::App* add_eval_command(CLI::App& app, msvs::lab::EvalOptions& eo) {
  using msvs::lab::kSections;
  CLI::App* eval_cmd =
      app.add_subcommand("eval", "Reproduce and extend the paper's comparison: results.json, report.md, figures");
  eval_cmd->add_option("--out", eo.out, "Output folder")->required();
  eval_cmd->add_flag("--quick", eo.quick,
                     "Reduced version (128 px, one rotation, two noise seeds per cell, short sweeps)");
  eval_cmd->add_option("--seed", eo.seed, "Noise and pose seed");
  eval_cmd->add_option("--threads", eo.threads, "Fusion worker threads")->check(CLI::Range(1, 64));
  eval_cmd->add_option("--size", eo.size, "Reproduction image size in px (default 512; quick 128)")
      ->check(CLI::Range(64, 1024));
  eval_cmd->add_option("--sweep-size", eo.sweep_size, "Image size of the domain and noise sweeps (default 128)")
      ->check(CLI::Range(64, 1024));
  eval_cmd
      ->add_option("--sections", eo.sections,
                   "Sections to run (default all): reproduction, timing, domain, noise, visp, illumination")
      ->delimiter(',')
      ->check(CLI::IsMember(std::vector<std::string>(std::begin(kSections), std::end(kSections))));
  eval_cmd->add_option("--jobs", eo.jobs, "Simulations at a time (each with --threads fusion workers)")
      ->check(CLI::Range(1, 64));
  eval_cmd->add_flag("--quiet", eo.quiet, "No line per run");
  eval_cmd
      ->add_option("--illum-noises", eo.illum_noises,
                   "Noise models of the illumination section (default clean,paper,sensor; quick paper)")
      ->delimiter(',')
      ->check(CLI::IsMember({"clean", "paper", "sensor"}));
  return eval_cmd;
}

// `msvs-lab bench lookat|merge|report|starts`: the look-at benchmark (docs/bench-lookat.md).
struct BenchCommands {
  msvs::lab::LookatOptions lo;
  std::vector<std::string> merge_dirs;
  std::string merge_out, report_dir, starts_dir;
  CLI::App *bench = nullptr, *lookat = nullptr, *merge = nullptr, *report = nullptr, *starts = nullptr;
  void add(CLI::App& app) {
    // msvs' own `bench` (encoder) gets the benchmarks from the literature beside it.
    bench = app.get_subcommand("bench");
    lookat = bench->add_subcommand("lookat", "The look-at benchmark (or one shard of it)");
    lookat->add_option("--out", lo.out, "Output folder")->required();
    lookat->add_option("--shard", lo.shard, "K/N: the runs whose index is K-1 modulo N");
    lookat->add_flag("--quick", lo.quick, "Every 21st start of each set (the default tests)");
    lookat->add_option("--starts", lo.starts, "Only the first N starts of each set (tests)")->check(CLI::Range(1, 500));
    lookat->add_option("--only", lo.only, "Run this one run of the plan (a failure's repeat)")
        ->check(CLI::NonNegativeNumber);
    lookat->add_option("--jobs", lo.jobs, "Simulations at a time")->check(CLI::Range(1, 64));
    lookat->add_option("--threads", lo.threads, "Fusion workers per simulation")->check(CLI::Range(1, 64));
    lookat->add_option("--max-iters", lo.max_iters, "Iterations per run")->check(CLI::Range(10, 100000));
    lookat->add_option("--rolls", lo.rolls, "Roll sets (degrees)")->delimiter(',')->check(CLI::IsMember({120, 180}));
    lookat->add_option("--conditions", lo.conditions, "clean, perturbed")
        ->delimiter(',')
        ->check(CLI::IsMember({"clean", "perturbed"}));
    lookat->add_option("--methods", lo.methods, "Fusions")
        ->delimiter(',')
        ->check(CLI::IsMember({"lb", "ps", "mean", "pca", "snr"}));
    lookat->add_flag("!--no-peers", lo.peers, "Without msvs' DVS law alone and ViSP on the clean +-120 set");
    lookat->add_flag("--quiet", lo.quiet, "No progress line");
    merge = bench->add_subcommand("merge", "Join the shards' results into one results.json and its report");
    merge->add_option("DIRS", merge_dirs, "The shards' output folders")->required();
    merge->add_option("--out", merge_out, "Output folder")->required();
    report = bench->add_subcommand("report", "DIR/report.md and the figure from DIR/results.json");
    report->add_option("DIR", report_dir, "The benchmark's folder")->required();
    starts = bench->add_subcommand("starts", "Write the start sets (starts-120.csv, starts-180.csv)");
    starts->add_option("--out", starts_dir, "Output folder")->required();
  }
  // -1: none of these (msvs' own bench subcommand ran).
  [[nodiscard]] int run() const {
    if (*lookat) return msvs::lab::run_lookat(lo);
    if (*merge) return msvs::lab::run_lookat_merge(merge_dirs, merge_out);
    if (*report) return msvs::lab::run_lookat_report(report_dir);
    if (*starts) return msvs::lab::write_lookat_starts(starts_dir);
    return -1;
  }
};

}  // namespace

int main(int argc, char** argv) {
  msvs::CliExtensions ext;
  ext.program = "msvs-lab";
  ext.lab = true;
  ext.plot_sim = [](const msvs::SimResult& r, const std::string& path) { return msvs::lab::plot_sim(r, path); };
  msvs::lab::FusionEvalOptions fe;
  CLI::App* fe_cmd = nullptr;
  msvs::lab::CalibrateOptions co;
  msvs::lab::QuantReportOptions qo;
  CLI::App* cal_cmd = nullptr;
  CLI::App* qr_cmd = nullptr;
  msvs::lab::EvalOptions eo;
  CLI::App* eval_cmd = nullptr;
  std::string report_dir;
  CLI::App* report_cmd = nullptr;
  msvs::lab::BasinOptions bo;
  CLI::App* basin_cmd = nullptr;
  std::string imp_xml, imp_layout, imp_out;
  CLI::App* imp_cmd = nullptr;
  BenchCommands bench;
  ext.add_commands = [&](CLI::App& app) {
    bench.add(app);
    imp_cmd = app.add_subcommand("toucan-import",
                                 "A unit calibration file from SILIOS' per-unit characteristics XML (bands, FWHMs, "
                                 "crosstalk) on the sensor size and mosaic of a layout calibration");
    imp_cmd->add_option("--xml", imp_xml, "The unit's characteristics file (e.g. CMS22050258.xml)")->required();
    imp_cmd->add_option("--layout", imp_layout,
                        "Calibration file giving the sensor size and mosaic (default: the simulated unit's)");
    imp_cmd->add_option("--out", imp_out, "Output calibration file")->required();
    eval_cmd = add_eval_command(app, eo);
    report_cmd = app.add_subcommand("report", "Regenerate DIR/report.md from DIR/results.json of an eval");
    report_cmd->add_option("DIR", report_dir, "The eval's output folder")->required();
    basin_cmd = app.add_subcommand("basin", "The DVS law's basin of convergence on a grid of start displacements");
    basin_cmd->add_option("--out", bo.out, "Output folder")->required();
    basin_cmd->add_option("--scenes", bo.scenes, "Scene families on the default scenario, or visp");
    basin_cmd->add_option("--size", bo.size, "Image size of the default scenario")->check(CLI::Range(64, 1024));
    basin_cmd->add_option("--per-cell", bo.per_cell, "Random directions per cell")->check(CLI::Range(1, 1000));
    basin_cmd->add_option("--max-iters", bo.max_iters, "Iterations per run")->check(CLI::Range(10, 100000));
    basin_cmd->add_option("--seed", bo.seed, "Direction seed");
    basin_cmd->add_option("--translations", bo.t_cm, "Translation magnitudes (cm)");
    basin_cmd->add_option("--rotations", bo.r_deg, "Rotation magnitudes (deg)");
    fe_cmd =
        app.add_subcommand("fusion-eval", "Noise kept by each fusion on the test split; gradient encoders vs computed");
    fe_cmd->add_option("--out", fe.out, "Output folder");
    fe_cmd->add_option("--noise-mean", fe.noise_mean);
    fe_cmd->add_option("--noise-var", fe.noise_var);
    fe_cmd->add_option("--seed", fe.seed);
    fe_cmd->add_option("--size", fe.size);
    fe_cmd->add_option("--weights", fe.weights, "Weights file for lb (default: the embedded model)");
    cal_cmd = app.add_subcommand("calibrate", "Activation ranges for the fixed-point encoder from the training split");
    cal_cmd->add_option("--weights", co.weights, "Weights file (.msvsw)")->required();
    cal_cmd->add_option("--out", co.out, "Output weights file with quant.absmax")->required();
    cal_cmd->add_option("--size", co.size, "Scene size");
    qr_cmd =
        app.add_subcommand("quant-report", "Per-stage SQNR and fused-image PSNR, fixed vs float, on the test split");
    qr_cmd->add_option("--weights", qo.weights, "Calibrated weights file")->required();
    qr_cmd->add_option("--json", qo.json, "Write the report as JSON");
    qr_cmd->add_option("--size", qo.size, "Scene size");
  };
  ext.run_commands = [&](CLI::App& /*app*/) -> int {
    if (eval_cmd != nullptr && *eval_cmd) return msvs::lab::run_eval(eo);
    if (bench.bench != nullptr && *bench.bench)
      if (const int rc = bench.run(); rc >= 0) return rc;
    if (report_cmd != nullptr && *report_cmd) return msvs::lab::run_report(report_dir);
    if (basin_cmd != nullptr && *basin_cmd) return msvs::lab::run_basin(bo);
    if (imp_cmd != nullptr && *imp_cmd) {
      auto unit = msvs::load_silios_characteristics(imp_xml);
      if (!unit) {
        std::fprintf(stderr, "msvs-lab toucan-import: %s\n", unit.error().message.c_str());
        return msvs::exit_code(unit.error());
      }
      msvs::ToucanCalibration layout = msvs::simulated_toucan_calibration(512, 12);
      if (!imp_layout.empty()) {
        auto l = msvs::load_toucan_calibration(imp_layout);
        if (!l) {
          std::fprintf(stderr, "msvs-lab toucan-import: %s\n", l.error().message.c_str());
          return msvs::exit_code(l.error());
        }
        layout = std::move(l.value());
      }
      auto cal = msvs::calibration_from_silios(unit.value(), layout, imp_xml);
      if (!cal) {
        std::fprintf(stderr, "msvs-lab toucan-import: %s\n", cal.error().message.c_str());
        return msvs::exit_code(cal.error());
      }
      std::ofstream f(imp_out);
      f << "# Imported by msvs-lab toucan-import from " << imp_xml << " (" << unit->reference
        << ");\n# sensor and mosaic from "
        << (imp_layout.empty() ? std::string("the simulated unit: replace them with the camera's own") : imp_layout)
        << "\n"
        << msvs::format_toucan_calibration(cal.value());
      if (!f) {
        std::fprintf(stderr, "msvs-lab toucan-import: cannot write '%s'\n", imp_out.c_str());
        return 3;
      }
      const std::string xt =
          cal->crosstalk.empty() ? "none" : std::to_string(cal->channels) + "x" + std::to_string(cal->channels);
      std::printf("toucan-import: %s, %d bands %.0f..%.0f nm, crosstalk %s -> %s\n", cal->unit.c_str(), cal->channels,
                  cal->bands[static_cast<std::size_t>(cal->wavelength_order.front())].wavelength_nm,
                  cal->bands[static_cast<std::size_t>(cal->wavelength_order.back())].wavelength_nm, xt.c_str(),
                  imp_out.c_str());
      return 0;
    }
    if (fe_cmd != nullptr && *fe_cmd) return msvs::lab::run_fusion_eval(fe);
    if (cal_cmd != nullptr && *cal_cmd) return msvs::lab::run_calibrate(co);
    if (qr_cmd != nullptr && *qr_cmd) return msvs::lab::run_quant_report(qo);
    return -1;
  };
  return msvs::run_cli(argc, argv, ext);
}
