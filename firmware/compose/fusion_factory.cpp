#include "fusion_factory.hpp"

#include <fstream>
#include <iterator>
#include <vector>

#include <filesystem>

#include "msvs/fusion/embedded_models.hpp"

namespace msvs {

Result<EncoderWeights> load_weights_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return bad_input(path + ": cannot open weights file");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return parse_weights(bytes, path);
}

Result<EncoderWeights> embedded_weights(EncoderKind kind) {
  const auto bytes = kind == EncoderKind::kImage   ? embedded_encoder_image()
                     : kind == EncoderKind::kGradX ? embedded_encoder_gradx()
                                                   : embedded_encoder_grady();
  const char* name = kind == EncoderKind::kImage ? "image" : kind == EncoderKind::kGradX ? "gradx" : "grady";
  if (bytes.empty()) return bad_input(std::string("no embedded ") + name + " encoder in this build: give --weights");
  return parse_weights(bytes, std::string("embedded ") + name + " encoder");
}

Result<EncoderEngine> parse_engine(const std::string& engine) {
  if (engine == "auto" || engine.empty()) return EncoderEngine::kAuto;
  if (engine == "float") return EncoderEngine::kFloat;
  if (engine == "fixed") return EncoderEngine::kFixed;
  return bad_input("unknown encoder engine '" + engine + "' (expected auto, float or fixed)");
}

Result<std::unique_ptr<Fusion>> compose_fusion(const std::string& method, const std::string& weights,
                                               const std::string& engine) {
  if (method != "lb") return make_fusion(method);
  auto e = parse_engine(engine);
  if (!e) return e.error();
  auto w = weights.empty() ? embedded_weights(EncoderKind::kImage) : load_weights_file(weights);
  if (!w) return w.error();
  auto f = LearnedFusion::create(w.value(), *e);
  if (!f) return f.error();
  return std::unique_ptr<Fusion>(std::move(f.value()));
}

Result<std::unique_ptr<GradientEncoders>> compose_gradient_encoders(const std::string& weights,
                                                                    const std::string& engine) {
  auto e = parse_engine(engine);
  if (!e) return e.error();
  Result<EncoderWeights> gx = bad_input("");
  Result<EncoderWeights> gy = bad_input("");
  if (weights.empty()) {
    gx = embedded_weights(EncoderKind::kGradX);
    gy = embedded_weights(EncoderKind::kGradY);
  } else {
    const std::filesystem::path p(weights);
    const std::string stem = (p.parent_path() / p.stem()).string();
    const std::string base =
        stem.size() > 6 && stem.substr(stem.size() - 6) == "_image" ? stem.substr(0, stem.size() - 6) : stem;
    gx = load_weights_file(base + "_gradx.msvsw");
    gy = load_weights_file(base + "_grady.msvsw");
  }
  if (!gx) return gx.error();
  if (!gy) return gy.error();
  return GradientEncoders::create(gx.value(), gy.value(), *e);
}

}  // namespace msvs
