// The trained models compiled into the binaries (empty span when a model was not trained).
#pragma once

#include <cstdint>
#include <span>

namespace msvs {

std::span<const std::uint8_t> embedded_encoder_image();
std::span<const std::uint8_t> embedded_encoder_gradx();
std::span<const std::uint8_t> embedded_encoder_grady();

}  // namespace msvs
