#pragma once

#include <filesystem>
#include <fstream>
#include <string>

namespace msvs::test {

inline std::string tmp_path(const std::string& name) {
  std::filesystem::create_directories(MSVS_TEST_TMP);
  return std::string(MSVS_TEST_TMP) + "/" + name;
}

inline void truncate_file(const std::string& path, std::uintmax_t size) { std::filesystem::resize_file(path, size); }

inline void flip_byte(const std::string& path, std::streamoff at) {
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekg(at);
  char c = 0;
  f.get(c);
  f.seekp(at);
  f.put(static_cast<char>(~c));
}

inline void write_text(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

}  // namespace msvs::test
