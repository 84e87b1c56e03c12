#include "msvs/fusion/weights.hpp"

#include <array>
#include <cmath>
#include <cstring>

namespace msvs {

namespace {

constexpr std::array<std::uint8_t, 8> kMagic = {'M', 'S', 'V', 'S', 'E', 'N', 'C', 0x1A};

// CRC-32 (IEEE 802.3, reflected, poly 0xEDB88320). Ten lines by hand keep fusion/ free of zlib.
constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1U) != 0 ? 0xEDB88320U ^ (c >> 1U) : c >> 1U;
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_crc_table();

class Writer {
 public:
  std::vector<std::uint8_t> b;
  template <typename T>
  void put(T v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);  // NOLINT: little-endian hosts only
    b.insert(b.end(), p, p + sizeof v);
  }
  void put_bytes(const void* p, std::size_t n) {
    const auto* q = static_cast<const std::uint8_t*>(p);
    b.insert(b.end(), q, q + n);
  }
};

class Reader {
 public:
  Reader(std::span<const std::uint8_t> b, std::string origin) : b_(b), origin_(std::move(origin)) {}
  template <typename T>
  bool get(T& v) {
    if (pos_ + sizeof v > b_.size()) return false;
    std::memcpy(&v, b_.data() + pos_, sizeof v);
    pos_ += sizeof v;
    return true;
  }
  bool get_bytes(void* p, std::size_t n) {
    if (pos_ + n > b_.size()) return false;
    std::memcpy(p, b_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  [[nodiscard]] std::size_t pos() const { return pos_; }
  [[nodiscard]] Error truncated(const std::string& what) const {
    return bad_input(origin_ + ": weights file truncated while reading " + what + " (" + std::to_string(b_.size()) +
                     " bytes)");
  }

 private:
  std::span<const std::uint8_t> b_;
  std::string origin_;
  std::size_t pos_ = 0;
};

}  // namespace

std::uint32_t crc32(std::span<const std::uint8_t> bytes) {
  std::uint32_t c = 0xFFFFFFFFU;
  for (const auto v : bytes) c = kCrcTable[(c ^ v) & 0xFFU] ^ (c >> 8U);
  return c ^ 0xFFFFFFFFU;
}

std::map<std::string, std::vector<std::uint32_t>> EncoderWeights::expected_shapes() const {
  const auto C = static_cast<std::uint32_t>(channels);
  const auto W = static_cast<std::uint32_t>(width);
  const auto E = static_cast<std::uint32_t>(expansion) * W;
  const auto K = static_cast<std::uint32_t>(dw_kernel);
  std::map<std::string, std::vector<std::uint32_t>> s;
  s["stem.weight"] = {W, C, 3, 3};
  s["stem.bias"] = {W};
  for (int i = 0; i < blocks; ++i) {
    const std::string p = "blocks." + std::to_string(i) + ".";
    s[p + "dw.weight"] = {W, 1, K, K};
    s[p + "dw.bias"] = {W};
    s[p + "ln.weight"] = {W};
    s[p + "ln.bias"] = {W};
    s[p + "pw1.weight"] = {E, W};
    s[p + "pw1.bias"] = {E};
    s[p + "pw2.weight"] = {W, E};
    s[p + "pw2.bias"] = {W};
    s[p + "gamma"] = {W};
  }
  s["proj.weight"] = {1, W, 1, 1};
  s["proj.bias"] = {1};
  return s;
}

std::map<std::string, std::vector<std::uint32_t>> EncoderWeights::optional_shapes() const {
  // input, residual stream, then per block: depthwise output and pw1 output (GELU input).
  return {{"quant.absmax", {static_cast<std::uint32_t>(2 + 2 * blocks)}}};
}

std::vector<std::uint8_t> serialize_weights(const EncoderWeights& w) {
  Writer out;
  out.put_bytes(kMagic.data(), kMagic.size());
  out.put(kWeightsVersion);
  out.put(static_cast<std::uint32_t>(w.kind));
  for (const int v : {w.channels, w.width, w.blocks, w.dw_kernel, w.expansion}) out.put(static_cast<std::uint32_t>(v));
  out.put(w.ln_eps);
  out.put(w.out_offset);
  out.put(w.out_scale);
  for (int c = 0; c < w.channels; ++c)
    out.put(c < static_cast<int>(w.in_mean.size()) ? w.in_mean[static_cast<std::size_t>(c)] : 0.0F);
  for (int c = 0; c < w.channels; ++c)
    out.put(c < static_cast<int>(w.in_scale.size()) ? w.in_scale[static_cast<std::size_t>(c)] : 1.0F);
  out.put(static_cast<std::uint32_t>(w.tensors.size()));
  // Table size first, so data offsets are known.
  std::size_t table = 0;
  for (const auto& [name, t] : w.tensors) table += 2 + name.size() + 1 + 4 * t.shape.size() + 16;
  std::uint64_t offset = out.b.size() + table;
  for (const auto& [name, t] : w.tensors) {
    out.put(static_cast<std::uint16_t>(name.size()));
    out.put_bytes(name.data(), name.size());
    out.put(static_cast<std::uint8_t>(t.shape.size()));
    for (const auto d : t.shape) out.put(d);
    out.put(offset);
    out.put(static_cast<std::uint64_t>(t.data.size()));
    offset += 4 * t.data.size();
  }
  for (const auto& [name, t] : w.tensors) out.put_bytes(t.data.data(), 4 * t.data.size());
  out.put(crc32(out.b));
  return out.b;
}

Result<EncoderWeights> parse_weights(std::span<const std::uint8_t> bytes, const std::string& origin) {
  Reader in(bytes, origin);
  std::array<std::uint8_t, 8> magic{};
  if (!in.get_bytes(magic.data(), magic.size())) return in.truncated("the magic");
  if (magic != kMagic) return bad_input(origin + ": not an msvs weights file (wrong magic)");
  if (bytes.size() < 12) return in.truncated("the version");
  // The checksum covers everything; check it before trusting any field.
  std::uint32_t stored = 0;
  std::memcpy(&stored, bytes.data() + bytes.size() - 4, 4);
  std::uint32_t version = 0;
  if (!in.get(version)) return in.truncated("the version");
  if (version != kWeightsVersion)
    return bad_input(origin + ": weights version " + std::to_string(version) + ", this build reads version " +
                     std::to_string(kWeightsVersion));
  if (crc32(bytes.first(bytes.size() - 4)) != stored)
    return bad_input(origin + ": checksum mismatch (file corrupt or truncated)");
  EncoderWeights w;
  std::uint32_t kind = 0;
  std::uint32_t f[5] = {};
  if (!in.get(kind)) return in.truncated("the kind");
  for (auto& v : f)
    if (!in.get(v)) return in.truncated("the architecture");
  if (kind > 2) return bad_input(origin + ": unknown encoder kind " + std::to_string(kind));
  w.kind = static_cast<EncoderKind>(kind);
  if (f[0] < 1 || f[0] > 64 || f[1] < 1 || f[1] > 256 || f[2] < 1 || f[2] > 16 || f[3] % 2 == 0 || f[3] > 15 ||
      f[4] < 1 || f[4] > 8)
    return bad_input(origin + ": implausible architecture C=" + std::to_string(f[0]) + " W=" + std::to_string(f[1]) +
                     " L=" + std::to_string(f[2]) + " kernel=" + std::to_string(f[3]) +
                     " expansion=" + std::to_string(f[4]));
  w.channels = static_cast<int>(f[0]);
  w.width = static_cast<int>(f[1]);
  w.blocks = static_cast<int>(f[2]);
  w.dw_kernel = static_cast<int>(f[3]);
  w.expansion = static_cast<int>(f[4]);
  if (!in.get(w.ln_eps) || !in.get(w.out_offset) || !in.get(w.out_scale)) return in.truncated("the constants");
  w.in_mean.resize(f[0]);
  w.in_scale.resize(f[0]);
  for (auto& v : w.in_mean)
    if (!in.get(v)) return in.truncated("the input normalisation");
  for (auto& v : w.in_scale)
    if (!in.get(v)) return in.truncated("the input normalisation");
  std::uint32_t n = 0;
  if (!in.get(n)) return in.truncated("the tensor count");
  if (n > 1000) return bad_input(origin + ": implausible tensor count " + std::to_string(n));
  auto expected = w.expected_shapes();
  const auto optional = w.optional_shapes();
  expected.insert(optional.begin(), optional.end());
  const std::size_t data_end = bytes.size() - 4;
  for (std::uint32_t i = 0; i < n; ++i) {
    std::uint16_t len = 0;
    if (!in.get(len)) return in.truncated("the tensor table");
    std::string name(len, '\0');
    if (!in.get_bytes(name.data(), len)) return in.truncated("a tensor name");
    std::uint8_t ndim = 0;
    if (!in.get(ndim) || ndim > 8) return bad_input(origin + ": bad rank for tensor '" + name + "'");
    Tensor t;
    t.shape.resize(ndim);
    for (auto& d : t.shape)
      if (!in.get(d)) return in.truncated("the shape of '" + name + "'");
    std::uint64_t offset = 0;
    std::uint64_t count = 0;
    if (!in.get(offset) || !in.get(count)) return in.truncated("the table entry of '" + name + "'");
    const auto it = expected.find(name);
    if (it == expected.end()) return bad_input(origin + ": unexpected tensor '" + name + "'");
    if (it->second != t.shape) {
      std::string got;
      for (const auto d : t.shape) got += (got.empty() ? "" : "x") + std::to_string(d);
      std::string want;
      for (const auto d : it->second) want += (want.empty() ? "" : "x") + std::to_string(d);
      return bad_input(origin + ": tensor '" + name + "' has shape " + got + ", the architecture needs " + want);
    }
    if (count != t.count())
      return bad_input(origin + ": tensor '" + name + "' size " + std::to_string(count) + " != shape");
    if (offset > data_end || 4 * count > data_end - offset)
      return bad_input(origin + ": tensor '" + name + "' data lies outside the file");
    t.data.resize(count);
    std::memcpy(t.data.data(), bytes.data() + offset, 4 * count);
    w.tensors[name] = std::move(t);
  }
  for (const auto& [name, shape] : expected)
    if (optional.count(name) == 0 && w.tensors.find(name) == w.tensors.end())
      return bad_input(origin + ": missing tensor '" + name + "'");
  if (!(w.out_scale != 0.0F) || !std::isfinite(w.out_scale) || !std::isfinite(w.out_offset))
    return bad_input(origin + ": bad output normalisation");
  return w;
}

}  // namespace msvs
