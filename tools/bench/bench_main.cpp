// msvs-bench: host-only benchmarks over the same libraries as msvs (README, "Binaries").
#include <CLI/CLI.hpp>

#include "dvs_bench.hpp"
#include "encoder_bench.hpp"
#include "registration_bench.hpp"
#if defined(MSVS_HAVE_TORCH)
#include "torch_encoder.hpp"
#endif

int main(int argc, char** argv) {
  CLI::App app{"msvs-bench: side-by-side benchmarks (host only)", "msvs-bench"};
  app.require_subcommand(1, 1);
  msvs::bench::DvsBenchOptions d;
  auto* dvs = app.add_subcommand("dvs", "One DVS iteration (features + law): msvs vs ViSP, and ViSP's own servo run");
  dvs->add_option("--reps", d.reps, "Repetitions per timing (median)");
  dvs->add_option("--json", d.json, "Write the numbers as JSON");
  dvs->add_option("--klimt", d.klimt, "Klimt.pgm (default: Debian's visp-images-data)");
  dvs->add_option("--init", d.init, "ViSP's servo from this start: \"tx ty tz rx ry rz\" (msvs sim's --init, cdMc)");
  dvs->add_option("--max-iters", d.max_iters, "ViSP's servo: the iteration cap (its example: 400)")
      ->check(CLI::Range(2, 100000));
  dvs->add_flag("--servo-only", d.servo_only, "ViSP's servo run alone, no timings");
  msvs::EncoderBenchOptions eo;
  auto* enc = app.add_subcommand("encoder", "The fusion encoder: float, fixed-point and LibTorch side by side");
  enc->add_option("--size", eo.size, "Frame size S (S x S x 10)");
  enc->add_option("--threads", eo.threads, "Threads for every engine");
  enc->add_option("--reps", eo.reps, "Repetitions (median)");
  enc->add_option("--json", eo.json, "Write the numbers as JSON (contract format)");
  msvs::bench::RegistrationBenchOptions ro;
  auto* reg = app.add_subcommand("registration", "Global registration (Fourier-Mellin + ESM) from large starts");
  reg->add_option("--size", ro.size, "Image size S (S x S)");
  reg->add_option("--reps", ro.reps, "Repetitions (median)");
  reg->add_option("--json", ro.json, "Write the numbers as JSON");
  CLI11_PARSE(app, argc, argv);
  if (*reg) return msvs::bench::run_registration_bench(ro);
  if (*dvs) return msvs::bench::run_dvs_bench(d);
  if (*enc) {
#if defined(MSVS_HAVE_TORCH)
    return msvs::run_encoder_bench(eo, &msvs::bench::torch_encoder_ms);
#else
    return msvs::run_encoder_bench(eo, {});
#endif
  }
  return 2;
}
