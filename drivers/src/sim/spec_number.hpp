// A whole-string finite number, for the simulator's "key=value" specs (illumination, sensor).
#pragma once

#include <cmath>
#include <cstdlib>
#include <string>

namespace msvs::detail {

inline bool spec_number(const std::string& s, double& out) {
  char* end = nullptr;
  out = std::strtod(s.c_str(), &end);
  return !s.empty() && end != nullptr && *end == '\0' && std::isfinite(out);
}

}  // namespace msvs::detail
