// `msvs-bench registration`: the global registration's cost (control/registration.hpp) at the
// firmware's image sizes, from the starts the large-displacement tests use: the default scenario's
// plane and scene (enlarged 3x), fused by the band mean, median of repeated runs per start.
#pragma once

#include <string>

namespace msvs::bench {

struct RegistrationBenchOptions {
  int size = 512;
  int reps = 7;
  std::string json;
};

int run_registration_bench(const RegistrationBenchOptions& o);

}  // namespace msvs::bench
