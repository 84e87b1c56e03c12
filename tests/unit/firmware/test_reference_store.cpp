// The reference kept across restarts (firmware/reference_store): it reads back exactly; a damaged,
// truncated or foreign file is refused naming it; and a process killed (SIGKILL) at random instants
// while it replaces the file leaves the old reference or the new one, never a torn file.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <random>
#include <set>

#include "reference_store.hpp"

namespace msvs {
namespace {

StoredReference sample(std::int64_t stamp, int w = 24, int h = 16) {
  StoredReference r;
  r.method = "pca";
  r.fused = Image(w, h);
  r.valid = Mask(w, h, 1);
  r.fit_cube = Cube(3, w, h);
  for (std::size_t i = 0; i < r.fused.size(); ++i)
    r.fused.data()[i] = static_cast<float>((i * 37 + static_cast<std::size_t>(stamp)) % 101) / 100;
  for (std::size_t i = 0; i < r.fit_cube.size(); ++i) r.fit_cube.data()[i] = static_cast<float>(i % 7) / 7;
  r.valid(3, 4) = 0;
  r.pose_known = true;
  r.x_m = -0.5;
  r.yaw_rad = 0.1;
  r.captured_unix_ns = stamp;
  return r;
}

std::string temp_path(const char* name) { return ::testing::TempDir() + "/" + name + std::to_string(::getpid()); }

TEST(ReferenceStore, ReadsBackExactly) {
  const std::string p = temp_path("ref");
  const StoredReference a = sample(42);
  ASSERT_TRUE(save_reference(p, a).ok());
  auto b = load_reference(p);
  ASSERT_TRUE(b.ok()) << b.error().message;
  EXPECT_EQ(b->method, "pca");
  EXPECT_EQ(b->captured_unix_ns, 42);
  EXPECT_TRUE(b->pose_known);
  EXPECT_EQ(b->x_m, -0.5);
  ASSERT_EQ(b->fused.width(), 24);
  for (std::size_t i = 0; i < a.fused.size(); ++i) ASSERT_EQ(b->fused.data()[i], a.fused.data()[i]);
  EXPECT_EQ(b->valid(3, 4), 0);
  ASSERT_EQ(b->fit_cube.bands(), 3);
  EXPECT_EQ(b->fit_cube.data()[5], a.fit_cube.data()[5]);
  std::remove(p.c_str());
}

TEST(ReferenceStore, DamagedFilesAreRefusedByName) {
  const std::string p = temp_path("bad");
  ASSERT_TRUE(save_reference(p, sample(1)).ok());
  std::string bytes;
  {
    std::ifstream f(p, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  auto write = [&](const std::string& b) { std::ofstream(p, std::ios::binary | std::ios::trunc) << b; };
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  write(flipped);
  auto r = load_reference(p);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().message, "reference '" + p + "': CRC mismatch (truncated or damaged)");
  write(bytes.substr(0, bytes.size() - 100));
  EXPECT_NE(load_reference(p).error().message.find("CRC mismatch"), std::string::npos);
  write("MSVSRING" + bytes.substr(8));
  EXPECT_NE(load_reference(p).error().message.find("bad magic"), std::string::npos);
  EXPECT_NE(load_reference(p + ".none").error().message.find("cannot open"), std::string::npos);
  std::remove(p.c_str());
}

// 50 times: a child process replaces the reference as fast as it can (each version stamped with its
// number) and is killed with SIGKILL at a random instant; the file must then read back as one of
// the versions written, whole.
TEST(ReferenceStore, KilledAtRandomInstantsTheFileIsOldOrNewNeverTorn) {
  const std::string p = temp_path("kill");
  ASSERT_TRUE(save_reference(p, sample(0, 160, 120)).ok());
  std::mt19937 rng(1234);
  std::uniform_int_distribution<int> delay_us(0, 30000);
  int kills = 0, newer = 0;
  std::int64_t last = 0;
  for (int k = 0; k < 50; ++k) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      for (std::int64_t v = last + 1;; ++v) (void)save_reference(p, sample(v, 160, 120));
    }
    ::usleep(static_cast<useconds_t>(delay_us(rng)));
    ::kill(pid, SIGKILL);
    int st = 0;
    ::waitpid(pid, &st, 0);
    kills += WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL ? 1 : 0;
    auto r = load_reference(p);
    ASSERT_TRUE(r.ok()) << "after kill " << k << ": " << r.error().message;
    ASSERT_GE(r->captured_unix_ns, last) << "an older version came back";
    const StoredReference want = sample(r->captured_unix_ns, 160, 120);
    for (std::size_t i = 0; i < want.fused.size(); ++i) ASSERT_EQ(r->fused.data()[i], want.fused.data()[i]);
    newer += r->captured_unix_ns > last ? 1 : 0;
    last = r->captured_unix_ns;
  }
  std::printf("reference file: %d SIGKILLs during replacement, every read whole (%d saw a newer version)\n", kills,
              newer);
  EXPECT_EQ(kills, 50);
  std::remove(p.c_str());
  std::remove((p + ".tmp").c_str());
}

}  // namespace
}  // namespace msvs
