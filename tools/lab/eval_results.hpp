// The evaluation's results schema, shared by the runs that write results.json and the report that
// is generated from it (msvs-lab eval, msvs-lab report).
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <limits>
#include <string>

namespace msvs::lab {

inline const char* const kFamilies[] = {"vehicle", "forest", "rocks", "field"};
inline const char* const kMethods[] = {"lb", "ps", "mean", "pca"};
// The paper's noise for its noisy experiments: N(0.05, 0.020) added to every band of every frame.
constexpr double kPaperNoiseMean = 0.05, kPaperNoiseVar = 0.020;

// The illumination section: the reference captured under 6500 K daylight, the run under another
// light (msvs/drivers/illumination.hpp specs), as the issue on robustness to light names them.
struct LightCase {
  const char* name;
  const char* spec;
};
inline constexpr const char* kIllumReference = "6500K";
inline constexpr LightCase kLights[] = {{"exposure x0.5", "6500K,exposure=0.5"},
                                        {"exposure x2", "6500K,exposure=2"},
                                        {"6500 K -> 4000 K", "4000K"},
                                        {"6500 K -> 10000 K", "10000K"},
                                        {"shadow over 30 %", "6500K,shadow=0.3"}};
// Noise of the illumination runs: none, the paper's, or the photon-counting sensor (its default).
inline constexpr const char* kSensorSpec = "toucan";

// One servoing run of the evaluation. `converged` is the one definition (drivers/sim_outcome.hpp):
// the run's own stop rule fired and the ground truth ended within the tolerance.
struct Row {
  std::string family, method;
  // full: msvs' servo (register, track, DVS); dvs: msvs' photometric law alone (--phases dvs);
  // paper: the paper's law alone (per-DoF gains 0.1 / 0.05, --law paper --phases dvs).
  std::string pipeline = "full";
  std::uint64_t seed = 1;
  double noise_var = 0;
  double rot_deg = 0;
  double t_m = 0;  // initial translation (m)
  bool converged = false;
  bool truth_within = false;
  int iterations = 0;              // to the stop
  int settle = -1;                 // the iteration from which the truth stays within (-1: none)
  int phase_iters[3] = {0, 0, 0};  // register, track, dvs
  double t_mm = 0, r_deg = 0, rmse = 0;
  double jitter_t_mm = 0, jitter_r_deg = 0;  // over the last 50 iterations
  double oscillation = 1;
  double fusion_ms = 0, control_ms = 0;
  std::string stop, stop_rule;
};

inline nlohmann::json to_json(const Row& r) {
  return {
      {"family", r.family},
      {"method", r.method},
      {"pipeline", r.pipeline},
      {"seed", r.seed},
      {"noise_var", r.noise_var},
      {"rotation_deg", r.rot_deg},
      {"translation_m", r.t_m},
      {"converged", r.converged},
      {"truth_within_tolerance", r.truth_within},
      {"iterations", r.iterations},
      {"settle_iteration", r.settle >= 0 ? nlohmann::json(r.settle) : nlohmann::json()},
      {"phase_iterations", {{"register", r.phase_iters[0]}, {"track", r.phase_iters[1]}, {"dvs", r.phase_iters[2]}}},
      {"final_translation_error_mm", r.t_mm},
      {"final_rotation_error_deg", r.r_deg},
      {"final_photometric_rmse", r.rmse},
      {"jitter_translation_mm", r.jitter_t_mm},
      {"jitter_rotation_deg", r.jitter_r_deg},
      {"oscillation", r.oscillation},
      {"fusion_ms_mean", r.fusion_ms},
      {"control_ms_mean", r.control_ms},
      {"stop_rule", r.stop_rule},
      {"stop_reason", r.stop}};
}

// A number that JSON stored as null (NaN or infinity are written so) reads back as NaN.
inline double number_or_nan(const nlohmann::json& j, const char* key) {
  const auto& v = j.at(key);
  return v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>();
}

// Throws nlohmann::json::exception on a missing or mistyped field (the report names it).
inline Row row_from_json(const nlohmann::json& j) {
  Row r;
  r.family = j.at("family").get<std::string>();
  r.method = j.at("method").get<std::string>();
  r.pipeline = j.at("pipeline").get<std::string>();
  r.seed = j.at("seed").get<std::uint64_t>();
  r.noise_var = number_or_nan(j, "noise_var");
  r.rot_deg = number_or_nan(j, "rotation_deg");
  r.t_m = number_or_nan(j, "translation_m");
  r.converged = j.at("converged").get<bool>();
  r.truth_within = j.at("truth_within_tolerance").get<bool>();
  r.iterations = j.at("iterations").get<int>();
  const auto& settle = j.at("settle_iteration");
  r.settle = settle.is_null() ? -1 : settle.get<int>();
  const auto& pi = j.at("phase_iterations");
  r.phase_iters[0] = pi.at("register").get<int>();
  r.phase_iters[1] = pi.at("track").get<int>();
  r.phase_iters[2] = pi.at("dvs").get<int>();
  r.t_mm = number_or_nan(j, "final_translation_error_mm");
  r.r_deg = number_or_nan(j, "final_rotation_error_deg");
  r.rmse = number_or_nan(j, "final_photometric_rmse");
  r.jitter_t_mm = number_or_nan(j, "jitter_translation_mm");
  r.jitter_r_deg = number_or_nan(j, "jitter_rotation_deg");
  r.oscillation = number_or_nan(j, "oscillation");
  r.fusion_ms = number_or_nan(j, "fusion_ms_mean");
  r.control_ms = number_or_nan(j, "control_ms_mean");
  r.stop_rule = j.at("stop_rule").get<std::string>();
  r.stop = j.at("stop_reason").get<std::string>();
  return r;
}

}  // namespace msvs::lab
