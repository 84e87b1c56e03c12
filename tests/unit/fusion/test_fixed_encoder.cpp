// The fixed-point encoder: bit-exact across kernel builds (scalar reference; the planar AVX2,
// AVX-VNNI and AVX-512 VNNI kernels where the CPU has them; the planar NEON ones under qemu on
// aarch64), at least 40 dB PSNR against the float engine on the test split, and clear errors for
// what it cannot run.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>
#include <vector>

#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/thread_pool.hpp"
#include "msvs/fusion/embedded_models.hpp"
#include "msvs/fusion/encoder.hpp"
#include "msvs/fusion/fixed_encoder.hpp"
#include "msvs/fusion/metrics.hpp"

namespace msvs {
namespace {

EncoderWeights embedded_image() {
  auto w = parse_weights(embedded_encoder_image(), "embedded");
  EXPECT_TRUE(w.ok()) << (w.ok() ? "" : w.error().message);
  return w.ok() ? *w : EncoderWeights{};
}

Cube crop(const Cube& c, int x0, int y0, int w, int h) {
  Cube out(c.bands(), w, h);
  for (int b = 0; b < c.bands(); ++b)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) out.band_view(b)(y, x) = c.band_view(b)(y0 + y, x0 + x);
  return out;
}

TEST(FixedEncoder, EveryKernelBuildIsBitExactToTheScalarReference) {
  FixedEncoder q;
  ASSERT_TRUE(q.load(embedded_image()).ok());
  auto scene = generate_scene(dataset_split(512).test[0]);
  ASSERT_TRUE(scene.ok());
  const Cube in = crop(*scene, 100, 150, 61, 47);  // odd sizes: borders and remainders
  q.set_level(SimdLevel::kScalar);
  Image ref;
  ASSERT_TRUE(q.run(in, ref).ok());
  for (SimdLevel l : {SimdLevel::kAvx2, SimdLevel::kAvxVnni, SimdLevel::kAvx512, SimdLevel::kNeon}) {
    q.set_level(l);
    Image out;
    ASSERT_TRUE(q.run(in, out).ok());
    ASSERT_EQ(out.size(), ref.size());
    std::size_t diff = 0;
    for (std::size_t i = 0; i < ref.size(); ++i) diff += ref.data()[i] != out.data()[i] ? 1u : 0u;
    EXPECT_EQ(diff, 0u) << "level " << to_string(q.level());
  }
  // Each SIMD level's kernels (the planar AVX-512, AVX-VNNI and AVX2 ones on x86-64 where the CPU
  // has them, the planar NEON ones on aarch64) over the strip edges, the two stage orders and 1-3
  // workers.
  std::vector<SimdLevel> done;
  for (SimdLevel l : {SimdLevel::kAvx2, SimdLevel::kAvxVnni, SimdLevel::kAvx512}) {
    q.set_level(l);
    const SimdLevel got = q.level();
    // (A level this CPU lacks falls back to one below it: each kernel set once.)
    if (std::find(done.begin(), done.end(), got) != done.end()) continue;
    done.push_back(got);
    SCOPED_TRACE(to_string(got));
    // Strip edges of the planar kernels (AVX-512: 32 pixels per block strip, 16 per stem and
    // projection step; AVX2: 16 and 8): one pixel, exact multiples, one past, a strip and a half.
    for (const auto& [w, h] : {std::pair{1, 1}, std::pair{8, 2}, std::pair{16, 3}, std::pair{17, 2}, std::pair{32, 8},
                               std::pair{33, 4}, std::pair{48, 2}, std::pair{95, 5}}) {
      const Cube small = crop(*scene, 7, 9, w, h);
      q.set_level(SimdLevel::kScalar);
      Image r, o;
      ASSERT_TRUE(q.run(small, r).ok());
      q.set_level(l);
      ASSERT_TRUE(q.run(small, o).ok());
      for (std::size_t i = 0; i < r.size(); ++i) ASSERT_EQ(r.data()[i], o.data()[i]) << w << "x" << h << " pixel " << i;
    }
    // The stage-by-stage order (taken when a stage hook times the kernels) gives the same bits as
    // the banded one, and the hook sees every stage begin and end.
    {
      int calls = 0;
      q.set_stage_hook({[](void* ctx, int, bool) { ++*static_cast<int*>(ctx); }, &calls});
      Image staged;
      ASSERT_TRUE(q.run(in, staged).ok());
      q.set_stage_hook({});
      EXPECT_EQ(calls, 2 * (3 + q.weights().blocks));
      for (std::size_t i = 0; i < ref.size(); ++i) ASSERT_EQ(ref.data()[i], staged.data()[i]) << "staged, pixel " << i;
    }
    // A hook kept inside the banded schedule brackets each stage's rows of every band step,
    // balanced, and changes nothing either (the x86 levels: planar kernels at every one; NEON's
    // depend on the dot-product extension).
    if (got == SimdLevel::kAvx2 || got == SimdLevel::kAvxVnni || got == SimdLevel::kAvx512) {
      struct Count {
        std::array<int, 16> begins{}, ends{};
        int open = 0, worst = 0;
      } n;
      q.set_stage_hook({[](void* ctx, int stage, bool begin) {
                          auto* c = static_cast<Count*>(ctx);
                          (begin ? c->begins : c->ends)[static_cast<std::size_t>(stage)]++;
                          c->open += begin ? 1 : -1;
                          c->worst = std::max(c->worst, c->open);
                        },
                        &n},
                       /*in_bands=*/true);
      Image banded;
      ASSERT_TRUE(q.run(in, banded).ok());
      q.set_stage_hook({});
      const int L = q.weights().blocks;
      EXPECT_EQ(n.worst, 1);  // never nested
      for (int st = 0; st < 3 + L; ++st) {
        EXPECT_EQ(n.begins[static_cast<std::size_t>(st)], n.ends[static_cast<std::size_t>(st)]) << "stage " << st;
        // In steps of three rows: at least ceil(H / 3) calls per stage.
        EXPECT_GE(n.begins[static_cast<std::size_t>(st)], (in.height() + 2) / 3) << "stage " << st;
      }
      for (std::size_t i = 0; i < ref.size(); ++i)
        ASSERT_EQ(ref.data()[i], banded.data()[i]) << "in bands, pixel " << i;
    }
    // Threads do not change the result either.
    // (Bands of rows per worker: 2, and 3 with bands shorter than their 13-row halo.)
    for (int workers : {2, 3}) {
      ThreadPool pool(workers);
      q.set_parallel(&pool);
      Image par;
      ASSERT_TRUE(q.run(in, par).ok());
      for (std::size_t i = 0; i < ref.size(); ++i)
        ASSERT_EQ(ref.data()[i], par.data()[i]) << workers << " workers, " << i;
      q.set_parallel(nullptr);
    }
  }
}

// Far outside the calibrated range the stages saturate. With the depthwise weights 300x the trained
// ones (the calibration kept), most depthwise outputs sit at their clamp (+-16383) with mixed signs,
// so a pixel's LayerNorm sum of squares reaches 16 * 16383^2 > 2^31 (the AVX-512 kernel sums it in
// uint32, exact below 2^32: a signed sum fails here). Bit-exact still, at every SIMD level.
TEST(FixedEncoder, BitExactWhereEveryStageSaturates) {
  EncoderWeights w = embedded_image();
  for (int b = 0; b < w.blocks; ++b)
    for (float& f : w.tensors.at("blocks." + std::to_string(b) + ".dw.weight").data) f *= 300.0F;
  FixedEncoder q;
  ASSERT_TRUE(q.load(w).ok());
  Cube in(10, 70, 23);
  for (int b = 0; b < in.bands(); ++b)
    for (int y = 0; y < in.height(); ++y)
      for (int x = 0; x < in.width(); ++x) {
        // Stripes and checkers of +-1, a different pattern per band.
        const int v = b % 3 == 0 ? (x / 3 + y / 2) % 2 : b % 3 == 1 ? (x + y) % 2 : (x * 7 + y * 3 + b) % 5 > 1;
        in.band_view(b)(y, x) = v != 0 ? 1.0F : -1.0F;
      }
  q.set_level(SimdLevel::kScalar);
  Image ref;
  ASSERT_TRUE(q.run(in, ref).ok());
  for (SimdLevel l : {SimdLevel::kAvx2, SimdLevel::kAvxVnni, SimdLevel::kAvx512}) {
    q.set_level(l);
    Image out;
    ASSERT_TRUE(q.run(in, out).ok());
    ASSERT_EQ(out.size(), ref.size());
    for (std::size_t i = 0; i < ref.size(); ++i)
      ASSERT_EQ(ref.data()[i], out.data()[i]) << "pixel " << i << " level " << to_string(q.level());
  }
}

TEST(FixedEncoder, AtLeast40dBAgainstTheFloatEngineOnTheTestSplit) {
  const EncoderWeights w = embedded_image();
  FixedEncoder q;
  FloatEncoder f;
  ASSERT_TRUE(q.load(w).ok());
  ASSERT_TRUE(f.load(w).ok());
  ThreadPool pool(2);
  q.set_parallel(&pool);
  f.set_parallel(&pool);
  // 160x160 crops of every test scene (the full 512 frames are in msvs-lab quant-report).
  for (const SceneSpec& s : dataset_split(512).test) {
    auto scene = generate_scene(s);
    ASSERT_TRUE(scene.ok());
    const Cube in = crop(*scene, 176, 176, 160, 160);
    Image fo, qo;
    ASSERT_TRUE(f.run(in, fo).ok());
    ASSERT_TRUE(q.run(in, qo).ok());
    const double p = psnr_range(fo, qo);
    EXPECT_GE(p, 40.0) << s.family << " seed " << s.seed;
    EXPECT_LT(p, 140.0) << "suspiciously exact: is the fixed path running?";
  }
}

TEST(FixedEncoder, RefusesUncalibratedWeightsAndWrongBands) {
  EncoderWeights w = embedded_image();
  w.tensors.erase("quant.absmax");
  FixedEncoder q;
  const Status st = q.load(w);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("quant.absmax"), std::string::npos);
  FixedEncoder ok;
  ASSERT_TRUE(ok.load(embedded_image()).ok());
  Cube wrong(3, 16, 16);
  Image out;
  const Status r = ok.run(wrong, out);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("3 bands"), std::string::npos);
}

