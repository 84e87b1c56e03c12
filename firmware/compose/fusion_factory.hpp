// Builds the fusion stage from a method name and an optional weights file: the learned encoder
// comes from --weights or from the model compiled into the binary.
#pragma once

#include <memory>
#include <string>

#include "msvs/fusion/encoder.hpp"
#include "msvs/fusion/fusion.hpp"

namespace msvs {

// engine: "auto" (fixed-point when the weights are calibrated), "float" or "fixed".
Result<std::unique_ptr<Fusion>> compose_fusion(const std::string& method, const std::string& weights,
                                               const std::string& engine = "auto");
// The two gradient encoders (embedded, or "<stem>_gradx.msvsw"/"<stem>_grady.msvsw" next to --weights).
Result<std::unique_ptr<GradientEncoders>> compose_gradient_encoders(const std::string& weights,
                                                                    const std::string& engine = "auto");
Result<EncoderEngine> parse_engine(const std::string& engine);
Result<EncoderWeights> embedded_weights(EncoderKind kind);
// An encoder weights file from disk (the format and its checks are fusion/weights'; the composition
// reads the bytes: drivers do not link fusion).
Result<EncoderWeights> load_weights_file(const std::string& path);

}  // namespace msvs
