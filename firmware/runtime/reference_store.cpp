#include "reference_store.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <span>
#include <vector>

#include "msvs/fusion/weights.hpp"  // crc32

namespace msvs {

namespace {

constexpr char kMagic[8] = {'M', 'S', 'V', 'S', 'R', 'E', 'F', '1'};
constexpr std::uint32_t kVersion = 1;

// Little-endian fields (x86-64 and aarch64 are little-endian hosts; the file format is too).
struct Writer {
  std::vector<std::uint8_t> b;
  template <typename T>
  void put(const T& v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    b.insert(b.end(), p, p + sizeof(T));
  }
  void put_bytes(const void* p, std::size_t n) {
    const auto* q = static_cast<const std::uint8_t*>(p);
    b.insert(b.end(), q, q + n);
  }
};

struct Reader {
  std::span<const std::uint8_t> b;
  std::size_t at = 0;
  bool ok = true;
  template <typename T>
  T get() {
    T v{};
    if (at + sizeof(T) > b.size()) {
      ok = false;
      return v;
    }
    std::memcpy(&v, b.data() + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  bool get_bytes(void* p, std::size_t n) {
    if (n > b.size() - std::min(at, b.size())) return ok = false;
    std::memcpy(p, b.data() + at, n);
    at += n;
    return true;
  }
};

Status io_error(const std::string& path, const char* what) {
  return runtime_error("reference '" + path + "': " + what + ": " + std::strerror(errno));
}

}  // namespace

Status save_reference(const std::string& path, const StoredReference& r) {
  const int w = r.fused.width(), h = r.fused.height();
  if (w <= 0 || h <= 0 || r.valid.width() != w || r.valid.height() != h)
    return bad_input("reference '" + path + "': image and mask sizes differ");
  Writer o;
  o.put_bytes(kMagic, sizeof kMagic);
  o.put(kVersion);
  o.put(static_cast<std::uint32_t>(r.method.size()));
  o.put_bytes(r.method.data(), r.method.size());
  o.put(static_cast<std::int32_t>(w));
  o.put(static_cast<std::int32_t>(h));
  o.put(static_cast<std::uint8_t>(r.pose_known ? 1 : 0));
  o.put(r.x_m);
  o.put(r.y_m);
  o.put(r.yaw_rad);
  o.put(r.captured_unix_ns);
  const bool cube = !r.fit_cube.empty();
  o.put(static_cast<std::uint32_t>(cube ? r.fit_cube.bands() : 0));
  if (cube) {
    if (r.fit_cube.width() != w || r.fit_cube.height() != h)
      return bad_input("reference '" + path + "': fitted capture and image sizes differ");
    o.put_bytes(r.fit_cube.data(), r.fit_cube.size() * sizeof(float));
  }
  o.put_bytes(r.fused.data(), r.fused.size() * sizeof(float));
  o.put_bytes(r.valid.data(), r.valid.size());
  o.put(crc32(o.b));

  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return io_error(tmp, "open");
  std::size_t done = 0;
  while (done < o.b.size()) {
    const ssize_t n = ::write(fd, o.b.data() + done, o.b.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const Status e = io_error(tmp, "write");
      ::close(fd);
      ::unlink(tmp.c_str());
      return e;
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const Status e = io_error(tmp, "fsync");
    ::close(fd);
    return e;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) return io_error(path, "rename");
  const auto slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd < 0) return io_error(dir, "open folder");
  const int rc = ::fsync(dfd);
  ::close(dfd);
  if (rc != 0) return io_error(dir, "fsync folder");
  return ok_status();
}

Result<StoredReference> load_reference(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return bad_input("reference '" + path + "': cannot open");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  auto bad = [&](const std::string& why) {
    return Result<StoredReference>(bad_input("reference '" + path + "': " + why));
  };
  if (bytes.size() < sizeof kMagic + 8 || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    return bad("not an msvs reference file (bad magic)");
  std::uint32_t stored = 0;
  std::memcpy(&stored, bytes.data() + bytes.size() - 4, 4);
  if (crc32(std::span<const std::uint8_t>(bytes).first(bytes.size() - 4)) != stored)
    return bad("CRC mismatch (truncated or damaged)");
  Reader in{std::span<const std::uint8_t>(bytes).first(bytes.size() - 4)};
  in.at = sizeof kMagic;
  if (const auto v = in.get<std::uint32_t>(); v != kVersion)
    return bad("version " + std::to_string(v) + ", expected 1");
  StoredReference r;
  const auto mlen = in.get<std::uint32_t>();
  if (mlen > 16) return bad("method name too long");
  r.method.resize(mlen);
  in.get_bytes(r.method.data(), mlen);
  const auto w = in.get<std::int32_t>(), h = in.get<std::int32_t>();
  if (w <= 0 || h <= 0 || w > 8192 || h > 8192) return bad("bad image size");
  r.pose_known = in.get<std::uint8_t>() != 0;
  r.x_m = in.get<double>();
  r.y_m = in.get<double>();
  r.yaw_rad = in.get<double>();
  r.captured_unix_ns = in.get<std::int64_t>();
  const auto bands = in.get<std::uint32_t>();
  if (bands > 64) return bad("bad band count");
  const std::size_t plane = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  if (!in.ok || in.b.size() - in.at != plane * (4 * bands + 4 + 1)) return bad("sizes do not match the file length");
  if (bands > 0) {
    r.fit_cube = Cube(static_cast<int>(bands), w, h);
    in.get_bytes(r.fit_cube.data(), r.fit_cube.size() * sizeof(float));
  }
  r.fused = Image(w, h);
  in.get_bytes(r.fused.data(), plane * sizeof(float));
  r.valid = Mask(w, h);
  in.get_bytes(r.valid.data(), plane);
  if (!in.ok) return bad("truncated");
  return r;
}

}  // namespace msvs
