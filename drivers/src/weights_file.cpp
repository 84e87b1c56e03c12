#include "msvs/drivers/weights_file.hpp"

#include <fstream>
#include <iterator>
#include <vector>

namespace msvs {

Result<EncoderWeights> load_weights_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return bad_input(path + ": cannot open weights file");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return parse_weights(bytes, path);
}

}  // namespace msvs