TEST(FixedEncoder, ProbesReportEveryStage) {
  FixedEncoder q;
  ASSERT_TRUE(q.load(embedded_image()).ok());
  struct Seen {
    std::vector<int> n;
    static void fn(void* c, int stage, std::size_t, const float*, int, std::size_t np) {
      static_cast<Seen*>(c)->n[static_cast<std::size_t>(stage)] += static_cast<int>(np);
    }
  } seen;
  seen.n.assign(static_cast<std::size_t>(probe_stage_count(4)), 0);
  q.set_probe(Probe{&Seen::fn, &seen});
  Cube in(10, 20, 12);
  for (std::size_t i = 0; i < in.size(); ++i) in.data()[i] = static_cast<float>(i % 7) / 7.0F;
  Image out;
  ASSERT_TRUE(q.run(in, out).ok());
  for (int s = 0; s < probe_stage_count(4); ++s)
    EXPECT_EQ(seen.n[static_cast<std::size_t>(s)], 240) << probe_stage_name(s);
}

}  // namespace
}  // namespace msvs

namespace msvs {
namespace {
TEST(FloatEncoder, Avx512PathAgreesWithTheBaselineEngine) {
  FloatEncoder f;
  ASSERT_TRUE(f.load(embedded_image()).ok());
  auto scene = generate_scene(dataset_split(512).test[1]);
  ASSERT_TRUE(scene.ok());
  const Cube in = crop(*scene, 30, 40, 67, 53);
  f.set_level(SimdLevel::kAvx2);
  Image base;
  ASSERT_TRUE(f.run(in, base).ok());
  f.set_level(SimdLevel::kAvx512);
  Image fast;
  ASSERT_TRUE(f.run(in, fast).ok());
  double maxd = 0;
  for (std::size_t i = 0; i < base.size(); ++i)
    maxd = std::max(maxd, static_cast<double>(std::abs(base.data()[i] - fast.data()[i])));
  std::printf("float engine %s vs baseline: max |diff| %.3g\n", to_string(f.level()), maxd);
  EXPECT_LT(maxd, 1e-4);
}
}  // namespace
}  // namespace msvs
