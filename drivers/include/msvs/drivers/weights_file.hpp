// Reading an encoder weights file from disk (the format and its checks are in fusion/weights).
#pragma once

#include <string>

#include "msvs/fusion/weights.hpp"

namespace msvs {

Result<EncoderWeights> load_weights_file(const std::string& path);

}  // namespace msvs
