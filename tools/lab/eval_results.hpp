// The evaluation's results schema, shared by the runs that write results.json and the report that
// is generated from it (msvs-lab eval, msvs-lab report).
#pragma once

#include <nlohmann/json.hpp>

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

// One servoing run of the evaluation.
struct Row {
  std::string family, method;
  double noise_var = 0;
  double rot_deg = 0;
  double t_m = 0;  // initial translation (m)
  bool converged = false;
  int iterations = 0;
  double t_mm = 0, r_deg = 0, rmse = 0;
  double oscillation = 1;
  double fusion_ms = 0, control_ms = 0;
  std::string stop;
};

inline nlohmann::json to_json(const Row& r) {
  return {{"family", r.family},
          {"method", r.method},
          {"noise_var", r.noise_var},
          {"rotation_deg", r.rot_deg},
          {"translation_m", r.t_m},
          {"converged", r.converged},
          {"iterations", r.iterations},
          {"final_translation_error_mm", r.t_mm},
          {"final_rotation_error_deg", r.r_deg},
          {"final_photometric_rmse", r.rmse},
          {"oscillation", r.oscillation},
          {"fusion_ms_mean", r.fusion_ms},
          {"control_ms_mean", r.control_ms},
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
  r.noise_var = number_or_nan(j, "noise_var");
  r.rot_deg = number_or_nan(j, "rotation_deg");
  r.t_m = number_or_nan(j, "translation_m");
  r.converged = j.at("converged").get<bool>();
  r.iterations = j.at("iterations").get<int>();
  r.t_mm = number_or_nan(j, "final_translation_error_mm");
  r.r_deg = number_or_nan(j, "final_rotation_error_deg");
  r.rmse = number_or_nan(j, "final_photometric_rmse");
  r.oscillation = number_or_nan(j, "oscillation");
  r.fusion_ms = number_or_nan(j, "fusion_ms_mean");
  r.control_ms = number_or_nan(j, "control_ms_mean");
  r.stop = j.at("stop_reason").get<std::string>();
  return r;
}

}  // namespace msvs::lab
