// msvs-lab: the desk companion. The same command line as msvs (same code), plus what draws.
#include <CLI/CLI.hpp>

#include "commands.hpp"
#include "eval.hpp"
#include "fusion_eval.hpp"
#include "plot.hpp"
#include "quant_tools.hpp"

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
  ext.add_commands = [&](CLI::App& app) {
    eval_cmd =
        app.add_subcommand("eval", "Reproduce and extend the paper's comparison: results.json, report.md, figures");
    eval_cmd->add_option("--out", eo.out, "Output folder")->required();
    eval_cmd->add_flag("--quick", eo.quick, "Reduced version (128 px, one rotation, short sweeps)");
    eval_cmd->add_option("--seed", eo.seed, "Noise and pose seed");
    eval_cmd->add_option("--threads", eo.threads, "Fusion worker threads")->check(CLI::Range(1, 64));
    fe_cmd =
        app.add_subcommand("fusion-eval", "Noise kept by each fusion on the test split; gradient encoders vs computed");
    fe_cmd->add_option("--out", fe.out, "Output folder");
    fe_cmd->add_option("--noise-mean", fe.noise_mean);
    fe_cmd->add_option("--noise-var", fe.noise_var);
    fe_cmd->add_option("--seed", fe.seed);
    fe_cmd->add_option("--size", fe.size);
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
    if (fe_cmd != nullptr && *fe_cmd) return msvs::lab::run_fusion_eval(fe);
    if (cal_cmd != nullptr && *cal_cmd) return msvs::lab::run_calibrate(co);
    if (qr_cmd != nullptr && *qr_cmd) return msvs::lab::run_quant_report(qo);
    return -1;
  };
  return msvs::run_cli(argc, argv, ext);
}
