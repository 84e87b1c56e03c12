// Helpers of the libFuzzer targets: the input as a file (for readers that take a path).
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>

namespace msvs::fuzz {

// A per-process scratch path under /dev/shm (tmpfs: no disk traffic at 10^5 inputs per second).
inline std::string scratch(const char* suffix) { return "/dev/shm/msvs-fuzz-" + std::to_string(::getpid()) + suffix; }

inline void write_file(const std::string& path, const std::uint8_t* data, std::size_t size) {
  if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
    if (size > 0) (void)std::fwrite(data, 1, size, f);
    std::fclose(f);
  }
}

}  // namespace msvs::fuzz
